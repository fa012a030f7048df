"""Task sets: OCRA's XML task files, read into plain dataclasses.

See :mod:`ocra_drake.taskset.reader` for the accepted format and
:mod:`ocra_drake.taskset.spec` for what a task set holds; the types it may
name are those of :mod:`ocra_drake.registry`. From the shell,
``python -m ocra_drake.taskset FILE...`` checks files and prints what they say.
"""

from ocra_drake.exceptions import TaskSetError
from ocra_drake.taskset.reader import (
    parse_taskset_string,
    read_taskset,
    robot_names,
    validate_taskset,
)
from ocra_drake.taskset.shipped import TASKSETS_DIR, resolve_taskset_path, shipped_taskset_names
from ocra_drake.taskset.spec import (
    TRAJECTORY_TYPES,
    Desired,
    JointSpec,
    Offset,
    SourceLocation,
    TaskSet,
    TaskSpec,
    TrajectorySpec,
    WaypointSpec,
)

__all__ = [
    "LEGACY_TASK_TYPES",
    "TASKSETS_DIR",
    "TASK_TYPES",
    "TRAJECTORY_TYPES",
    "Desired",
    "JointSpec",
    "Offset",
    "SourceLocation",
    "TaskSet",
    "TaskSetError",
    "TaskSpec",
    "TrajectorySpec",
    "WaypointSpec",
    "parse_taskset_string",
    "read_taskset",
    "resolve_taskset_path",
    "robot_names",
    "shipped_taskset_names",
    "validate_taskset",
]


def __getattr__(name):
    # The type names come from the registry, which imports the type modules:
    # computed on first use rather than at import.
    from ocra_drake import registry

    if name == "TASK_TYPES":
        return registry.type_names()
    if name == "LEGACY_TASK_TYPES":
        return registry.legacy_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

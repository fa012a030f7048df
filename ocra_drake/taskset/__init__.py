"""Task sets: OCRA's XML task files, read into plain dataclasses, and their trajectories.

The format is docs/taskset-format.md; :mod:`.spec` is what a task set holds, and
the types it may name are those of :mod:`ocra_drake.registry`. From the shell,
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
    Desired,
    JointSpec,
    Offset,
    SourceLocation,
    TaskSet,
    TaskSpec,
    TrajectorySpec,
    WaypointSpec,
)
from ocra_drake.taskset.trajectories import (
    TaskStartValue,
    add_taskset_trajectories,
    make_task_trajectory,
)

__all__ = [
    "TASKSETS_DIR",
    "Desired",
    "JointSpec",
    "Offset",
    "SourceLocation",
    "TaskSet",
    "TaskSetError",
    "TaskSpec",
    "TaskStartValue",
    "TrajectorySpec",
    "WaypointSpec",
    "add_taskset_trajectories",
    "make_task_trajectory",
    "parse_taskset_string",
    "read_taskset",
    "resolve_taskset_path",
    "robot_names",
    "shipped_taskset_names",
    "validate_taskset",
]

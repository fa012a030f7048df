"""Task sets: OCRA's XML task files, read into plain dataclasses.

See :mod:`ocra_drake.taskset.reader` for the accepted format and
:mod:`ocra_drake.taskset.spec` for what a task set holds. From the shell,
``python -m ocra_drake.taskset FILE...`` checks files and prints what they say.
"""

from ocra_drake.exceptions import TaskSetError
from ocra_drake.taskset.reader import (
    LEGACY_TASK_TYPES,
    parse_taskset_string,
    read_taskset,
    robot_names,
    validate_taskset,
)
from ocra_drake.taskset.spec import (
    SUPPORTED_TASK_TYPES,
    TASK_TYPES,
    Desired,
    JointSpec,
    Offset,
    SourceLocation,
    TaskSet,
    TaskSpec,
)

__all__ = [
    "LEGACY_TASK_TYPES",
    "SUPPORTED_TASK_TYPES",
    "TASK_TYPES",
    "Desired",
    "JointSpec",
    "Offset",
    "SourceLocation",
    "TaskSet",
    "TaskSetError",
    "TaskSpec",
    "parse_taskset_string",
    "read_taskset",
    "robot_names",
    "validate_taskset",
]

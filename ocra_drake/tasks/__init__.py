"""Tasks: one file per task type, all derived from :class:`~ocra_drake.tasks.base.Task`."""

from ocra_drake.tasks.base import PositionTask, Task, TaskKinematics
from ocra_drake.tasks.cartesian import CartesianTask
from ocra_drake.tasks.com import ComTask
from ocra_drake.tasks.full_posture import FullPostureTask
from ocra_drake.tasks.orientation import OrientationTask

__all__ = [
    "CartesianTask",
    "ComTask",
    "FullPostureTask",
    "OrientationTask",
    "PositionTask",
    "Task",
    "TaskKinematics",
]

"""Trajectory systems: clients that feed a task's ``reference`` input port.

One module per kind, all on the waypoints, timing, time origin and
termination strategies of :mod:`ocra_drake.trajectories.base`:

- :class:`MinimumJerkTrajectory` (:mod:`.minimum_jerk`),
- :class:`LinearTrajectory` (:mod:`.linear`),
- :class:`TimeOptimalTrajectory` (:mod:`.time_optimal`, Drake's TOPPRA),
- :class:`GaussianProcessTrajectory` (:mod:`.gaussian_process`).

Each handles Euclidean vectors, orientations and poses
(:mod:`.spaces`), in the layout of the matching task's reference.

:func:`add_taskset_trajectories` (:mod:`.from_taskset`) builds and wires
the trajectories a task set declares (``<trajectory>`` in a ``<task>``).
"""

from ocra_drake.trajectories.base import Termination, WaypointTrajectory
from ocra_drake.trajectories.gaussian_process import GaussianProcessTrajectory
from ocra_drake.trajectories.linear import LinearTrajectory
from ocra_drake.trajectories.minimum_jerk import MinimumJerkTrajectory
from ocra_drake.trajectories.spaces import Sample
from ocra_drake.trajectories.time_optimal import TimeOptimalTrajectory

__all__ = [
    "GaussianProcessTrajectory",
    "LinearTrajectory",
    "MinimumJerkTrajectory",
    "Sample",
    "Termination",
    "TimeOptimalTrajectory",
    "WaypointTrajectory",
    "add_taskset_trajectories",
]


def __getattr__(name):
    # from_taskset imports the tasks and the task-set reader (which imports this package's
    # base): loaded on first use.
    if name == "add_taskset_trajectories":
        from ocra_drake.trajectories.from_taskset import add_taskset_trajectories

        return add_taskset_trajectories
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

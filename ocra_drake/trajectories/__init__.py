"""Trajectory systems: clients that feed a task's ``reference`` input port.

One module per kind, all on the waypoints, timing, time origin and
termination strategies of :mod:`ocra_drake.trajectories.base`:

- :class:`MinimumJerkTrajectory` (:mod:`.minimum_jerk`),
- :class:`LinearTrajectory` (:mod:`.linear`),
- :class:`TimeOptimalTrajectory` (:mod:`.time_optimal`, Drake's TOPPRA),
- :class:`GaussianProcessTrajectory` (:mod:`.gaussian_process`).

Each handles Euclidean vectors, orientations and poses
(:mod:`.spaces`), in the layout of the matching task's reference.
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
]

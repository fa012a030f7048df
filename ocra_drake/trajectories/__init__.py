"""Trajectory systems: clients that feed a task's ``reference`` input port, one module per kind.

Each kind module defines its system and registers its ``<trajectory type="...">``
name, timing rule and options (:func:`ocra_drake.registry.register_trajectory_kind`);
the shared waypoints, timing, time origin and termination are in :mod:`.base`.
The task set's ``<trajectory>`` elements are built by :mod:`ocra_drake.taskset.trajectories`.
See docs/trajectories.md.
"""

# Registered in this order, the order the task-set messages list the kinds.
from ocra_drake.trajectories.minimum_jerk import MinimumJerkTrajectory  # isort: skip
from ocra_drake.trajectories.linear import LinearTrajectory  # isort: skip
from ocra_drake.trajectories.time_optimal import TimeOptimalTrajectory  # isort: skip
from ocra_drake.trajectories.gaussian_process import GaussianProcessTrajectory  # isort: skip
from ocra_drake.trajectories.base import Termination, TrajectoryOptions, WaypointTrajectory
from ocra_drake.trajectories.spaces import Sample

__all__ = [
    "GaussianProcessTrajectory",
    "LinearTrajectory",
    "MinimumJerkTrajectory",
    "Sample",
    "Termination",
    "TimeOptimalTrajectory",
    "TrajectoryOptions",
    "WaypointTrajectory",
]

"""Linearly interpolated trajectories through waypoints (OCRA's ``LinearInterpolationTrajectory``).

Each segment from W_k to W_{k+1} (duration T) moves at constant rate:
x = W_k ⊕ (τ/T) d, ẋ = d / T, with d = W_{k+1} ⊖ W_k; an orientation
moves along its geodesic (slerp) at constant angular velocity ω = d / T.

The reference is C⁰ only: the rate jumps at every waypoint (from 0 at the
start, from d_k/T_k to d_{k+1}/T_{k+1} at a corner, to 0 at the end). The
acceleration output is zero everywhere: the corners' accelerations are
impulses, which a sampled reference cannot carry, so they are not reported
(the task's PD law absorbs the rate jump). The rate on each segment is the
one of the half-open segment [t_k, t_{k+1}); at the final time it is the
last segment's until the end, then zero (the hold).

Timing from limits: T = max_i |d_i| / v_i (only ``max_velocity``: an
acceleration limit cannot be honored with rate jumps, so
``max_acceleration`` is refused).
"""

from __future__ import annotations

import numpy as np

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.registry import TrajectoryKind, register_trajectory_kind
from ocra_drake.trajectories.base import SegmentLeg, WaypointTrajectory


class LinearLeg(SegmentLeg):
    """Constant-rate geodesic segments."""

    def tangent(self, k, tau):
        T = self.durations[k]
        d = self.displacements[k]
        return (tau / T) * d, d / T, np.zeros_like(d)


class LinearTrajectory(WaypointTrajectory):
    """A linearly interpolated trajectory through waypoints (see the module documentation).

    Ports, and the ``waypoints`` and ``options`` every kind takes: those of
    :class:`~ocra_drake.trajectories.base.WaypointTrajectory`.

    Args:
        options: For this kind, ``max_velocity`` times the segments, and no
            ``max_acceleration`` is taken.
    """

    def check_timing(self, durations):
        if self.max_acceleration is not None:
            raise InvalidInputError(
                f"{self._owner}: max_acceleration={self.max_acceleration.tolist()!r}: a linear "
                f"trajectory's rate jumps at waypoints, so no acceleration limit can hold; use "
                f"MinimumJerkTrajectory or TimeOptimalTrajectory"
            )
        super().check_timing(durations)

    def limit_duration(self, displacement):
        return float(np.max(np.abs(displacement) / self.max_velocity))

    def make_leg(self, values, durations):
        return LinearLeg(self.space, values, self.segment_durations(values, durations))


register_trajectory_kind(
    TrajectoryKind(
        name="linear",
        system=LinearTrajectory,
        max_acceleration=False,
        note="a linear trajectory's rate jumps at its waypoints, so no acceleration limit can "
        "hold; use minimumJerk or timeOptimal",
    )
)

"""Minimum-jerk trajectories through waypoints (OCRA's ``MinimumJerkTrajectory``).

Each segment follows the quintic σ(s) = 10 s³ − 15 s⁴ + 6 s⁵ between rest states
(Flash & Hogan 1985; orientations along the geodesic), with OCRA's missing 1/T
and 1/T² factors put back: a C² reference that stops at every waypoint, or with
``through_velocities`` (vectors) passes interior waypoints without stopping.
The formulas are in docs/trajectories.md ("Minimum jerk").
"""

from __future__ import annotations

import numpy as np

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.registry import TrajectoryKind, TrajectoryOption, register_trajectory_kind
from ocra_drake.trajectories.base import SegmentLeg, WaypointTrajectory

# Quintic Hermite basis (s ∈ [0, 1]) for zero end accelerations: position at 0, at 1, and
# velocity (times T) at 0, at 1; coefficients in increasing powers of s.
_P0 = np.array([1.0, 0.0, 0.0, -10.0, 15.0, -6.0])
_P1 = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
_V0 = np.array([0.0, 1.0, 0.0, -6.0, 8.0, -3.0])
_V1 = np.array([0.0, 0.0, 0.0, -4.0, 7.0, -3.0])
_POLY = np.polynomial.polynomial


def _basis(coefficients: np.ndarray, s: float) -> np.ndarray:
    """(b(s), b'(s), b''(s)) of a basis polynomial."""
    return np.array(
        [
            _POLY.polyval(s, coefficients),
            _POLY.polyval(s, _POLY.polyder(coefficients)),
            _POLY.polyval(s, _POLY.polyder(coefficients, 2)),
        ]
    )


def minimum_jerk_profile(s: float) -> tuple[float, float, float]:
    """(σ, dσ/ds, d²σ/ds²) of the rest-to-rest minimum-jerk profile at s ∈ [0, 1]."""
    s2 = s * s
    return (
        s2 * s * (10.0 - 15.0 * s + 6.0 * s2),
        s2 * (30.0 - 60.0 * s + 30.0 * s2),
        s * (60.0 - 180.0 * s + 120.0 * s2),
    )


def through_velocities(displacements: list[np.ndarray], durations: np.ndarray) -> np.ndarray:
    """Waypoint velocities (n_waypoints, n): 0 at both ends, Fritsch–Carlson inside."""
    slopes = np.array([d / T for d, T in zip(displacements, durations, strict=True)])
    velocities = np.zeros((len(displacements) + 1, slopes.shape[1]))
    a, b = slopes[:-1], slopes[1:]
    same_sign = a * b > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = np.where(same_sign, 2.0 * a * b / (a + b), 0.0)
    velocities[1:-1] = harmonic
    return velocities


class MinimumJerkLeg(SegmentLeg):
    """Minimum-jerk segments; rest at every waypoint unless velocities are given."""

    def __init__(self, space, values, durations, *, pass_through: bool = False):
        super().__init__(space, values, durations)
        self.velocities = None
        if pass_through and self.displacements:
            self.velocities = through_velocities(self.displacements, self.durations)

    def tangent(self, k, tau):
        T = self.durations[k]
        s = tau / T
        d = self.displacements[k]
        if self.velocities is None:
            sigma, dsigma, ddsigma = minimum_jerk_profile(s)
            return sigma * d, (dsigma / T) * d, (ddsigma / (T * T)) * d
        v0, v1 = self.velocities[k], self.velocities[k + 1]
        # c(s) = d P1(s) + T (v0 V0(s) + v1 V1(s)); each row: value, d/ds, d²/ds².
        c = np.outer(_basis(_P1, s), d) + T * (
            np.outer(_basis(_V0, s), v0) + np.outer(_basis(_V1, s), v1)
        )
        return c[0], c[1] / T, c[2] / (T * T)


class MinimumJerkTrajectory(WaypointTrajectory):
    """A minimum-jerk trajectory through waypoints (see the module documentation).

    Ports, and the ``waypoints`` and ``options`` every kind takes: those of
    :class:`~ocra_drake.trajectories.base.WaypointTrajectory`.

    Args:
        through_velocities: Pass interior waypoints without stopping (vectors only).
    """

    def __init__(self, *, waypoints, options=None, through_velocities: bool = False, **shared):
        self.through_velocities = bool(through_velocities)
        super().__init__(waypoints=waypoints, options=options, **shared)

    def check_options(self):
        if self.through_velocities and self.kind != "vector":
            raise InvalidInputError(
                f"{self._owner}: through_velocities=True needs kind='vector' (got "
                f"kind={self.kind!r}: a rotation's geodesic segments meet at an angle and "
                f"stop at each waypoint)"
            )

    def make_leg(self, values, durations):
        return MinimumJerkLeg(
            self.space,
            values,
            self.segment_durations(values, durations),
            pass_through=self.through_velocities,
        )


register_trajectory_kind(
    TrajectoryKind(
        name="minimumJerk",
        system=MinimumJerkTrajectory,
        options={
            "throughVelocities": TrajectoryOption(
                "through_velocities",
                "flag",
                vector_only=True,
                why=": its geodesic segments stop at each waypoint",
            )
        },
    )
)

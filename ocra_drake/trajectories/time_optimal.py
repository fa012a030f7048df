"""Time-optimal trajectories along a path under per-coordinate limits (Drake's TOPPRA).

Drake's :class:`~pydrake.multibody.optimization.Toppra` times a path of the
tangent coordinates, given as the positions of a small plant of prismatic joints
(:func:`coordinate_plant`), under per-coordinate velocity and acceleration
limits: ``path="linear"`` (geodesic segments, rest at each waypoint) or
``"spline"`` (vectors; rest at the ends only). The limits are checked between
grid points and the timing slowed uniformly if one is exceeded; the details are
in docs/trajectories.md ("Time-optimal").
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.trajectories import PiecewisePolynomial

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.registry import TrajectoryKind, TrajectoryOption, register_trajectory_kind
from ocra_drake.trajectories.base import Leg, SegmentLeg, WaypointTrajectory
from ocra_drake.trajectories.spaces import Sample

PATHS = ("linear", "spline")
#: Least number of TOPPRA grid points along a straight segment and along a spline (also their
#: largest spacing: length / this).
GRID_POINTS = {"linear": 100, "spline": 1000}
#: Samples per piece of s(t) for the limit check.
_CHECK_SAMPLES = np.linspace(0.0, 1.0, 9)


@lru_cache(maxsize=16)
def coordinate_plant(n: int) -> MultibodyPlant:
    """A finalized plant of n prismatic joints in series: its positions are n coordinates."""
    plant = MultibodyPlant(0.0)
    parent = plant.world_frame()
    inertia = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    for i in range(n):
        body = plant.AddRigidBody(f"coordinate_{i}", inertia)
        plant.AddJoint(PrismaticJoint(f"q{i}", parent, body.body_frame(), [1.0, 0.0, 0.0]))
        parent = body.body_frame()
    plant.Finalize()
    return plant


class _Timing:
    """s(t) from TOPPRA, slowed by a factor k ≥ 1: s_k(t) = s(t / k)."""

    def __init__(self, s_of_t: PiecewisePolynomial, scale: float = 1.0):
        self.s_of_t = s_of_t
        self.scale = float(scale)
        self.duration = s_of_t.end_time() * self.scale

    def at(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t."""
        k = self.scale
        u = min(max(t / k, 0.0), self.s_of_t.end_time())
        s = self.s_of_t
        return (
            s.value(u)[0, 0],
            s.EvalDerivative(u, 1)[0, 0] / k,
            s.EvalDerivative(u, 2)[0, 0] / (k * k),
        )

    def sample_times(self) -> np.ndarray:
        breaks = np.asarray(self.s_of_t.get_segment_times())
        lengths = np.diff(breaks)
        return (breaks[:-1, None] + lengths[:, None] * _CHECK_SAMPLES[None, :]).ravel()


def solve_toppra(
    path: PiecewisePolynomial, max_velocity, max_acceleration, grid_points: int
) -> _Timing:
    """The time-optimal s(t) of ``path`` (n × 1) under per-coordinate limits, rest to rest."""
    n = path.rows()
    plant = coordinate_plant(n)
    options = CalcGridPointsOptions()
    options.min_points = grid_points
    options.max_seg_length = (path.end_time() - path.start_time()) / grid_points
    grid = Toppra.CalcGridPoints(path, options)
    toppra = Toppra(path, plant, grid)
    toppra.AddJointVelocityLimit(-max_velocity, max_velocity)
    toppra.AddJointAccelerationLimit(-max_acceleration, max_acceleration)
    s_of_t = toppra.SolvePathParameterization()
    if s_of_t is None:
        raise OcraDrakeError(
            f"TOPPRA found no parameterization of the path (max_velocity={max_velocity!r}, "
            f"max_acceleration={max_acceleration!r})"
        )
    return _Timing(s_of_t)


def _slowdown(ratios_v: np.ndarray, ratios_a: np.ndarray) -> float:
    """The smallest k ≥ 1 with every |q̇|/v / k ≤ 1 and |q̈|/a / k² ≤ 1."""
    return max(
        1.0, float(np.max(ratios_v, initial=0.0)), float(np.sqrt(np.max(ratios_a, initial=0.0)))
    )


class ToppraSegmentLeg(SegmentLeg):
    """Geodesic segments, each timed rest to rest by TOPPRA on σ ∈ [0, 1] ↦ σ d."""

    def __init__(self, space, values, max_velocity, max_acceleration):
        # Durations are not known before solving: keep the segments that move.
        moving = [
            1.0 if space.distance(values[k], values[k + 1]) > 0 else 0.0
            for k in range(len(values) - 1)
        ]
        super().__init__(space, values, moving)
        self.timings = []
        for d in self.displacements:
            path = PiecewisePolynomial.FirstOrderHold(
                [0.0, 1.0], np.column_stack([np.zeros_like(d), d])
            )
            timing = solve_toppra(path, max_velocity, max_acceleration, GRID_POINTS["linear"])
            times = timing.sample_times()
            rates = np.array([timing.at(t)[1] for t in times])
            accelerations = np.array([timing.at(t)[2] for t in times])
            scale = _slowdown(
                np.abs(np.outer(rates, d)) / max_velocity,
                np.abs(np.outer(accelerations, d)) / max_acceleration,
            )
            self.timings.append(_Timing(timing.s_of_t, scale))
        self.durations = np.array([timing.duration for timing in self.timings])
        self.knots = np.concatenate([[0.0], np.cumsum(self.durations)])
        self.duration = float(self.knots[-1])
        self.waypoint_times = self.knots

    def tangent(self, k, tau):
        sigma, dsigma, ddsigma = self.timings[k].at(tau)
        d = self.displacements[k]
        return sigma * d, dsigma * d, ddsigma * d


class ToppraSplineLeg(Leg):
    """A C² cubic spline through vector waypoints (chord-length parameter), timed by TOPPRA."""

    def __init__(self, space, values, max_velocity, max_acceleration):
        self.space = space
        kept = [values[0]]
        for value in values[1:]:
            if np.linalg.norm(value - kept[-1]) > 0:
                kept.append(value)
        self.start = kept[0]
        self.path = None
        self.duration = 0.0
        self.waypoint_times = np.zeros(1)
        if len(kept) < 2:
            return
        points = np.column_stack(kept)
        chords = np.linalg.norm(np.diff(points, axis=1), axis=0)
        breaks = np.concatenate([[0.0], np.cumsum(chords)])
        first = (points[:, 1] - points[:, 0]) / chords[0]
        last = (points[:, -1] - points[:, -2]) / chords[-1]
        if len(kept) == 2:
            path = PiecewisePolynomial.FirstOrderHold(breaks, points)
        else:
            path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                breaks, points, first[:, None], last[:, None]
            )
        self.path = path
        self.dpath = path.derivative(1)
        self.ddpath = path.derivative(2)
        timing = solve_toppra(path, max_velocity, max_acceleration, GRID_POINTS["spline"])
        self.timing = timing
        times = timing.sample_times()
        samples = [self._evaluate(t) for t in times]
        scale = _slowdown(
            np.array([np.abs(s.rate) / max_velocity for s in samples]),
            np.array([np.abs(s.acceleration) / max_acceleration for s in samples]),
        )
        self.timing = _Timing(timing.s_of_t, scale)
        self.duration = self.timing.duration
        self.waypoint_times = np.array(
            [0.0, *(self._time_at(s) for s in breaks[1:-1]), self.duration]
        )

    def _time_at(self, s: float) -> float:
        """The time at which the path parameter reaches s (bisection; s(t) is monotone)."""
        lo, hi = 0.0, self.duration
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.timing.at(mid)[0] < s:
                lo = mid
            else:
                hi = mid
        return hi

    def _evaluate(self, t: float) -> Sample:
        s, sdot, sddot = self.timing.at(t)
        dq = self.dpath.value(s)[:, 0]
        return Sample(
            self.path.value(s)[:, 0],
            dq * sdot,
            self.ddpath.value(s)[:, 0] * sdot * sdot + dq * sddot,
        )

    def evaluate(self, t):
        if self.path is None:
            zero = np.zeros(self.space.rate_size)
            return Sample(self.start, zero, zero.copy())
        return self._evaluate(t)


class TimeOptimalTrajectory(WaypointTrajectory):
    """A time-optimal trajectory through waypoints under per-coordinate limits (TOPPRA).

    See the module documentation for the path, the limits and continuity.

    Ports, and the ``waypoints`` and ``options`` every kind takes: those of
    :class:`~ocra_drake.trajectories.base.WaypointTrajectory`.

    Args:
        options: For this kind, both ``max_velocity`` and ``max_acceleration``
            are required, and no ``durations`` are taken.
        path: "linear" (geodesic segments, rest at each waypoint) or
            "spline" (vectors only, rest at the ends only).
    """

    def __init__(self, *, waypoints, options=None, path: str = "linear", **shared):
        self.path = path
        super().__init__(waypoints=waypoints, options=options, **shared)

    def check_timing(self, durations):
        if durations is not None:
            raise InvalidInputError(
                f"{self._owner}: durations={durations.tolist()!r}: a time-optimal trajectory "
                f"takes no durations (it is timed by max_velocity and max_acceleration)"
            )
        if self.max_velocity is None or self.max_acceleration is None:
            raise InvalidInputError(
                f"{self._owner}: give both max_velocity and max_acceleration (got "
                f"max_velocity={self.max_velocity!r}, max_acceleration={self.max_acceleration!r})"
            )

    def check_options(self):
        if self.path not in PATHS:
            raise InvalidInputError(f"{self._owner}: path={self.path!r}: valid paths are {PATHS}")
        if self.path == "spline" and self.kind != "vector":
            raise InvalidInputError(
                f"{self._owner}: path='spline' needs kind='vector' (got kind={self.kind!r}); "
                f"use path='linear' (geodesic segments)"
            )

    def _limits(self):
        n = self.rate_size
        return (
            np.broadcast_to(self.max_velocity, (n,)).astype(float),
            np.broadcast_to(self.max_acceleration, (n,)).astype(float),
        )

    def make_leg(self, values, durations):
        velocity, acceleration = self._limits()
        if self.path == "spline":
            return ToppraSplineLeg(self.space, values, velocity, acceleration)
        return ToppraSegmentLeg(self.space, values, velocity, acceleration)


register_trajectory_kind(
    TrajectoryKind(
        name="timeOptimal",
        system=TimeOptimalTrajectory,
        durations=False,
        limits_required=("maxVelocity", "maxAcceleration"),
        options={
            "path": TrajectoryOption(
                "path", PATHS, vector_only="spline", why='; use path="linear" (geodesic segments)'
            )
        },
        note="a time-optimal trajectory is timed by its limits",
    )
)

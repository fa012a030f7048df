"""The trajectory systems against analytic properties.

Every kind (minimum jerk, linear, time-optimal, Gaussian process) on every
value kind (vectors, orientations, poses): the value at each waypoint, the
continuity each kind promises, the rate and acceleration against finite
differences of the output (ω from the quaternion by the task's own
log-map error, ω̇ from ω), the time-optimal limits and duration, the
termination strategies over time, refused inputs, and a simulated iCub hand
following a minimum-jerk trajectory.
"""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.rotations import quaternion_to_matrix, rotation_error
from ocra_drake.trajectories import (
    GaussianProcessTrajectory,
    LinearTrajectory,
    MinimumJerkTrajectory,
    Termination,
    TimeOptimalTrajectory,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


# ----- waypoints of each value kind ------------------------------------------------------------
def _quaternion(angle: float, axis) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    return RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))).ToQuaternion().wxyz()


POSITIONS = [
    np.array([0.0, 0.0, 0.0]),
    np.array([0.10, 0.05, 0.0]),
    np.array([0.20, 0.0, 0.10]),
    np.array([0.05, 0.10, 0.10]),
]
# The third one is given with the other sign (same rotation): the output must stay continuous.
QUATERNIONS = [
    _quaternion(0.3, [0, 0, 1]),
    _quaternion(0.9, [1, 0.5, 0]),
    -_quaternion(2.5, [0.2, -1, 0.4]),
    _quaternion(1.2, [0, 1, 1]),
]
WAYPOINTS = {
    "vector": POSITIONS,
    "orientation": QUATERNIONS,
    "pose": [np.concatenate([p, q]) for p, q in zip(POSITIONS, QUATERNIONS, strict=True)],
}
RATE_SIZE = {"vector": 3, "orientation": 3, "pose": 6}
VALUE_SIZE = {"vector": 3, "orientation": 4, "pose": 7}
DURATIONS = [1.0, 1.5, 0.8]
MAX_VELOCITY = {"vector": 0.3, "orientation": 1.0, "pose": [0.3, 0.3, 0.3, 1.0, 1.0, 1.0]}
MAX_ACCELERATION = {"vector": 0.8, "orientation": 2.0, "pose": [0.8, 0.8, 0.8, 2.0, 2.0, 2.0]}

#: name → (factory(kind), value kinds, continuity order, rests at interior waypoints)
CASES = {
    "minimum_jerk": (
        lambda kind: MinimumJerkTrajectory(
            waypoints=WAYPOINTS[kind], kind=kind, durations=DURATIONS
        ),
        ("vector", "orientation", "pose"),
        2,
        True,
    ),
    "minimum_jerk_through": (
        lambda kind: MinimumJerkTrajectory(
            waypoints=WAYPOINTS[kind], kind=kind, durations=DURATIONS, through_velocities=True
        ),
        ("vector",),
        2,
        False,
    ),
    "linear": (
        lambda kind: LinearTrajectory(waypoints=WAYPOINTS[kind], kind=kind, durations=DURATIONS),
        ("vector", "orientation", "pose"),
        0,
        False,
    ),
    "time_optimal": (
        lambda kind: TimeOptimalTrajectory(
            waypoints=WAYPOINTS[kind],
            kind=kind,
            max_velocity=MAX_VELOCITY[kind],
            max_acceleration=MAX_ACCELERATION[kind],
        ),
        ("vector", "orientation", "pose"),
        1,
        True,
    ),
    "time_optimal_spline": (
        lambda kind: TimeOptimalTrajectory(
            waypoints=WAYPOINTS[kind],
            kind=kind,
            path="spline",
            max_velocity=MAX_VELOCITY[kind],
            max_acceleration=MAX_ACCELERATION[kind],
        ),
        ("vector",),
        1,
        False,
    ),
    "gaussian_process": (
        lambda kind: GaussianProcessTrajectory(
            waypoints=WAYPOINTS[kind], kind=kind, durations=DURATIONS
        ),
        ("vector", "orientation", "pose"),
        2,
        False,
    ),
}
PARAMS = [
    pytest.param(name, kind, id=f"{name}-{kind}")
    for name, case in CASES.items()
    for kind in case[1]
]
_BUILT = {}


def build(name: str, kind: str):
    """The system of a case (built once: TOPPRA solves take a moment)."""
    if (name, kind) not in _BUILT:
        _BUILT[name, kind] = CASES[name][0](kind)
    return _BUILT[name, kind]


# ----- helpers ---------------------------------------------------------------------------------
class Probe:
    """Evaluates a trajectory system's outputs at given times on its own context."""

    def __init__(self, system):
        self.system = system
        self.context = system.CreateDefaultContext()

    def reference(self, t: float) -> np.ndarray:
        self.context.SetTime(t)
        return self.system.reference_output.Eval(self.context).copy()

    def split(self, t: float):
        r = self.reference(t)
        n, m = self.system.value_size, self.system.rate_size
        return r[:n], r[n : n + m], r[n + m :]

    def active(self, t: float) -> float:
        self.context.SetTime(t)
        return float(self.system.active_output.Eval(self.context)[0])

    def port(self, port, t: float) -> np.ndarray:
        self.context.SetTime(t)
        return port.Eval(self.context).copy()


def displacement(kind: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """b ⊖ a in rate coordinates, with the task's own log-map error for rotations."""
    if kind == "vector":
        return b - a
    if kind == "orientation":
        return rotation_error(quaternion_to_matrix(b), quaternion_to_matrix(a))
    return np.concatenate(
        [displacement("vector", a[:3], b[:3]), displacement("orientation", a[3:], b[3:])]
    )


def waypoint_times(system) -> np.ndarray:
    return system.default_plan.leg.waypoint_times


def interior_times(system, fractions=(0.13, 0.37, 0.77)) -> list[float]:
    """Times inside each segment, away from the waypoints (and from the switching time at
    mid-segment of a triangular time-optimal profile, where its acceleration jumps)."""
    times = waypoint_times(system)
    return [a + f * (b - a) for a, b in itertools.pairwise(times) for f in fractions]


# ----- boundary values -------------------------------------------------------------------------
@pytest.mark.parametrize("name, kind", PARAMS)
def test_waypoints_are_reached_at_their_times(name, kind):
    system = build(name, kind)
    probe = Probe(system)
    times = waypoint_times(system)
    waypoints = WAYPOINTS[kind]
    assert len(times) == len(waypoints)
    assert times[0] == 0.0 and times[-1] == pytest.approx(system.duration)
    tolerance = 1e-6 if name == "gaussian_process" else 1e-9
    rests = CASES[name][3]
    for k, (t, waypoint) in enumerate(zip(times, waypoints, strict=True)):
        value, rate, acc = probe.split(t)
        assert np.linalg.norm(displacement(kind, waypoint, value)) < tolerance, (k, value)
        if k in (0, len(waypoints) - 1) or rests:
            # At rest: at the ends for all (but the linear one's rate steps), everywhere for some.
            if name != "linear":
                assert np.linalg.norm(rate) < 1e-6, (k, rate)
        elif name in ("gaussian_process", "time_optimal_spline"):
            assert np.linalg.norm(rate) > 1e-3, (k, rate)  # passes without stopping
    # Before the start and after the end: the end waypoints, at rest.
    for t, waypoint in ((-0.5, waypoints[0]), (system.duration + 0.5, waypoints[-1])):
        value, rate, acc = probe.split(t)
        assert np.linalg.norm(displacement(kind, waypoint, value)) < tolerance
        assert not rate.any() and not acc.any()


def test_minimum_jerk_profile_is_scaled_by_the_duration():
    """Peak rate 1.875 d/T at T/2 and peak acceleration (10/√3) d/T² at s = 1/2 − √3/6."""
    d, T = np.array([0.3, -0.2, 0.1]), 2.5
    probe = Probe(MinimumJerkTrajectory(waypoints=[np.zeros(3), d], durations=T))
    _, rate, _ = probe.split(T / 2)
    np.testing.assert_allclose(rate, 1.875 * d / T, rtol=1e-12)
    s_peak = 0.5 - math.sqrt(3) / 6
    _, _, acc = probe.split(s_peak * T)
    np.testing.assert_allclose(acc, 10 / math.sqrt(3) * d / T**2, rtol=1e-12)


def test_through_velocities_follow_the_documented_rule():
    waypoints = [np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.array([3.0, 0.0])]
    system = MinimumJerkTrajectory(
        waypoints=waypoints, durations=[1.0, 2.0], through_velocities=True
    )
    _, rate, acc = Probe(system).split(1.0)
    # Slopes (1, 1) and (1, -0.5): harmonic mean where the signs agree, 0 where they do not.
    np.testing.assert_allclose(rate, [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)


# ----- continuity ------------------------------------------------------------------------------
@pytest.mark.parametrize("name, kind", PARAMS)
def test_continuity_as_promised(name, kind):
    """Mean-value bounds on a dense grid (no jump anywhere in what must be continuous), and
    one-sided limits at every waypoint and at the joins with the holds."""
    system = build(name, kind)
    probe = Probe(system)
    order = CASES[name][2]
    dt = 2e-3
    times = np.arange(-0.2, system.duration + 0.2, dt)
    samples = [probe.split(t) for t in times]
    values = np.array([s[0] for s in samples])
    rates = np.array([s[1] for s in samples])
    accs = np.array([s[2] for s in samples])
    steps = np.array(
        [np.linalg.norm(displacement(kind, a, b)) for a, b in itertools.pairwise(values)]
    )
    # The value moves by at most sup|rate| dt (quaternions included: no sign flip).
    assert steps.max() <= 1.02 * np.linalg.norm(rates, axis=1).max() * dt + 1e-12
    if kind != "vector":
        q = values[:, -4:]
        assert np.min(np.sum(q[:-1] * q[1:], axis=1)) > 0.99
    rate_steps = np.linalg.norm(np.diff(rates, axis=0), axis=1)
    acc_bound = np.linalg.norm(accs, axis=1).max() * dt
    if order >= 1:
        assert rate_steps.max() <= 1.05 * acc_bound + 1e-9
    else:
        assert rate_steps.max() > 10 * acc_bound + 0.01  # the linear rate does jump
    eps = 1e-8
    for t in waypoint_times(system):
        before, after = probe.split(t - eps), probe.split(t + eps)
        assert np.linalg.norm(displacement(kind, before[0], after[0])) < 1e-6
        if order >= 1:
            np.testing.assert_allclose(before[1], after[1], atol=1e-5)
        if order >= 2:
            np.testing.assert_allclose(before[2], after[2], atol=1e-5)


def test_linear_rate_is_constant_per_segment_and_its_acceleration_zero():
    system = build("linear", "vector")
    probe = Probe(system)
    times = waypoint_times(system)
    for k in range(len(times) - 1):
        expected = (POSITIONS[k + 1] - POSITIONS[k]) / DURATIONS[k]
        for f in (0.01, 0.5, 0.99):
            _, rate, acc = probe.split(times[k] + f * DURATIONS[k])
            np.testing.assert_allclose(rate, expected, rtol=1e-12)
            assert not acc.any()


# ----- derivatives by finite differences -------------------------------------------------------
@pytest.mark.parametrize("name, kind", PARAMS)
def test_rate_and_acceleration_match_finite_differences(name, kind):
    system = build(name, kind)
    probe = Probe(system)
    h = 1e-5
    for t in interior_times(system):
        _, rate, acc = probe.split(t)
        before, after = probe.split(t - h), probe.split(t + h)
        fd_rate = displacement(kind, before[0], after[0]) / (2 * h)
        fd_acc = (after[1] - before[1]) / (2 * h)
        np.testing.assert_allclose(rate, fd_rate, atol=1e-6, err_msg=f"t={t}")
        np.testing.assert_allclose(acc, fd_acc, atol=2e-5, err_msg=f"t={t}")


# ----- time-optimal ----------------------------------------------------------------------------
def _limit_ratios(system, kind, n=4000):
    probe = Probe(system)
    v = np.broadcast_to(np.asarray(MAX_VELOCITY[kind], dtype=float), (RATE_SIZE[kind],))
    a = np.broadcast_to(np.asarray(MAX_ACCELERATION[kind], dtype=float), (RATE_SIZE[kind],))
    samples = [probe.split(t) for t in np.linspace(0.0, system.duration, n)]
    return (
        max(np.max(np.abs(s[1]) / v) for s in samples),
        max(np.max(np.abs(s[2]) / a) for s in samples),
    )


@pytest.mark.parametrize(
    "name, kind",
    [PARAMS[i] for i, p in enumerate(PARAMS) if p.values[0].startswith("time_optimal")],
)
def test_time_optimal_respects_the_limits_and_reaches_them(name, kind):
    ratio_v, ratio_a = _limit_ratios(build(name, kind), kind)
    assert ratio_v <= 1 + 1e-9 and ratio_a <= 1 + 1e-9
    # Time-optimal: some coordinate is at a limit at some time.
    assert max(ratio_v, ratio_a) > 0.999


@pytest.mark.parametrize("kind", ["vector", "orientation", "pose"])
def test_time_optimal_is_not_slower_than_minimum_jerk_with_the_same_limits(kind):
    """Minimum-jerk segments timed by the same limits are a feasible (naive) timing of the
    same geodesic path: the time-optimal one is not longer."""
    naive = MinimumJerkTrajectory(
        waypoints=WAYPOINTS[kind],
        kind=kind,
        max_velocity=MAX_VELOCITY[kind],
        max_acceleration=MAX_ACCELERATION[kind],
    )
    ratio_v, ratio_a = _limit_ratios(naive, kind)
    assert ratio_v <= 1 + 1e-9 and ratio_a <= 1 + 1e-9  # the naive timing is feasible
    assert build("time_optimal", kind).duration <= naive.duration


def _trapezoid_time(length: float, v: float, a: float) -> float:
    """Rest-to-rest time over ``length`` with speed ≤ v and acceleration ≤ a."""
    if length * a >= v * v:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


def test_time_optimal_linear_path_matches_the_analytic_optimum():
    """On a straight segment the optimum is the trapezoid of the tightest coordinate."""
    v, a = MAX_VELOCITY["vector"], MAX_ACCELERATION["vector"]
    optimum = 0.0
    for p, q in itertools.pairwise(POSITIONS):
        d = np.abs(q - p)
        optimum += _trapezoid_time(1.0, np.min(v / d[d > 0]), np.min(a / d[d > 0]))
    duration = build("time_optimal", "vector").duration
    # Not faster than the optimum (the limits hold), and within 0.1 % of it.
    assert optimum * (1 - 1e-9) <= duration <= optimum * 1.001


def test_time_optimal_spline_is_not_slower_than_a_naive_feasible_timing():
    """A trapezoid in the path parameter with ṡ ≤ min v/|q'|, ṡ² ≤ min a/(2|q''|) and
    s̈ ≤ min a/(2|q'|) respects the limits everywhere: the time-optimal timing is not longer."""
    system = build("time_optimal_spline", "vector")
    leg = system.default_plan.leg
    s = np.linspace(leg.path.start_time(), leg.path.end_time(), 4001)
    d1 = np.max(np.abs(np.column_stack([leg.dpath.value(x)[:, 0] for x in s])), axis=1)
    d2 = np.max(np.abs(np.column_stack([leg.ddpath.value(x)[:, 0] for x in s])), axis=1)
    v, a = MAX_VELOCITY["vector"], MAX_ACCELERATION["vector"]
    s_dot = min(np.min(v / d1), np.min(np.sqrt(a / (2 * d2))))
    s_ddot = np.min(a / (2 * d1))
    naive = _trapezoid_time(s[-1] - s[0], s_dot, s_ddot)
    assert system.duration <= naive
    # And passing the waypoints without stopping beats stopping at each (the linear path).
    assert system.duration < build("time_optimal", "vector").duration


# ----- Gaussian process ------------------------------------------------------------------------
def test_gaussian_process_variance_and_weight():
    w0 = 2.0
    system = GaussianProcessTrajectory(waypoints=POSITIONS, durations=DURATIONS, weight=w0)
    probe = Probe(system)
    sigma2 = np.var(np.array(POSITIONS) - POSITIONS[0], axis=0, ddof=1)
    for t in waypoint_times(system):
        variance = probe.port(system.variance_output, t)
        assert np.all(variance >= 0) and np.all(variance <= 1e-8 * sigma2)
        np.testing.assert_allclose(probe.port(system.weight_output, t), w0, rtol=1e-6)
    mids = interior_times(system, fractions=(0.5,))
    for t in mids:
        variance = probe.port(system.variance_output, t)
        assert np.all(variance > 0.01 * sigma2) and np.all(variance <= sigma2)
        weight = probe.port(system.weight_output, t)
        np.testing.assert_allclose(weight, w0 / (1 + variance / (0.1 * sigma2)), rtol=1e-12)
        assert np.all(weight < 0.9 * w0)
    # Variances scale with the signal variance; the mean does not depend on it.
    scaled = Probe(
        GaussianProcessTrajectory(waypoints=POSITIONS, durations=DURATIONS, signal_variance=3.0)
    )
    np.testing.assert_allclose(
        scaled.port(scaled.system.variance_output, mids[0]) / 3.0,
        probe.port(system.variance_output, mids[0]) / sigma2,
        rtol=1e-9,
    )
    np.testing.assert_allclose(scaled.reference(mids[0]), probe.reference(mids[0]), atol=1e-12)


def test_gaussian_process_weight_drives_a_task_weight(icub_plant):
    from ocra_drake.model import RobotModel
    from ocra_drake.tasks.com import ComTask

    task = ComTask(model=RobotModel(icub_plant), name="com", kp=10.0)
    builder = DiagramBuilder()
    gp = builder.AddSystem(
        GaussianProcessTrajectory(waypoints=POSITIONS, durations=DURATIONS, weight=1.0)
    )
    builder.AddSystem(task)
    builder.Connect(gp.reference_output, task.GetInputPort("reference"))
    builder.Connect(gp.weight_output, task.GetInputPort("weight"))
    builder.Connect(gp.active_output, task.GetInputPort("active"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(0.5)
    expected = gp.weight_output.Eval(diagram.GetSubsystemContext(gp, context))
    in_effect = task.get_parameter(diagram.GetSubsystemContext(task, context), "weight")
    np.testing.assert_array_equal(in_effect, expected)
    assert np.all(in_effect < 1.0)


# ----- termination strategies ------------------------------------------------------------------
# 1-D waypoints 0 → 1 → 3, one second per segment: the forward pass takes T = 2 s.
LINE = [[0.0], [1.0], [3.0]]


def _line(termination, **kwargs):
    kwargs.setdefault("durations", 1.0)
    return Probe(MinimumJerkTrajectory(waypoints=LINE, termination=termination, **kwargs))


def _x(probe, t):
    return probe.split(t)[0][0]


@pytest.mark.parametrize(
    "termination", ["stop", "stop_and_deactivate", "wait", "wait_and_deactivate"]
)
def test_hold_strategies_hold_the_goal(termination):
    probe = _line(termination)
    assert probe.system.duration == 2.0
    assert _x(probe, 1.5) == pytest.approx(2.0)
    for t in (2.0, 2.5, 100.0):
        value, rate, acc = probe.split(t)
        assert value[0] == 3.0 and rate[0] == 0.0 and acc[0] == 0.0
    deactivates = termination.endswith("deactivate")
    assert probe.active(1.999) == 1.0
    assert probe.active(2.0) == (0.0 if deactivates else 1.0)
    assert probe.active(100.0) == (0.0 if deactivates else 1.0)


@pytest.mark.parametrize("termination", ["reverse", "reverse_and_stop", "reverse_and_deactivate"])
def test_reverse_strategies_come_back_once(termination):
    probe = _line(termination)
    assert probe.system.duration == 4.0
    for t in (0.3, 1.0, 1.7):
        forward, backward = probe.split(t), probe.split(4.0 - t)
        assert backward[0][0] == pytest.approx(forward[0][0], abs=1e-12)
        assert backward[1][0] == pytest.approx(-forward[1][0], abs=1e-12)
        assert backward[2][0] == pytest.approx(forward[2][0], abs=1e-12)
    assert _x(probe, 2.0) == 3.0 and _x(probe, 3.0) == pytest.approx(1.0)
    for t in (4.0, 10.0):
        value, rate, _ = probe.split(t)
        assert value[0] == 0.0 and rate[0] == 0.0
    expected_active = 0.0 if termination == "reverse_and_deactivate" else 1.0
    assert probe.active(3.9) == 1.0 and probe.active(4.0) == expected_active


def test_back_and_forth_is_periodic():
    probe = _line("back_and_forth")
    assert probe.system.duration == math.inf
    for t in (0.3, 1.2, 2.6, 3.5):
        for k in (1, 3):
            np.testing.assert_allclose(probe.reference(t + 4.0 * k), probe.reference(t), atol=1e-12)
    assert _x(probe, 2.0) == 3.0 and _x(probe, 4.0) == 0.0 and _x(probe, 6.0) == 3.0
    assert _x(probe, 5.0) == pytest.approx(1.0) and _x(probe, 7.0) == pytest.approx(1.0)
    assert all(probe.active(t) == 1.0 for t in (0.0, 2.0, 4.0, 50.0))


def test_cycle_returns_through_a_closing_segment():
    probe = _line("cycle", durations=[1.0, 1.0, 1.5])  # the closing segment 3 → 0 takes 1.5 s
    assert probe.system.duration == math.inf
    assert _x(probe, 1.0) == 1.0 and _x(probe, 2.0) == 3.0
    assert _x(probe, 2.75) == pytest.approx(1.5)  # halfway down the closing segment
    assert _x(probe, 3.5) == pytest.approx(0.0, abs=1e-12)
    assert _x(probe, 3.5 + 1.0) == pytest.approx(1.0)  # the next period
    for t in (0.4, 2.2, 3.1):
        np.testing.assert_allclose(probe.reference(t + 7.0), probe.reference(t), atol=1e-12)
    with pytest.raises(InvalidInputError, match=r"cycle: including the closing segment"):
        MinimumJerkTrajectory(waypoints=LINE, termination="cycle", durations=[1.0, 1.0])


def test_cycle_over_rotations_keeps_the_quaternion_continuous():
    system = MinimumJerkTrajectory(
        waypoints=QUATERNIONS, kind="orientation", durations=1.0, termination="cycle"
    )
    probe = Probe(system)
    period = 4.0
    q = np.array([probe.split(t)[0] for t in np.arange(0.0, 2.5 * period, 2e-3)])
    assert np.min(np.sum(q[:-1] * q[1:], axis=1)) > 0.999
    # Every period passes through the same rotations.
    np.testing.assert_allclose(
        np.abs(
            quaternion_to_matrix(probe.split(0.7 + period)[0])
            - quaternion_to_matrix(probe.split(0.7)[0])
        ),
        0.0,
        atol=1e-12,
    )


def test_wait_takes_new_waypoints_from_the_current_value():
    probe = _line("wait_and_deactivate")
    system, context = probe.system, probe.context
    context.SetTime(3.0)
    assert probe.active(3.0) == 0.0
    system.set_waypoints(context, [[5.0], [4.0]])
    assert system.end_time(context) == 5.0
    assert _x(probe, 3.0) == 3.0 and probe.active(3.0) == 1.0
    assert _x(probe, 4.0) == 5.0 and _x(probe, 5.0) == 4.0
    assert probe.active(4.9) == 1.0 and probe.active(5.0) == 0.0


@pytest.mark.parametrize("termination", ["stop", "stop_and_deactivate", "reverse_and_stop"])
def test_stopping_strategies_refuse_new_waypoints_after_the_end(termination):
    probe = _line(termination)
    system, context = probe.system, probe.context
    context.SetTime(1.0)  # before the end: a new pass from the current value
    system.set_waypoints(context, [[-1.0]])
    assert _x(probe, 1.0) == pytest.approx(1.0) and _x(probe, 2.0) == -1.0
    context.SetTime(system.end_time(context) + 0.1)
    with pytest.raises(InvalidInputError, match=rf"termination '{termination}' stopped"):
        system.set_waypoints(context, [[2.0]])


def test_every_strategy_is_tested():
    tested = {
        "stop", "stop_and_deactivate", "wait", "wait_and_deactivate", "reverse",
        "reverse_and_stop", "reverse_and_deactivate", "back_and_forth", "cycle",
    }  # fmt: skip
    assert {t.value for t in Termination} == tested


def test_time_origin_is_the_initialization_or_an_absolute_start_time():
    def simulate(system, initial_time, t):
        builder = DiagramBuilder()
        builder.AddSystem(system)
        simulator = Simulator(builder.Build())
        simulator.get_mutable_context().SetTime(initial_time)
        simulator.Initialize()
        simulator.AdvanceTo(t)
        return system.reference_output.Eval(
            system.GetMyContextFromRoot(simulator.get_context())
        ).copy()

    reference = Probe(MinimumJerkTrajectory(waypoints=LINE, durations=1.0)).reference(0.5)
    latched = simulate(MinimumJerkTrajectory(waypoints=LINE, durations=1.0), 2.0, 2.5)
    np.testing.assert_allclose(latched, reference, atol=1e-12)
    absolute = MinimumJerkTrajectory(waypoints=LINE, durations=1.0, start_time=1.0)
    np.testing.assert_allclose(simulate(absolute, 0.0, 1.5), reference, atol=1e-12)
    before = Probe(absolute).split(0.7)
    assert before[0][0] == 0.0 and before[1][0] == 0.0


# ----- bad input -------------------------------------------------------------------------------
MJ, LIN, TO, GP = (
    MinimumJerkTrajectory,
    LinearTrajectory,
    TimeOptimalTrajectory,
    GaussianProcessTrajectory,
)
ORIENT = dict(kind="orientation")
LIMITS = dict(max_velocity=1.0, max_acceleration=1.0)
#: (class, keyword arguments, what the message must say)
BAD = [
    (MJ, dict(waypoints=[], durations=1.0), r"waypoints=\[\]: give at least two"),
    (MJ, dict(waypoints=[[0.0]], durations=1.0), r"give at least two"),
    (
        MJ,
        dict(waypoints=[[0.0, 0.0], [1.0]], durations=1.0),
        r"waypoints\[1\] = \[1\.0\]: expected 2",
    ),
    (
        MJ,
        dict(waypoints=[[0.0], [math.nan]], durations=1.0),
        r"waypoints\[1\] = \[nan\]: expected 1",
    ),
    (LIN, dict(waypoints=[[0.0], [math.inf]], durations=1.0), r"waypoints\[1\] = \[inf\]"),
    (
        MJ,
        dict(waypoints=[[1, 0, 0, 0], [0, 0, 0, 0]], durations=1.0, **ORIENT),
        r"waypoints\[1\] = \[0, 0, 0, 0\]: a quaternion of zero norm",
    ),
    (MJ, dict(waypoints=[[1, 0, 0], [1, 0, 0]], durations=1.0, **ORIENT), r"expected 4 finite"),
    (
        MJ,
        dict(waypoints=[np.zeros(6), np.zeros(6)], kind="pose", durations=1.0),
        r"waypoints\[0\] = .*expected 7 finite numbers",
    ),
    (MJ, dict(waypoints=LINE, kind="twist", durations=1.0), r"kind='twist': valid kinds"),
    (
        MJ,
        dict(waypoints=LINE, durations=0.0),
        r"durations=0\.0: every value must be finite and > 0",
    ),
    (MJ, dict(waypoints=LINE, durations=[1.0, -2.0]), r"durations=\[1\.0, -2\.0\]: every value"),
    (MJ, dict(waypoints=LINE, durations=[1.0, math.nan]), r"durations=\[1\.0, nan\]: every value"),
    (MJ, dict(waypoints=LINE, durations=[1.0, 1.0, 1.0]), r"\[1\.0, 1\.0, 1\.0\]: expected one"),
    (MJ, dict(waypoints=LINE, max_velocity=0.0), r"max_velocity=0\.0: every value"),
    (MJ, dict(waypoints=LINE, max_acceleration=-1.0), r"max_acceleration=-1\.0: every value"),
    (
        MJ,
        dict(waypoints=POSITIONS, max_velocity=[0.1, 0.1]),
        r"max_velocity=\[0\.1, 0\.1\]: expected a scalar or 3 values",
    ),
    (MJ, dict(waypoints=LINE), r"give durations, or max_velocity"),
    (MJ, dict(waypoints=LINE, durations=1.0, max_velocity=1.0), r"not both"),
    (MJ, dict(waypoints=LINE, durations=1.0, termination="loop"), r"termination='loop': valid"),
    (MJ, dict(waypoints=LINE, durations=1.0, start_time=math.nan), r"start_time=nan"),
    (
        MJ,
        dict(waypoints=QUATERNIONS, durations=1.0, through_velocities=True, **ORIENT),
        r"through_velocities=True needs kind='vector'",
    ),
    (LIN, dict(waypoints=LINE, **LIMITS), r"max_acceleration=1\.0: a linear trajectory"),
    (TO, dict(waypoints=LINE, max_velocity=1.0), r"give both max_velocity and max_acceleration"),
    (TO, dict(waypoints=LINE, durations=1.0, **LIMITS), r"durations=1\.0: a time-optimal"),
    (TO, dict(waypoints=LINE, max_velocity=1.0, max_acceleration=math.inf), r"=inf: every value"),
    (
        TO,
        dict(waypoints=QUATERNIONS, path="spline", **LIMITS, **ORIENT),
        r"path='spline' needs kind='vector'",
    ),
    (TO, dict(waypoints=LINE, path="bezier", **LIMITS), r"path='bezier': valid paths"),
    (GP, dict(waypoints=LINE, durations=1.0, length_scale=0.0), r"length_scale=0\.0: every value"),
    (
        GP,
        dict(waypoints=LINE, durations=1.0, length_scale=50.0),
        r"length_scale=50\.0 s is too long",
    ),
    (GP, dict(waypoints=LINE, durations=1.0, weight=-1.0), r"weight=-1\.0: every value"),
    (
        GP,
        dict(waypoints=LINE, durations=1.0, weight_variance=1.0),
        r"weight_variance needs weight=",
    ),
]


@pytest.mark.parametrize(
    "cls, kwargs, message", BAD, ids=[f"{c.__name__}-{i}" for i, (c, _, _) in enumerate(BAD)]
)
def test_bad_input_is_refused_with_a_clear_message(cls, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        cls(**kwargs)


def test_bad_new_waypoints_are_refused():
    probe = _line("wait")
    with pytest.raises(InvalidInputError, match=r"waypoints\[0\] = \[nan\]"):
        probe.system.set_waypoints(probe.context, [[math.nan]])
    with pytest.raises(InvalidInputError, match=r"give a waypoint"):
        probe.system.set_waypoints(probe.context, [])
    per_segment = Probe(MinimumJerkTrajectory(waypoints=LINE, durations=[1.0, 2.0]))
    with pytest.raises(InvalidInputError, match=r"give durations= for the new waypoints"):
        per_segment.system.set_waypoints(per_segment.context, [[1.0]])


# ----- simulation ------------------------------------------------------------------------------
def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_icub_left_hand_tracks_a_minimum_jerk_trajectory():
    """3 waypoints (a few cm apart), 1 s per segment, 2.5 s simulated: RMS error below 1 cm."""
    rms = _example("hand_waypoints").run(duration=2.5, segment_duration=1.0)
    assert rms < 0.01


def test_hand_waypoints_example_runs_headless(capsys):
    example = _example("hand_waypoints")
    assert example.main(["--duration", "0.4", "--segment-duration", "0.3"]) == 0
    assert "RMS tracking error" in capsys.readouterr().out

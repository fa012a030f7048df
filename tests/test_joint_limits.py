"""Joint position and velocity limits (JointPositionLimits, JointVelocityLimits).

Physics is the oracle: the bounds are checked against the integration of a
joint that follows them, against a brute-force search of the largest
acceleration after which the joint can still stop, and in simulation, where
the simulated plant has no joint limits of its own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeDelay, LogVectorOutput
from utils import TASKSETS

from ocra_drake import registry
from ocra_drake.config import ConfigError
from ocra_drake.constraints.joint_position_limits import (
    JointChains,
    JointPositionLimitsConfig,
    JointPositionLimitsTerm,
    braking_decelerations,
    joint_chains,
    ocra_acceleration_bound,
    position_acceleration_bound,
    viability_acceleration_bound,
)
from ocra_drake.constraints.joint_velocity_limits import (
    JointVelocityLimitsConfig,
    JointVelocityLimitsTerm,
)
from ocra_drake.model import Requirements, RobotModel, calc_robot_state
from ocra_drake.robots.generic import add_robot_simulation, make_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.tasks.full_posture import FullPostureTaskConfig
from ocra_drake.taskset import parse_taskset_string
from ocra_drake.terms import DV

POSITION = "JointPositionLimits"
VELOCITY = "JointVelocityLimits"
DT = 1e-3
REACH = str(TASKSETS / "reach_out_of_range.xml")


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


def _build(period=DT, torque_scale=1.0):
    return registry.BuildContext(period=period, torque_limit_scale=torque_scale)


def _position_term(model, period=DT, torque_scale=1.0, **fields):
    config = JointPositionLimitsConfig(name=POSITION, **fields)
    return JointPositionLimitsTerm(config, model, _build(period, torque_scale))


def _velocity_term(model, period=DT, torque_scale=1.0, **fields):
    config = JointVelocityLimitsConfig(name=VELOCITY, **fields)
    return JointVelocityLimitsTerm(config, model, _build(period, torque_scale))


def _state(model, q, v=None):
    v = np.zeros(model.nv) if v is None else v
    return calc_robot_state(model, Requirements(dynamics=True), np.concatenate([q, v]))


def _row(term, joint_name):
    return list(term.joints).index(term.model.actuated_index(joint_name))


def _set_joint(model, q, v, joint_name, angle, rate):
    j = model.actuated_index(joint_name)
    q, v = q.copy(), v.copy()
    q[model.actuated_position_indices[j]] = angle
    v[model.actuated_velocity_indices[j]] = rate
    return q, v


# ----------------------------------------------------------------------------- the formulas


def _step(d, v, a, dt, integration):
    """One period of a joint at distance d from its limit, velocity v toward it."""
    v_next = v + dt * a
    if integration == "exact":
        return d - dt * v - 0.5 * dt**2 * a, v_next
    return d - dt * v_next, v_next  # semi-implicit: q⁺ = q + Δt q̇⁺


def _viable(d, v, A):
    return d >= -1e-12 and (v <= 0.0 or v * v <= 2.0 * A * d + 1e-12)


def _largest_viable_acceleration(d, v, dt, A, integrations):
    """Bisection on a: the next sample is viable for every integration model."""

    def ok(a):
        return all(_viable(*_step(d, v, a, dt, m), A) for m in integrations)

    lo, hi = -1e7, 1e7
    assert ok(lo) and not ok(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize(
    ("integration", "models"),
    [("exact", ("exact",)), ("semi_implicit", ("semi",)), ("both", ("exact", "semi"))],
)
def test_viability_bound_is_the_largest_acceleration_after_which_the_joint_can_stop(
    integration, models
):
    rng = np.random.default_rng(3)
    for _ in range(300):
        A = rng.uniform(1.0, 300.0)
        d = rng.choice([rng.uniform(-0.01, 0.3), rng.uniform(0.0, 2e-4)])
        v = rng.uniform(-3.0, 3.0)
        expected = _largest_viable_acceleration(d, v, DT, A, models)
        bound = float(viability_acceleration_bound(d, v, DT, A, integration))
        assert bound == pytest.approx(expected, rel=1e-6, abs=1e-4), (d, v, A)


def test_bounds_match_the_formulas_on_hand_made_states():
    d, v, A, dt = 0.05, 0.8, 20.0, 1e-3
    del_prete = (
        -2 * dt * v - A * dt**2 + dt * math.sqrt(A**2 * dt**2 - 4 * A * dt * v + 8 * A * d)
    ) / (2 * dt**2)
    assert del_prete < 2 * (d - dt * v) / dt**2
    assert viability_acceleration_bound(d, v, dt, A, "exact") == pytest.approx(del_prete)
    w = -A * dt + math.sqrt(A**2 * dt**2 + 2 * A * d)
    semi = (w - v) / dt
    assert viability_acceleration_bound(d, v, dt, A, "semi_implicit") == pytest.approx(semi)
    assert viability_acceleration_bound(d, v, dt, A) == pytest.approx(del_prete)  # "exact"
    assert viability_acceleration_bound(d, v, dt, A, "both") == pytest.approx(min(del_prete, semi))
    # At rest 0.1 mm from the limit the position bound is the binding one.
    assert position_acceleration_bound(1e-4, 0.0, dt) == pytest.approx(200.0)
    assert position_acceleration_bound(1e-4, 0.0, dt, "semi_implicit") == pytest.approx(100.0)
    # OCRA: 2 (d − h v)/h² while the joint does not stop inside the horizon...
    h = 0.01
    assert ocra_acceleration_bound(0.2, 1.0, h) == pytest.approx(2 * (0.2 - h) / h**2)
    # ...and −v²/(2d) when, braking to rest at the horizon's end, it would reach its limit.
    assert ocra_acceleration_bound(0.004, 1.0, h) == pytest.approx(-1.0 / 0.008)
    assert ocra_acceleration_bound(0.005, 1.0, h) == pytest.approx(-1.0 / h)  # continuous
    assert ocra_acceleration_bound(0.005 + 1e-12, 1.0, h) == pytest.approx(-1.0 / h)


def test_near_a_limit_moving_toward_it_the_bound_asks_for_the_stopping_deceleration():
    for integration in ("exact", "semi_implicit", "both"):
        for d, v in ((0.01, 0.3), (0.002, 0.5), (0.05, 1.7)):
            need = v * v / (2 * d)
            # Braking with exactly what is needed: the bound is −need (semi-implicit
            # braking stops a little shorter, so that model allows slightly less).
            bound = float(viability_acceleration_bound(d, v, DT, need, integration))
            if integration == "semi_implicit":
                assert -need <= bound <= -0.9 * need
            else:
                assert bound == pytest.approx(-need, rel=1e-9)
            # With more deceleration available it need not brake yet; with less it
            # cannot stop any more and must brake harder than A.
            relaxed = float(viability_acceleration_bound(d, v, DT, 2 * need, integration))
            assert relaxed > -need
            short = float(viability_acceleration_bound(d, v, DT, 0.5 * need, integration))
            assert short < -need


@pytest.mark.parametrize("integration", ["exact", "semi_implicit", "both"])
def test_a_joint_following_the_bound_never_passes_its_limit_and_stops(integration):
    """q += Δt q̇ + ½Δt² a (or the semi-implicit step), a = the bound at every step."""
    rng = np.random.default_rng(5)
    A = rng.uniform(2.0, 200.0, 400)
    d, v = rng.uniform(0.0, 0.5, 400), rng.uniform(0.0, 3.0, 400)
    viable = v * v <= 2 * A * d  # start where the joint can still stop
    A, d0, v0 = A[viable], d[viable], v[viable]
    assert len(A) > 50
    models = ("exact", "semi") if integration == "both" else (integration[:5],)
    for model in models:
        d, v = d0.copy(), v0.copy()
        for _ in range(4000):
            a = viability_acceleration_bound(d, v, DT, A, integration)
            assert np.all(a >= -A * (1 + 1e-9)), "asked for more than the deceleration A"
            d, v = _step(d, v, a, DT, model)
            assert np.all(d >= -1e-12), "passed the limit"
        assert np.all(np.abs(v) < 1e-3) and np.all(d < 1e-3)  # stopped at the limit


# ----------------------------------------------------------------------------- on the iCub


def test_deceleration_bounds_keep_every_torque_of_the_chain_within_its_limits(model, standing_q):
    q, v = _set_joint(model, standing_q, np.zeros(model.nv), "l_elbow", 1.0, 0.5)
    state = _state(model, q, v)
    index = model.actuated_velocity_indices
    M = state.mass_matrix[np.ix_(index, index)]
    n = state.nonlinear_terms[index]
    lo, hi = 0.5 * model.torque_min, 0.5 * model.torque_max
    chains = JointChains(model)
    outboard = chains.outboard
    A = braking_decelerations(state, chains, lo, hi, 1.0, 0.0)
    assert np.all(A.planned_plus <= A.maximal_plus) and np.all(A.planned_minus <= A.maximal_minus)
    for i, name in enumerate(model.actuated_joint_names):
        chain = outboard[:, i] | outboard[i, :]
        chain[i] = True
        carriers = outboard[:, i].copy()
        carriers[i] = True
        for planned, maximal, sign in (
            (A.planned_plus[i], A.maximal_plus[i], -1.0),
            (A.planned_minus[i], A.maximal_minus[i], 1.0),
        ):
            # Braking joint i with the planned deceleration, the rest held: every
            # torque of its chain stays within the (scaled) limits, one reaches it.
            tau = n + sign * planned * M[:, i]
            assert np.all(tau[chain] >= lo[chain] - 1e-9) and np.all(tau[chain] <= hi[chain] + 1e-9)
            slack = np.minimum(tau - lo, hi - tau)[chain]
            assert slack.min() < 1e-9 or planned == 0.0, name
            tau = n + sign * maximal * M[:, i]
            assert np.all(tau[carriers] >= lo[carriers] - 1e-9), name
            assert np.all(tau[carriers] <= hi[carriers] + 1e-9), name
    # The arm joints are held back by the weak wrists (0.45-0.65 N·m).
    i = model.actuated_index("l_shoulder_pitch")
    assert A.planned_plus[i] < 0.2 * A.maximal_plus[i]
    # The safety factor and the floor.
    half = braking_decelerations(state, chains, lo, hi, 0.5, 0.0)
    assert np.allclose(half.maximal_plus, 0.5 * A.maximal_plus)
    floored = braking_decelerations(state, chains, lo, hi, 0.5, 1e3)
    assert np.all(floored.planned_plus >= 1e3)


def test_position_and_velocity_limits_share_one_deceleration_computation_per_state(
    model, standing_q
):
    lo, hi = 0.5 * model.torque_min, 0.5 * model.torque_max
    chains = joint_chains(model)
    assert joint_chains(model) is chains
    position = JointPositionLimitsTerm(JointPositionLimitsConfig(name="p"), model)
    velocity = JointVelocityLimitsTerm(JointVelocityLimitsConfig(name="v"), model)
    assert position.chains is chains and velocity.chains is chains
    states = [
        _state(model, *_set_joint(model, standing_q, np.zeros(model.nv), "l_elbow", a, r))
        for a, r in ((1.0, 0.5), (0.4, -2.0))
    ]
    for state in states:
        direct = braking_decelerations(state, JointChains(model), lo, hi, 1.0, 0.0)
        shared = chains.decelerations(state, lo, hi, 1.0, 0.0)
        for a, b in zip(shared, direct, strict=True):
            np.testing.assert_array_equal(a, b)
        assert chains.decelerations(state, lo, hi, 1.0, 0.0) is shared  # computed once
        # Other arguments at the same state are computed again, not taken from the last.
        half = chains.decelerations(state, lo, hi, 0.5, 0.0)
        np.testing.assert_allclose(half.maximal_plus, 0.5 * direct.maximal_plus)
    assert not np.array_equal(
        chains.decelerations(states[0], lo, hi, 1.0, 0.0).planned_plus,
        chains.decelerations(states[1], lo, hi, 1.0, 0.0).planned_plus,
    )


def test_the_term_gives_the_viability_bound_of_the_planned_deceleration(model, standing_q):
    term = _position_term(model, integration="exact")
    k = _row(term, "l_elbow")
    q_min = term.q_lower[k]
    # 0.1 rad above the elbow's lower limit, moving toward it at 0.5 rad/s.
    q, v = _set_joint(model, standing_q, np.zeros(model.nv), "l_elbow", q_min + 0.1, -0.5)
    state = _state(model, q, v)
    A = term.decelerations(state)
    assert A.planned_minus[k] > 0.25 / (2 * 0.1)  # viable for the planned deceleration
    lower, upper = term.bounds(state)
    expected = -viability_acceleration_bound(0.1, 0.5, DT, A.planned_minus[k], "exact")
    assert lower[k] == pytest.approx(float(expected), rel=1e-9)
    assert lower[k] < 0  # still free to accelerate toward the limit a little
    # Past the planned braking distance: it brakes with what it needs, at most Ā.
    q, v = _set_joint(model, standing_q, np.zeros(model.nv), "l_elbow", q_min + 0.005, -0.5)
    state = _state(model, q, v)
    A = term.decelerations(state)
    lower, upper = term.bounds(state)
    need = 0.25 / (2 * 0.005)
    assert need > A.planned_minus[k]
    assert lower[k] == pytest.approx(min(need, A.maximal_minus[k]), rel=1e-6)
    assert upper[k] > 1e3  # the upper limit is far


def _joint_walk(model, standing_q, term, joint_name, toward_upper, integration):
    """Integrates one joint of the robot (the rest fixed) with a = its bound every step."""
    k = _row(term, joint_name)
    j = term.joints[k]
    qi, vi = model.actuated_position_indices[j], model.actuated_velocity_indices[j]
    limit = term.q_upper[k] if toward_upper else term.q_lower[k]
    sign = 1.0 if toward_upper else -1.0
    q, v = standing_q.copy(), np.zeros(model.nv)
    q[qi] = limit - sign * 0.3
    v[vi] = sign * 1.5
    ctx = model.plant.CreateDefaultContext()
    excursion, worst_brake = -np.inf, 0.0
    for _ in range(1200):
        state = calc_robot_state(model, Requirements(dynamics=True), np.concatenate([q, v]), ctx)
        lower, upper = term.bounds(state)
        a = upper[k] if toward_upper else lower[k]
        A = term.decelerations(state)
        maximal = A.maximal_plus[k] if toward_upper else A.maximal_minus[k]
        worst_brake = max(worst_brake, -sign * a / maximal)
        if integration == "exact":
            q[qi] += DT * v[vi] + 0.5 * DT**2 * a
            v[vi] += DT * a
        else:
            v[vi] += DT * a
            q[qi] += DT * v[vi]
        excursion = max(excursion, sign * (q[qi] - limit))
    return excursion, sign * (q[qi] - limit), v[vi], worst_brake


@pytest.mark.parametrize("integration", ["exact", "semi_implicit"])
def test_icub_joints_driven_by_their_bounds_stop_at_their_limits(model, standing_q, integration):
    term = _position_term(model)  # the default: viability, "both"
    for joint_name, toward_upper in (("l_elbow", False), ("torso_yaw", True)):
        excursion, final, v, worst_brake = _joint_walk(
            model, standing_q, term, joint_name, toward_upper, integration
        )
        assert excursion <= 1e-9, joint_name  # never past the limit
        assert final > -1e-3 and abs(v) < 1e-3, joint_name  # stopped at it
        assert worst_brake <= 1.0 + 1e-9, joint_name  # never more than Ā


def _random_states(model, standing_q, rng, count):
    q_index = model.actuated_position_indices
    lo, hi = model.position_lower[q_index], model.position_upper[q_index]
    for _ in range(count):
        q, v = standing_q.copy(), np.zeros(model.nv)
        q[q_index] = rng.uniform(lo - 0.3, hi + 0.3)  # inside, near and past the limits
        v[model.actuated_velocity_indices] = rng.uniform(-4.0, 4.0, model.na)
        v[:6] = rng.normal(size=6)
        yield _state(model, q, v)


def test_lower_never_exceeds_upper_even_past_the_limits(model, standing_q):
    rng = np.random.default_rng(11)
    terms = [
        _position_term(model),
        _position_term(model, torque_scale=0.5, integration="exact"),
        _position_term(model, method="ocra"),
        _position_term(model, method="ocra", horizon=0.05, margin=0.02),
        _velocity_term(model),
        _velocity_term(model, torque_scale=0.5, scale=0.8),
    ]
    crossings = 0
    for state in _random_states(model, standing_q, rng, 60):
        for term in terms:
            lower, upper = term.bounds(state)
            assert not np.any(np.isnan(lower)) and not np.any(np.isnan(upper))
            assert np.all(lower <= upper), type(term).__name__
            cset = term.constraints(state, {})
            (c,) = cset.linear
            assert c.num_rows == term.shape[0].num_rows == len(term.joints)
            # The rows are the bounds on ν̇, scaled by each joint's inertia.
            inertia = state.mass_matrix[term.v_index, term.v_index]
            expected = np.zeros((len(term.joints), model.nv))
            expected[np.arange(len(term.joints)), term.v_index] = inertia
            np.testing.assert_array_equal(c.A[DV], expected)
            np.testing.assert_allclose(c.lower, inertia * lower)
            np.testing.assert_allclose(c.upper, inertia * upper)
        # Past a limit, moving further: the bound brings it back at the maximal
        # deceleration (never more).
        term = terms[0]
        lower, upper = term.bounds(state)
        A = term.decelerations(state)
        q, v = state.q[term.q_index], state.v[term.v_index]
        past = (q > term.q_upper) & (v > 0)
        crossings += int(np.sum(past))
        assert np.all(upper[past] <= 0.0)
        assert np.all(upper[past] >= -A.maximal_plus[past] * (1 + 1e-12))
    assert crossings > 50  # the random states did go past the limits


def test_velocity_bound_keeps_the_velocity_within_its_limits_after_one_step(model, standing_q):
    rng = np.random.default_rng(12)
    for scale in (1.0, 0.8):
        term = _velocity_term(model, scale=scale)
        assert term.v_upper[_row(term, "l_elbow")] == pytest.approx(scale * math.radians(100))
        v_min, v_max = term.v_lower, term.v_upper
        for state in _random_states(model, standing_q, rng, 30):
            v = state.v[term.v_index]
            lower, upper = term.bounds(state)
            inside = (v >= v_min) & (v <= v_max)
            for a in (lower, upper):
                v_next = v + DT * a
                assert np.all(v_next[inside] <= v_max[inside] + 1e-12)
                assert np.all(v_next[inside] >= v_min[inside] - 1e-12)
            # Too fast: it must slow down, by at most the maximal deceleration per period.
            fast = v > v_max
            assert np.all(upper[fast] < 0.0)
            assert np.all(v[fast] + DT * upper[fast] <= v[fast])


# ----------------------------------------------------------------------------- configuration


def test_configuration_is_checked():
    with pytest.raises(ConfigError, match=r"method='bogus'.*viability, ocra"):
        JointPositionLimitsConfig(name=POSITION, method="bogus")
    with pytest.raises(ConfigError, match=r"integration='rk4'"):
        JointPositionLimitsConfig(name=POSITION, integration="rk4")
    for field, bad in (("margin", -0.1), ("braking_fraction", 1.5), ("min_deceleration", 0.0)):
        with pytest.raises(ConfigError, match=field):
            JointPositionLimitsConfig(name=POSITION, **{field: bad})
    with pytest.raises(ConfigError, match=r"horizon=\(0.1, 0.2\)"):
        JointPositionLimitsConfig(name=POSITION, horizon=(0.1, 0.2))
    with pytest.raises(ConfigError, match=r"scale=0.0"):
        JointVelocityLimitsConfig(name=VELOCITY, scale=0.0)


def test_horizon_and_margin_are_checked_against_the_robot(model):
    with pytest.raises(ConfigError, match=r"horizon=0.0005.*control period"):
        _position_term(model, method="ocra", horizon=0.0005)
    with pytest.raises(ConfigError, match=r"margin=0.5 rad leaves no range.*wrist"):
        _position_term(model, margin=0.5)
    assert _position_term(model, method="ocra").horizon == pytest.approx(10 * DT)


def test_both_constraints_are_on_by_default_and_can_be_left_out(icub_plant):
    posture = '<task name="p" type="FullPosture"><params kp="1" weight="1"/></task>'
    wbc = WholeBodyController(plant=icub_plant, taskset=parse_taskset_string(posture, file="a"))
    assert {POSITION, VELOCITY} <= set(wbc.constraints)
    assert len(wbc.constraints[POSITION].term.joints) == 32
    wbc = WholeBodyController(
        plant=icub_plant, taskset=parse_taskset_string(posture, file="a"), joint_limits=False
    )
    assert not {POSITION, VELOCITY} & set(wbc.constraints)
    xml = (
        f'<tasks>{posture}<constraint type="{POSITION}"><params method="ocra" horizon="0.02" '
        f'integration="exact"/></constraint><constraint type="{VELOCITY}">'
        '<params enabled="false"/></constraint></tasks>'
    )
    wbc = WholeBodyController(plant=icub_plant, taskset=parse_taskset_string(xml, file="b"))
    assert VELOCITY not in wbc.constraints
    config = wbc.constraints[POSITION].config
    assert (config.method, config.horizon, config.integration) == ("ocra", 0.02, "exact")


def test_the_qp_keeps_one_copy_of_both_limits_rows_with_both_bounds(icub_plant, standing_q):
    posture = '<task name="p" type="FullPosture"><params kp="1" weight="1"/></task>'
    wbc = WholeBodyController(plant=icub_plant, taskset=parse_taskset_string(posture, file="a"))
    model = wbc.model
    # The elbow fast toward its limit (the velocity bound), the shoulder near its
    # upper limit (the position bound).
    q, v = _set_joint(model, standing_q, np.zeros(model.nv), "l_elbow", 1.0, 8.0)
    shoulder = model.plant.GetJointByName("l_shoulder_pitch")
    q[shoulder.position_start()] = model.position_upper[shoulder.position_start()] - 0.002
    v[shoulder.velocity_start()] = 0.5
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, np.concatenate([q, v]))
    wbc.ExecuteInitializationEvents(context)
    wbc.EvalUniquePeriodicDiscreteUpdate(context)
    qp = wbc.controller.last_problem(wbc.GetSubsystemContext(wbc.controller, context)).qp
    rows = dict(zip(qp.constraint_names, qp.constraint_rows, strict=True))
    assert rows[POSITION] == rows[VELOCITY]
    state = _state(model, q, v)
    position = wbc.constraints[POSITION].term.constraints(state, {}).linear[0]
    velocity = wbc.constraints[VELOCITY].term.constraints(state, {}).linear[0]
    np.testing.assert_array_equal(position.A[DV], velocity.A[DV])
    sl = rows[POSITION]
    np.testing.assert_allclose(qp.lower[sl], np.maximum(position.lower, velocity.lower))
    np.testing.assert_allclose(qp.upper[sl], np.minimum(position.upper, velocity.upper))
    # Each bound binds somewhere: the merged rows keep both constraints.
    assert np.any(velocity.upper < position.upper) and np.any(position.upper < velocity.upper)


def test_a_scaled_velocity_limit_with_a_joint_past_its_position_limit_is_feasible(
    icub_plant, standing_q
):
    """JointVelocityLimits at scale 0.5, r_hip_pitch 10 mrad past its upper limit and
    coming back at 0.6 of its velocity limit (faster than the scaled limit): the position
    row must not ask to come back faster than the velocity row allows, so the shared row's
    bounds intersect and the QP solves with every limit (no relaxation).

    Broken by: the position row's fallback clamped with the unscaled velocity limit
    (then [-13580, -62.6] meets [48.6, 6375]: an empty row, an infeasible QP)."""
    xml = (
        '<task name="p" type="FullPosture"><params kp="1" weight="1"/></task>'
        '<constraint type="JointVelocityLimits"><params scale="0.5"/></constraint>'
    )
    wbc = WholeBodyController(
        plant=icub_plant, taskset=parse_taskset_string(xml, file="a"), solver="daqp"
    )
    model = wbc.model
    j = model.actuated_index("r_hip_pitch")
    q_upper = model.position_upper[model.actuated_position_indices[j]]
    v_max = model.velocity_upper[model.actuated_velocity_indices[j]]
    q, v = _set_joint(
        model, standing_q, np.zeros(model.nv), "r_hip_pitch", q_upper + 0.01, -0.6 * v_max
    )
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, np.concatenate([q, v]))
    wbc.ExecuteInitializationEvents(context)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    qp = wbc.controller.last_problem(wbc.GetSubsystemContext(wbc.controller, context)).qp
    rows = dict(zip(qp.constraint_names, qp.constraint_rows, strict=True))[POSITION]
    assert np.all(qp.lower[rows] <= qp.upper[rows])
    status = wbc.GetOutputPort("status").Eval(context)
    assert status.success and status.limit_relaxations == 0


# ----------------------------------------------------------------------------- simulation


def _reach(**fields):
    return run_simulation(
        SimScenario(taskset=[REACH], duration=4.0, plant_joint_limits=False, **fields),
        progress=False,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    ("torque_limit_scale", "solver"),
    [
        (1.0, "osqp"),
        # At half the torque the wrists (0.23-0.33 N·m) saturate while the arms and
        # the torso rest at their limits. Measured: no failed QP with OSQP (the
        # default), DAQP or Clarabel; violation 0.74 mrad, velocity ratio 1.0 (one
        # backend here, to keep the suite short).
        (0.5, "osqp"),
    ],
)
def test_reaching_out_of_range_keeps_every_joint_within_its_limits(torque_limit_scale, solver):
    r = _reach(torque_limit_scale=torque_limit_scale, solver=solver)
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    assert r.max_joint_limit_violation_rad <= 1e-3, r.worst_joints
    assert r.max_joint_velocity_ratio <= 1.02, r.worst_joints
    # The target stays out of reach, and joints do reach their limits (within 1 mm).
    assert r.tasks["LeftHandReach"]["final_error"] > 0.1
    assert r.max_joint_limit_violation_rad > -1e-3
    assert r.max_torque_ratio <= 1.0 + 1e-9


@pytest.mark.slow
def test_without_the_limit_constraints_the_same_reach_goes_past_a_limit():
    r = _reach(joint_limit_constraints=False)
    assert r.completed, r.error
    assert r.max_joint_limit_violation_rad > 1e-3 or r.max_joint_velocity_ratio > 1.02


# ----------------------------------------------------------------------------- command delay
ONE_JOINT = TASKSETS.parent / "tests" / "data" / "models" / "one_joint.urdf"


class _Recorder(LeafSystem):
    """Sends 1, 2, 3, … N·m at its ticks (1 kHz) and records the velocity it reads."""

    def __init__(self):
        super().__init__()
        self.state_input = self.DeclareVectorInputPort("state", 2)
        self._tau = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(DT, 0.0, self._update)
        self.DeclareStateOutputPort("torque", self._tau)
        self.seen = []

    def _update(self, context, discrete_state):
        self.seen.append(float(self.state_input.Eval(context)[1]))
        discrete_state.get_mutable_vector(self._tau).SetFromVector([len(self.seen)])


@pytest.mark.parametrize("delay_ticks, command_delay", [(0, 0), (1, 2), (2, 3)])
def test_the_command_delay_of_a_drake_loop_is_measured(delay_ticks, command_delay):
    """Drake's semantics behind the default ``command_delay_periods=0``: a controller that
    feeds a discrete MultibodyPlant directly has its command (computed from the state it
    read) act from that very state; a ``DiscreteTimeDelay`` of N ticks in the torque path
    makes it act N + 1 periods later. Measured on the one-joint arm: the command k N·m
    (0.05 kg·m²) changes the velocity by 0.02 k rad/s per 1 ms step."""
    builder = DiagramBuilder()
    sim = add_robot_simulation(
        builder, ONE_JOINT, fixed_base=True, ground=False, joint_limits=False
    )
    recorder = builder.AddSystem(_Recorder())
    port = sim.plant.get_actuation_input_port(sim.model_instance)
    if delay_ticks:
        delay = builder.AddSystem(DiscreteTimeDelay(DT, delay_ticks, 1))
        builder.Connect(recorder.get_output_port(), delay.get_input_port())
        builder.Connect(delay.get_output_port(), port)
    else:
        builder.Connect(recorder.get_output_port(), port)
    builder.Connect(sim.plant.get_state_output_port(sim.model_instance), recorder.state_input)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(8 * DT)
    seen = np.array(recorder.seen)
    # Command k (sent at tick k-1) first acts in the step after the state read at tick
    # k-1+D: the velocity read then grows by 0.02 k from the next reading on.
    steps = np.diff(seen) / (DT / 0.05)
    expected = np.concatenate([np.zeros(command_delay), np.arange(1, steps.size + 1)])
    np.testing.assert_allclose(steps, expected[: steps.size], atol=1e-9)


def _drive_into_the_limit(delay_ticks: int, command_delay: int, duration: float = 1.0):
    """The one-joint arm asked by a posture task for 1 rad (limit 0.5 rad), torques
    through ``delay_ticks`` of actuator delay, the controller told ``command_delay``:
    (largest q past the limit, rad; largest |q̇| over the last 0.3 s, rad/s)."""
    builder = DiagramBuilder()
    sim = add_robot_simulation(
        builder, ONE_JOINT, fixed_base=True, ground=False, joint_limits=False
    )
    posture = FullPostureTaskConfig(name="Posture", kp=400.0, desired=(1.0,))
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=make_control_plant(ONE_JOINT, fixed_base=True),
            taskset=[posture],
            solver="daqp",
            command_delay_periods=command_delay,
        )
    )
    state = sim.plant.get_state_output_port(sim.model_instance)
    builder.Connect(state, wbc.GetInputPort("estimated_state"))
    port = sim.plant.get_actuation_input_port(sim.model_instance)
    if delay_ticks:
        delay = builder.AddSystem(DiscreteTimeDelay(DT, delay_ticks, 1))
        builder.Connect(wbc.GetOutputPort("actuation"), delay.get_input_port())
        builder.Connect(delay.get_output_port(), port)
    else:
        builder.Connect(wbc.GetOutputPort("actuation"), port)
    log = LogVectorOutput(state, builder, publish_period=DT)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    q, v = log.FindLog(simulator.get_context()).data()
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(simulator.get_context()))
    assert status.total_failures == 0
    return float(q.max() - 0.5), float(np.abs(v[-300:]).max())


@pytest.mark.parametrize("delay_ticks, command_delay", [(0, 0), (1, 2)])
def test_a_joint_driven_into_its_limit_stays_within_it_under_the_loops_command_delay(
    delay_ticks, command_delay
):
    """Drake simulation: the arm reaches its limit at speed and stops there, within
    1e-5 rad and without oscillating (|q̇| ≤ 1 mrad/s over the last 0.3 s), whether the
    torques reach the plant at once or through a delay the controller knows (its joint
    limits then predict the state the commands in flight lead to).

    Broken by: the bounds taken at the measured state under a delay (20 mrad past the
    limit and a limit cycle of about 0.2 rad/s, checked below), or a prediction when
    there is no delay."""
    overshoot, speed = _drive_into_the_limit(delay_ticks, command_delay)
    assert overshoot <= 1e-5 and speed <= 1e-3, (overshoot, speed)
    if delay_ticks:  # the same loop with the bounds at the measured state
        overshoot, speed = _drive_into_the_limit(delay_ticks, 0)
        assert overshoot > 1e-3 and speed > 1e-2, (overshoot, speed)


def test_a_joint_following_its_bound_one_period_late_stays_within_its_limit():
    """A loop with exactly one period of command delay, integrated here (Drake's
    semi-implicit step, the arm's inertia and torque limit): each command, the largest
    acceleration the position-limit bound allows within the torque limit, acts one
    period after the state it was computed from, the bound told the command in flight.
    The joint stops within 1e-5 rad of its limit and comes to rest (what is left is a
    decaying ringing of a few µrad: the "both" bound asks a joint past its limit for
    the exact model's correction, twice the semi-implicit one).

    Broken by: the bound ignoring the command in flight (it passes the limit and keeps
    oscillating, checked below)."""
    model = RobotModel(make_control_plant(ONE_JOINT, fixed_base=True))
    term = JointPositionLimitsTerm(JointPositionLimitsConfig(name=POSITION), model, _build())
    inertia = calc_robot_state(model, Requirements(dynamics=True), np.zeros(2)).mass_matrix[0, 0]
    a_max = model.torque_max[0] / inertia

    def run(tell_the_bound: bool):
        q, v, in_flight = 0.0, 0.0, 0.0
        qs, vs = [], []
        for _ in range(1500):
            flight = np.array([[in_flight]]) if tell_the_bound else None
            state = calc_robot_state(
                model, Requirements(dynamics=True), np.array([q, v]), None, flight
            )
            _, upper = term.bounds(state)
            command = float(np.clip(upper[0], -a_max, a_max))  # the task wants +∞
            v += DT * in_flight  # the command sent a period ago acts now
            q += DT * v
            in_flight = command
            qs.append(q)
            vs.append(v)
        return max(qs) - term.q_upper[0], float(np.abs(vs[-300:]).max())

    overshoot, speed = run(True)
    assert overshoot <= 1e-5 and speed <= 1e-3, (overshoot, speed)
    overshoot, speed = run(False)
    assert overshoot > 1e-3 and speed > 1e-2, (overshoot, speed)

"""Finite-difference checks of every acceleration task's Jacobian and drift J̇ν.

Along a path of constant generalized velocity ν (ν̇ = 0) the task velocity
is J ν and its time derivative is exactly the drift J̇ν, so both are checked
against central differences along the exactly integrated path. Every
registered task type is covered through the example its module declares
(plus the variants below); a new type is covered as soon as it registers.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RotationMatrix

from ocra_drake import registry
from ocra_drake.model import Requirements, RobotModel, calc_robot_state
from ocra_drake.registry import Kind
from ocra_drake.tasks.base import AccelerationTerm
from ocra_drake.taskset import parse_taskset_string

H = 1e-5

#: Variants beyond each type's own example: axis subsets, offsets, frames.
VARIANTS = {
    "com_xz": '<task name="c" type="CoM"><params kp="1" axes="XZ"/></task>',
    "hand_offset": '<task name="h" type="Cartesian"><segment>l_hand</segment>'
    '<offset x="0.05" y="0.01" z="-0.02"/><params kp="1"/></task>',
    "sole_y": '<task name="s" type="Cartesian"><segment>r_sole</segment>'
    '<params kp="1" axes="Y"/></task>',
    "root": '<task name="r" type="Cartesian"><segment>root_link</segment>'
    '<offset x="0" y="0" z="-0.16"/><params kp="1"/></task>',
    "hand_rot_offset": '<task name="o" type="Orientation"><segment>r_hand_dh_frame</segment>'
    '<offset x="0" y="0" z="0" qw="0.988771" qx="0.149438" qy="0" qz="0"/>'
    '<params kp="1" axes="XY"/></task>',
}


def _config(xml: str):
    return parse_taskset_string(xml, file="example.xml").configs[0]


def acceleration_types():
    return [
        t
        for t in registry.types()
        if t.kind is Kind.TASK and issubclass(t.system.Term, AccelerationTerm)
    ]


def cases():
    out = {f"example:{t.name}": t.example_xml for t in acceleration_types()}
    out.update(VARIANTS)
    return out


CASES = cases()


def integrate_constant_velocity(plant, q0, v, t):
    """q(t) for ν(t) = v constant: revolute joints linear, free base exact."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    q = q0 + t * plant.MapVelocityToQDot(context, v)
    body = plant.get_body(sorted(plant.GetFloatingBaseBodies())[0])
    if body.has_quaternion_dofs():
        qs, vs = body.floating_positions_start(), body.floating_velocities_start_in_v()
        w_W = v[vs : vs + 3]
        angle = np.linalg.norm(w_W) * t
        rotation = (
            Quaternion(AngleAxis(angle, w_W / np.linalg.norm(w_W)).rotation())
            if angle != 0
            else Quaternion()
        )
        quat = rotation.multiply(Quaternion(q0[qs : qs + 4] / np.linalg.norm(q0[qs : qs + 4])))
        q[qs : qs + 4] = quat.wxyz()
        q[qs + 4 : qs + 7] = q0[qs + 4 : qs + 7] + t * v[vs + 3 : vs + 6]
    return q


def random_state(plant, standing_q, rng):
    model_q = standing_q.copy()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    revolute = np.isfinite(lower) & np.isfinite(upper)
    model_q[revolute] = rng.uniform(lower[revolute], upper[revolute])
    v = rng.normal(scale=0.8, size=plant.num_velocities())
    return model_q, v


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


def make_term(model, xml):
    config = _config(xml)
    info = registry.type_of_config(config)
    return info.system.Term(config, model, None)


def kinematics_at(term, model, q, v):
    state = calc_robot_state(model, term.requirements, np.concatenate([q, v]))
    return term.kinematics(state)


def test_every_acceleration_task_type_is_covered():
    covered = {_config(xml).__class__ for xml in CASES.values()}
    assert {t.config for t in acceleration_types()} <= covered
    assert len(acceleration_types()) >= 4


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("trial", range(3))
def test_jacobian_and_drift_match_finite_differences(case, trial, model, standing_q):
    term = make_term(model, CASES[case])
    plant = model.plant
    rng = np.random.default_rng(100 + trial)
    q, v = random_state(plant, standing_q, rng)
    kin = kinematics_at(term, model, q, v)
    q_plus = integrate_constant_velocity(plant, q, v, H)
    q_minus = integrate_constant_velocity(plant, q, v, -H)
    k_plus = kinematics_at(term, model, q_plus, v)
    k_minus = kinematics_at(term, model, q_minus, v)

    full_velocity_fd = term.value_difference(k_plus.value, k_minus.value) / (2 * H)
    rows = getattr(term, "rows", slice(None))
    velocity_fd = full_velocity_fd[rows]
    scale = max(1.0, np.abs(velocity_fd).max())
    np.testing.assert_allclose(kin.J @ v, velocity_fd, atol=1e-6 * scale)
    np.testing.assert_allclose(kin.velocity, velocity_fd, atol=1e-6 * scale)

    drift_fd = (k_plus.J @ v - k_minus.J @ v) / (2 * H)
    scale = max(1.0, np.abs(drift_fd).max())
    np.testing.assert_allclose(kin.Jdot_v, drift_fd, atol=1e-5 * scale)
    # A drift check that cannot fail would be worthless: a joint-space task has
    # no drift, every other one does.
    if np.abs(kin.J).sum(axis=1).max() > 1.0 + 1e-9 or np.count_nonzero(kin.J) > kin.J.shape[0]:
        assert np.abs(drift_fd).max() > 1e-3


def test_com_terms_match_drake(model, standing_q, rng):
    """The momentum-based CoM Jacobian/drift equal Drake's own functions."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant = model.plant
    q, v = random_state(plant, standing_q, rng)
    state = calc_robot_state(model, Requirements(com=True), np.concatenate([q, v]))
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    W = plant.world_frame()
    kv = JacobianWrtVariable.kV
    np.testing.assert_allclose(
        state.com.J,
        plant.CalcJacobianCenterOfMassTranslationalVelocity(context, kv, W, W),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        state.com.Jdot_v,
        plant.CalcBiasCenterOfMassTranslationalAcceleration(context, kv, W, W),
        atol=1e-10,
    )
    np.testing.assert_allclose(state.com.p_WCom, plant.CalcCenterOfMassPositionInWorld(context))


def test_point_kinematics_match_finite_differences(model, standing_q, rng):
    """A contact point's J and J̇ν (the ones the equation of motion uses)."""
    plant = model.plant
    key = Requirements.point("l_sole", [0.06, -0.02, 0.0])
    requirements = Requirements(points=(key,))
    q, v = random_state(plant, standing_q, rng)

    def point(qq):
        return calc_robot_state(model, requirements, np.concatenate([qq, v])).point(key)

    now, plus, minus = (
        point(q),
        point(integrate_constant_velocity(plant, q, v, H)),
        point(integrate_constant_velocity(plant, q, v, -H)),
    )
    np.testing.assert_allclose(now.J_WP @ v, (plus.p_WP - minus.p_WP) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(now.Jdot_v, (plus.J_WP @ v - minus.J_WP @ v) / (2 * H), atol=1e-5)
    # The frame's angular velocity is the rate of its rotation.
    w_fd = RotationMatrix(plus.R_WF @ minus.R_WF.T).ToAngleAxis()
    np.testing.assert_allclose(now.w_WF, w_fd.angle() * w_fd.axis() / (2 * H), atol=1e-6)


# ----- the drift's sign in the objective, against the plant alone ----------------------------
#: Tasks with a drift term, their gains zero: b = ξ̈_des − J̇ν = −J̇ν (the held reference has
#: no acceleration), so b must be minus the rate of the task velocity along ν constant.
DRIFT_TASKSET = (
    "<tasks>"
    '<task name="com" type="CoM"><params kp="0" kd="0" weight="1"/></task>'
    '<task name="hand" type="Cartesian"><segment>l_hand</segment>'
    '<offset x="0.05" y="0.01" z="-0.02"/><params kp="0" kd="0" weight="1"/></task>'
    '<task name="torso" type="Orientation"><segment>torso</segment>'
    '<params kp="0" kd="0" weight="1"/></task>'
    '<task name="foot" type="Pose"><segment>r_sole</segment><offset x="0.03" y="0" z="0"/>'
    '<params kp="0" kd="0" weight="1"/></task>'
    '<task name="momentum" type="AngularMomentum"><params kp="0" weight="1"/></task>'
    "</tasks>"
)


def plant_task_velocity(plant, name, q, v):
    """The velocity of each task of :data:`DRIFT_TASKSET` at (q, ν), from Drake alone:
    CoM velocity, a hand point's velocity, the torso's angular velocity, the foot
    point's velocity and the sole's angular velocity, the centroidal angular momentum."""
    from pydrake.multibody.tree import JacobianWrtVariable

    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    W, kv = plant.world_frame(), JacobianWrtVariable.kV

    def point(frame, p):
        F = plant.GetFrameByName(frame)
        return plant.CalcJacobianTranslationalVelocity(context, kv, F, p, W, W) @ v

    def angular(frame):
        F = plant.GetFrameByName(frame)
        return (plant.CalcJacobianSpatialVelocity(context, kv, F, np.zeros(3), W, W) @ v)[:3]

    if name == "com":
        return plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
    if name == "hand":
        return point("l_hand", [0.05, 0.01, -0.02])
    if name == "torso":
        return angular("torso")
    if name == "foot":
        return np.concatenate([point("r_sole", [0.03, 0.0, 0.0]), angular("r_sole")])
    com = plant.CalcCenterOfMassPositionInWorld(context)
    return plant.CalcSpatialMomentumInWorldAboutPoint(context, com).rotational()


@pytest.mark.parametrize("trial", range(2))
def test_each_objective_subtracts_the_drift_the_plant_gives(trial, icub_plant, standing_q):
    """b of each task with a drift (CoM, Cartesian, Orientation, Pose, AngularMomentum),
    gains zero, equals −d/dt (J(q(t)) ν) along ν constant, the rate measured by central
    differences of the task velocity computed by Drake alone (not by the library's
    kinematics), and A ν the task velocity.

    Broken by: the drift term's sign flipped in the objective (b = ξ̈_des + J̇ν), in the
    acceleration tasks or the angular-momentum task."""
    from ocra_drake.server import WholeBodyController
    from ocra_drake.terms import DV

    plant = icub_plant
    wbc = WholeBodyController(plant=plant, taskset=parse_taskset_string(DRIFT_TASKSET))
    q, v = random_state(plant, standing_q, np.random.default_rng(300 + trial))
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, np.concatenate([q, v]))
    wbc.ExecuteInitializationEvents(context)
    h = 1e-6
    q_plus = integrate_constant_velocity(plant, q, v, h)
    q_minus = integrate_constant_velocity(plant, q, v, -h)
    for name, task in wbc.tasks.items():
        objective = task.objective_output.Eval(wbc.GetSubsystemContext(task, context))
        rate = (
            plant_task_velocity(plant, name, q_plus, v)
            - plant_task_velocity(plant, name, q_minus, v)
        ) / (2 * h)
        scale = max(1.0, np.abs(rate).max())
        np.testing.assert_allclose(objective.b, -rate, atol=1e-5 * scale, err_msg=name)
        np.testing.assert_allclose(
            objective.A[DV] @ v, plant_task_velocity(plant, name, q, v), atol=1e-9, err_msg=name
        )
        assert np.abs(rate).max() > 1e-2, name  # a real drift: the sign matters

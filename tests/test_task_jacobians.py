"""Finite-difference checks of every task's Jacobian and drift term J̇ν.

Along a path of constant generalized velocity ν (ν̇ = 0) the task velocity
is J ν and its time derivative is exactly the drift J̇ν, so both are checked
against central differences along the exactly integrated path.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RotationMatrix

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks import CartesianTask, ComTask, FullPostureTask, OrientationTask

H = 1e-5


def integrate_constant_velocity(plant, q0, v, t):
    """q(t) for ν(t) = v constant: revolute joints linear, free base exact."""
    q = q0 + t * plant.MapVelocityToQDot(_context(plant, q0), v)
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


_CONTEXTS = {}


def _context(plant, q):
    ctx = _CONTEXTS.setdefault(id(plant), plant.CreateDefaultContext())
    plant.SetPositions(ctx, q)
    return ctx


def random_state(plant, standing_q, rng):
    model_q = standing_q.copy()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    revolute = np.isfinite(lower) & np.isfinite(upper)
    model_q[revolute] = rng.uniform(lower[revolute], upper[revolute])
    v = rng.normal(scale=0.8, size=plant.num_velocities())
    return model_q, v


def kinematics_at(task, model, q, v):
    state = RobotState(model)
    state.set_state(np.concatenate([q, v]))
    return task.calc_kinematics(state)


def value_difference(task, value_plus, value_minus):
    if isinstance(task, OrientationTask):
        angle_axis = RotationMatrix(value_plus @ value_minus.T).ToAngleAxis()
        return angle_axis.angle() * angle_axis.axis()
    return value_plus - value_minus


def make_tasks(model):
    return [
        ComTask(name="com", model=model, kp=1.0),
        ComTask(name="com_xz", model=model, kp=1.0, axes="XZ"),
        CartesianTask(name="hand", model=model, frame="l_hand", p_FP=[0.05, 0.01, -0.02], kp=1.0),
        CartesianTask(name="sole_y", model=model, frame="r_sole", kp=1.0, axes="Y"),
        CartesianTask(name="root", model=model, frame="root_link", p_FP=[0, 0, -0.16], kp=1.0),
        OrientationTask(name="torso", model=model, frame="torso", kp=1.0),
        OrientationTask(
            name="hand_rot_offset",
            model=model,
            frame="r_hand_dh_frame",
            R_FB=RotationMatrix.MakeXRotation(0.3).matrix(),
            kp=1.0,
            axes="XY",
        ),
        FullPostureTask(name="posture", model=model, kp=1.0),
    ]


TASK_NAMES = ["com", "com_xz", "hand", "sole_y", "root", "torso", "hand_rot_offset", "posture"]


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


@pytest.fixture(scope="module")
def tasks(model):
    return {t.get_name(): t for t in make_tasks(model)}


@pytest.mark.parametrize("name", TASK_NAMES)
@pytest.mark.parametrize("trial", range(3))
def test_jacobian_and_drift_match_finite_differences(name, trial, model, tasks, standing_q):
    task = tasks[name]
    plant = model.plant
    rng = np.random.default_rng(100 + trial)
    q, v = random_state(plant, standing_q, rng)
    kin = kinematics_at(task, model, q, v)
    q_plus = integrate_constant_velocity(plant, q, v, H)
    q_minus = integrate_constant_velocity(plant, q, v, -H)
    k_plus = kinematics_at(task, model, q_plus, v)
    k_minus = kinematics_at(task, model, q_minus, v)

    full_velocity_fd = value_difference(task, k_plus.value, k_minus.value) / (2 * H)
    rows = getattr(task, "rows", slice(None))
    velocity_fd = full_velocity_fd[rows]
    scale = max(1.0, np.abs(velocity_fd).max())
    np.testing.assert_allclose(kin.J @ v, velocity_fd, atol=1e-6 * scale)
    np.testing.assert_allclose(
        kin.velocity[rows] if kin.velocity.size > kin.J.shape[0] else kin.velocity,
        velocity_fd,
        atol=1e-6 * scale,
    )

    drift_fd = (k_plus.J @ v - k_minus.J @ v) / (2 * H)
    scale = max(1.0, np.abs(drift_fd).max())
    np.testing.assert_allclose(kin.Jdot_v, drift_fd, atol=1e-5 * scale)
    # A drift check that cannot fail would be worthless: this one is not zero
    # for the operational-space tasks.
    if name != "posture":
        assert np.abs(drift_fd).max() > 1e-3


def test_com_terms_match_drake(model, standing_q, rng):
    """The momentum-based CoM Jacobian/drift equal Drake's own functions."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant = model.plant
    q, v = random_state(plant, standing_q, rng)
    state = RobotState(model)
    state.set_state(np.concatenate([q, v]))
    p, J, Jdot_v = state.com()
    W = plant.world_frame()
    kv = JacobianWrtVariable.kV
    np.testing.assert_allclose(
        J, plant.CalcJacobianCenterOfMassTranslationalVelocity(state.context, kv, W, W), atol=1e-12
    )
    np.testing.assert_allclose(
        Jdot_v,
        plant.CalcBiasCenterOfMassTranslationalAcceleration(state.context, kv, W, W),
        atol=1e-10,
    )
    np.testing.assert_allclose(p, plant.CalcCenterOfMassPositionInWorld(state.context))


def test_point_contact_jacobian(model, standing_q, rng):
    """The contact point's J and J̇ν (shared with the equation of motion)."""
    plant = model.plant
    key = model.register_point("l_sole", np.array([0.06, -0.02, 0.0]))
    q, v = random_state(plant, standing_q, rng)

    def point(qq):
        s = RobotState(model)
        s.set_state(np.concatenate([qq, v]))
        return s.point_kinematics(key)

    now, plus, minus = (
        point(q),
        point(integrate_constant_velocity(plant, q, v, H)),
        point(integrate_constant_velocity(plant, q, v, -H)),
    )
    np.testing.assert_allclose(now.J_WP @ v, (plus.p_WP - minus.p_WP) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(now.Jdot_v, (plus.J_WP @ v - minus.J_WP @ v) / (2 * H), atol=1e-5)

"""AngularMomentum: the centroidal momentum k = A ν and its drift Ȧν against Drake and
finite differences, the task's law, one QP and two simulations."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from test_task_jacobians import integrate_constant_velocity, random_state
from utils import TASKSETS

from ocra_drake.exceptions import ConfigError
from ocra_drake.model import Requirements, RobotModel, calc_centroidal_by_bodies, calc_robot_state
from ocra_drake.robots.icub import icub_standing_positions
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.sim.run import build_simulation
from ocra_drake.tasks.angular_momentum import AngularMomentumTaskConfig, AngularMomentumTerm
from ocra_drake.taskset import read_taskset
from ocra_drake.terms import DV

H = 1e-5
CENTROIDAL = Requirements(centroidal=True)


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


def drake_momentum(plant, q, v) -> np.ndarray:
    """k about the CoM, world axes, from Drake's spatial momentum."""
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    p_WCom = plant.CalcCenterOfMassPositionInWorld(context)
    return plant.CalcSpatialMomentumInWorldAboutPoint(context, p_WCom).rotational()


def centroidal_at(model, q, v):
    return calc_robot_state(model, CENTROIDAL, np.concatenate([q, v])).centroidal


@pytest.mark.parametrize("trial", range(3))
def test_k_equals_drakes_angular_momentum_about_the_com(model, standing_q, trial):
    plant = model.plant
    q, v = random_state(plant, standing_q, np.random.default_rng(200 + trial))
    centroidal = centroidal_at(model, q, v)
    k = drake_momentum(plant, q, v)
    assert np.linalg.norm(k) > 0.1  # a moving robot: the check is not vacuous
    np.testing.assert_allclose(centroidal.A @ v, k, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(centroidal.k, k, rtol=1e-9, atol=1e-12)
    # A itself, column by column: k is linear in ν, so central differences in ν are exact.
    e = np.eye(model.nv)
    A_fd = np.column_stack(
        [
            (drake_momentum(plant, q, e[i]) - drake_momentum(plant, q, -e[i])) / 2
            for i in range(model.nv)
        ]
    )
    np.testing.assert_allclose(centroidal.A, A_fd, atol=1e-10)


@pytest.mark.parametrize("trial", range(3))
def test_the_floating_fast_path_equals_the_body_by_body_sum(model, standing_q, trial):
    plant = model.plant
    q, v = random_state(plant, standing_q, np.random.default_rng(300 + trial))
    fast = centroidal_at(model, q, v)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    slow = calc_centroidal_by_bodies(
        model, context, plant.CalcCenterOfMassPositionInWorld(context), v
    )
    assert model._base_rows is not None  # iCub takes the fast path
    np.testing.assert_allclose(fast.A, slow.A, atol=1e-10)
    np.testing.assert_allclose(fast.k, slow.k, atol=1e-10)
    np.testing.assert_allclose(fast.Adot_v, slow.Adot_v, atol=1e-8)


@pytest.mark.parametrize("trial", range(3))
def test_the_drift_is_the_rate_of_k_along_a_constant_velocity_path(model, standing_q, trial):
    """With ν constant, k̇ = A ν̇ + Ȧν = Ȧν: central differences of Drake's k and of A ν."""
    plant = model.plant
    q, v = random_state(plant, standing_q, np.random.default_rng(400 + trial))
    q_plus = integrate_constant_velocity(plant, q, v, H)
    q_minus = integrate_constant_velocity(plant, q, v, -H)
    Adot_v = centroidal_at(model, q, v).Adot_v
    k_rate = (drake_momentum(plant, q_plus, v) - drake_momentum(plant, q_minus, v)) / (2 * H)
    A_rate = (centroidal_at(model, q_plus, v).A - centroidal_at(model, q_minus, v).A) / (2 * H)
    scale = max(1.0, np.abs(k_rate).max())
    assert np.abs(k_rate).max() > 0.1  # a real drift
    np.testing.assert_allclose(Adot_v, k_rate, atol=1e-5 * scale)
    np.testing.assert_allclose(Adot_v, A_rate @ v, atol=1e-5 * scale)


def test_the_objective_is_the_first_order_law_on_the_selected_axes(model, standing_q, rng):
    config = AngularMomentumTaskConfig(name="k", kp=4.0, axes="xz", desired=(0.1, -0.2, 0.3))
    assert config.axes == "XZ"
    term = AngularMomentumTerm(config, model)
    q, v = random_state(model.plant, standing_q, rng)
    state = calc_robot_state(model, term.requirements, np.concatenate([q, v]))
    centroidal = state.centroidal
    reference = np.array([0.1, -0.2, 0.3, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(term.initial_reference(state), [0.1, -0.2, 0.3, 0, 0, 0])
    params = {s.name: s.default for s in term.parameter_specs()}
    objective = term.objective(state, reference, params)
    rows = [0, 2]
    np.testing.assert_array_equal(objective.A[DV], centroidal.A[rows])
    k_rate = reference[3:] + 4.0 * (reference[:3] - centroidal.k)
    np.testing.assert_allclose(objective.b, (k_rate - centroidal.Adot_v)[rows])
    np.testing.assert_allclose(term.error(state, reference), (reference[:3] - centroidal.k)[rows])


@pytest.mark.parametrize(
    ("fields", "field", "fragment"),
    [
        ({}, "kp", "kp is required"),
        ({"kp": 1.0, "axes": "XW"}, "axes", "subset of 'XYZ'"),
        ({"kp": (1.0, 2.0)}, "kp", "one value per axis (3)"),
        ({"kp": 1.0, "desired": (0.0, 1.0)}, "desired", "expected 3 values"),
    ],
)
def test_bad_configurations_name_the_field(fields, field, fragment):
    with pytest.raises(ConfigError) as info:
        AngularMomentumTaskConfig(name="k", **fields)
    assert info.value.field == field and fragment in str(info.value)


def test_a_qp_with_a_heavy_momentum_task_gives_the_desired_rate(icub_plant, standing_q):
    """At a moving state (k ≈ 0.1 N·m·s), A ν̇ + Ȧν = Kp (0 − k) within 1 % of its norm
    (≈ 1 N·m; what the QP's force regularization may pull), and the equation of motion
    holds to 1e-6 N (N·m) (DAQP, an exact active-set solver)."""
    task = AngularMomentumTaskConfig(name="k", kp=10.0, weight=10.0)
    wbc = WholeBodyController(
        plant=icub_plant,
        taskset=[*read_taskset(TASKSETS / "standing.xml").configs, task],
        solver="daqp",
    )
    context = wbc.CreateDefaultContext()
    v = np.zeros(icub_plant.num_velocities())
    arms = [icub_plant.GetJointByName(f"{s}_shoulder_pitch").velocity_start() for s in "lr"]
    v[arms] = 1.0  # both arms swing forward (below their 1.745 rad/s limit)
    wbc.GetInputPort("estimated_state").FixValue(context, np.concatenate([standing_q, v]))
    wbc.ExecuteInitializationEvents(context)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    assert wbc.GetOutputPort("status").Eval(context).success
    controller = wbc.controller
    state = controller.robot_state_input.Eval(wbc.GetSubsystemContext(controller, context))
    centroidal = calc_robot_state(wbc.model, CENTROIDAL, np.concatenate([standing_q, v])).centroidal
    assert np.linalg.norm(centroidal.k) > 0.05
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    desired = -10.0 * centroidal.k
    np.testing.assert_allclose(
        centroidal.A @ dv + centroidal.Adot_v, desired, atol=0.01 * np.linalg.norm(desired)
    )
    tau = wbc.GetOutputPort("actuation").Eval(context)
    forces = wbc.GetOutputPort("contact_forces").Eval(context).reshape(-1, 3)
    residual = state.mass_matrix @ dv + state.nonlinear_terms - wbc.model.B @ tau
    for name, f in zip(controller.contact_names, forces, strict=True):
        contact = wbc.contacts[name]
        residual -= contact.jacobian_output.Eval(wbc.GetSubsystemContext(contact, context)).J.T @ f
    assert np.abs(residual).max() < 1e-6


def test_standing_with_momentum_damping():
    """tasksets/standing_momentum.xml, 2.5 s: |k| < 1e-3 N·m·s after settling."""
    r = run_simulation(
        SimScenario(
            taskset=[str(TASKSETS / "standing_momentum.xml")], duration=2.5, settle_time=1.5
        ),
        progress=False,
    )
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    assert r.tasks["ComTask"]["max_error_after_settle"] < 5e-3
    assert r.tasks["MomentumDamping"]["max_error_after_settle"] < 1e-3


def momentum_after_an_arm_swing(taskset: str, times) -> np.ndarray:
    """|k| (N·m·s, the simulated plant's) at ``times`` after starting with both arms
    swinging forward at 1 rad/s."""
    diagram, plant, controller, instance = build_simulation(
        SimScenario(taskset=[str(TASKSETS / taskset)], duration=max(times))
    )
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, instance, icub_standing_positions(plant, instance))
    for side in "lr":
        joint = plant.GetJointByName(f"{side}_shoulder_pitch", instance)
        joint.set_angular_rate(context, 1.0)
    simulator.Initialize()
    norms = []
    for t in times:
        simulator.AdvanceTo(t)
        p_WCom = plant.CalcCenterOfMassPositionInWorld(context, [instance])
        k = plant.CalcSpatialMomentumInWorldAboutPoint(context, [instance], p_WCom).rotational()
        norms.append(np.linalg.norm(k))
    status = controller.GetOutputPort("status").Eval(controller.GetMyContextFromRoot(
        simulator.get_context()))  # fmt: skip
    assert status.total_failures == 0
    return np.array(norms)


def test_an_arm_swing_decays_at_the_tasks_rate():
    """k decays as k₀ e^(−kp t) with kp = 10 1/s (within 30 %), several times faster than
    under standing.xml alone."""
    times = [0.0, 0.1, 0.2, 0.3]
    damped = momentum_after_an_arm_swing("standing_momentum.xml", times)
    undamped = momentum_after_an_arm_swing("standing.xml", times)
    assert damped[0] == pytest.approx(undamped[0]) and damped[0] > 0.05
    np.testing.assert_allclose(damped[1:], damped[0] * np.exp(-10.0 * np.array(times[1:])),
                               rtol=0.3)  # fmt: skip
    assert damped[3] < 0.5 * undamped[3]

"""ContactWrench: the wrench map of a frame's contacts, the PI law of seed eq. 2, the
sensor of the simulated plant, configuration errors, one QP and one simulation."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ContactModel, CoulombFriction
from pydrake.multibody.tree import FixedOffsetFrame, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from utils import TASKSETS

from ocra_drake import registry
from ocra_drake.exceptions import ConfigError, TaskSetError
from ocra_drake.model import RobotModel, calc_robot_state
from ocra_drake.registry import BuildContext, Kind
from ocra_drake.sensors import ContactWrenchSensor
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.tasks.contact_wrench import (
    ContactWrenchTask,
    ContactWrenchTaskConfig,
    ContactWrenchTerm,
)
from ocra_drake.taskset import parse_taskset_string, read_taskset

DT = 1e-3


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


@pytest.fixture(scope="module")
def standing_configs():
    return read_taskset(TASKSETS / "standing.xml").configs


@pytest.fixture(scope="module")
def build(model, standing_configs):
    """The standing set's eight sole contacts, as the server builds them."""
    contacts = {}
    for config in standing_configs:
        info = registry.type_of_config(config)
        if info.kind is Kind.CONTACT:
            contacts[config.name] = info.system(model=model, config=config)
    return BuildContext(period=DT, contacts=contacts)


def defaults(term) -> dict:
    return {spec.name: spec.default for spec in term.parameter_specs()}


def random_forces(build, rng) -> dict:
    return {c.force_block: rng.normal(scale=50.0, size=c.term.force_size)
            for c in build.contacts.values()}  # fmt: skip


def apply(A: dict, forces: dict) -> np.ndarray:
    return sum(A_b @ forces[block] for block, A_b in A.items())


def test_the_force_rows_sum_the_frames_contacts_only(model, build, rng):
    term = ContactWrenchTerm(ContactWrenchTaskConfig(name="w", frame="l_sole"), model, build)
    left = [c for c in build.contacts.values() if c.frame_name == "l_sole"]
    assert set(term.wrench_map(None)) == {c.force_block for c in left} and len(left) == 4
    forces = random_forces(build, rng)
    np.testing.assert_allclose(
        apply(term.wrench_map(None), forces), sum(forces[c.force_block] for c in left)
    )
    z_only = ContactWrenchTerm(
        ContactWrenchTaskConfig(name="w", frame="r_sole", axes="Z"), model, build
    )
    right = [c for c in build.contacts.values() if c.frame_name == "r_sole"]
    np.testing.assert_allclose(
        apply(z_only.wrench_map(None), forces), [sum(forces[c.force_block][2] for c in right)]
    )


def test_the_moment_rows_are_the_moment_about_the_frame_origin(model, build, standing_q, rng):
    """Against a direct computation with the plant: Σ (p_WC − p_WFo) × f_C."""
    term = ContactWrenchTerm(
        ContactWrenchTaskConfig(name="w", frame="l_sole", moment=True), model, build
    )
    plant = model.plant
    q = standing_q.copy()
    q[7:] += rng.normal(scale=0.3, size=q.size - 7)  # a twisted leg: the sole is not level
    q[:4] = [0.9, 0.1, -0.3, 0.2] / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    x = np.concatenate([q, np.zeros(model.nv)])
    state = calc_robot_state(model, term.requirements, x)
    forces = random_forces(build, rng)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    sole = plant.GetFrameByName("l_sole")
    p_WFo = sole.CalcPoseInWorld(context).translation()
    moment, force = np.zeros(3), np.zeros(3)
    for contact in build.contacts.values():
        if contact.frame_name != "l_sole":
            continue
        p_WC = sole.CalcPoseInWorld(context).multiply(np.asarray(contact.config.p_FC))
        f = forces[contact.force_block]
        moment += np.cross(p_WC - p_WFo, f)
        force += f
    wrench = apply(term.wrench_map(state), forces)
    np.testing.assert_allclose(wrench, np.concatenate([moment, force]), atol=1e-10)
    assert np.linalg.norm(moment) > 1.0  # the check is not vacuous


def make_task(model, build, **fields):
    """A task system alone, at the standing state, initialized (reference latched)."""
    task = ContactWrenchTask(model=model, config=ContactWrenchTaskConfig(**fields), build=build)
    context = task.CreateDefaultContext()
    x = np.concatenate([model.plant.GetPositions(model.plant.CreateDefaultContext()),
                        np.zeros(model.nv)])  # fmt: skip
    task.robot_state_input.FixValue(context, calc_robot_state(model, task.term.requirements, x))
    task.ExecuteInitializationEvents(context)
    return task, context


def tick(task, context, ticks=1):
    for _ in range(ticks):
        context.SetDiscreteState(task.EvalUniquePeriodicDiscreteUpdate(context))
        # then the time moves on by one period, as in a Simulator (ramps follow the time)
        context.SetTime(context.get_time() + DT)


def test_the_integral_grows_by_epsilon_dt_per_tick(model, build):
    desired = np.array([1.0, -2.0, 200.0])
    ki = np.array([4.0, 0.0, 4.0])  # no integral on y: its row keeps no memory
    task, context = make_task(
        model, build, name="w", frame="l_sole", desired_force=desired, kp=0.3, ki=ki
    )
    epsilon = np.array([0.5, 1.0, -20.0])
    task.measured_input.FixValue(context, desired - epsilon)
    tick(task, context, 25)
    integral = 25 * epsilon * DT * (ki > 0)
    np.testing.assert_allclose(task.integral(context), integral, rtol=1e-12)
    objective = task.objective_output.Eval(context)
    np.testing.assert_allclose(objective.b, desired + 0.3 * epsilon + ki * integral)
    np.testing.assert_allclose(task.error_output.Eval(context), epsilon)
    # Inactive (after the 0.1 s transition): the integral is reset.
    task.set_active(context, False)
    tick(task, context, 110)
    np.testing.assert_array_equal(task.integral(context), np.zeros(3))


def test_the_integral_term_is_bounded_and_unwinds_at_once(model, build):
    task, context = make_task(
        model, build, name="w", frame="l_sole", axes="Z", desired_force=(0, 0, 200.0),
        kp=0.0, ki=10.0, integral_limit=30.0,
    )  # fmt: skip
    task.measured_input.FixValue(context, [0.0, 0.0, 100.0])  # ε = 100 N
    tick(task, context, 200)  # unbounded, Ki ∫ε would be 200 N
    np.testing.assert_allclose(10.0 * task.integral(context), [30.0])
    np.testing.assert_allclose(task.objective_output.Eval(context).b, [230.0])
    task.measured_input.FixValue(context, [0.0, 0.0, 300.0])  # ε = −100 N
    tick(task, context)
    np.testing.assert_allclose(task.integral(context), [3.0 - 100.0 * DT])
    # The default bound is 20 % of the robot's weight (N), 2 cm of it for moments (N·m).
    default = ContactWrenchTerm(
        ContactWrenchTaskConfig(name="w", frame="l_sole", moment=True), model, build
    )
    weight = model.total_mass * 9.81
    np.testing.assert_allclose(default.integral_limit, [0.02 * weight] * 3 + [0.2 * weight] * 3)


def test_without_measurement_the_law_is_feed_forward(model, build, rng):
    desired = np.array([0.0, 0.0, 190.0])
    task, context = make_task(
        model, build, name="w", frame="l_sole", desired_force=desired, kp=0.5, ki=20.0
    )
    tick(task, context, 10)
    np.testing.assert_array_equal(task.integral(context), np.zeros(3))
    np.testing.assert_allclose(task.objective_output.Eval(context).b, desired)
    assert np.isnan(task.error_output.Eval(context)).all()  # nothing to compare with
    # With the controller's commanded forces, the error is f_ref − Σ f_left.
    forces = rng.normal(scale=30.0, size=task.term.commanded_size)
    task.commanded_forces_input.FixValue(context, forces)
    names = list(build.contacts)
    left = sum(forces[3 * names.index(c) : 3 * names.index(c) + 3]
               for c in names if build.contacts[c].frame_name == "l_sole")  # fmt: skip
    np.testing.assert_allclose(task.error_output.Eval(context), desired - left)


@pytest.mark.parametrize(("ki", "expected_offset"), [(5.0, 0.0), (0.0, -20.0 / 1.2)])
def test_the_pi_loop_removes_a_constant_disturbance(model, build, ki, expected_offset):
    """A loop closed through a 'plant' that delivers the desired force one tick later, 20 N
    short: with Ki the measured force reaches f_ref; with Kp only it stays d/(1+Kp) off."""
    f_ref = np.array([0.0, 0.0, 194.6])
    task, context = make_task(
        model, build, name="w", frame="l_sole", desired_force=f_ref, kp=0.2, ki=ki
    )
    measured = np.zeros(3)
    for _ in range(3000):  # 3 s
        task.measured_input.FixValue(context, measured)
        b = task.objective_output.Eval(context).b
        tick(task, context)
        measured = b + np.array([0.0, 0.0, -20.0])
    np.testing.assert_allclose(measured - f_ref, [0.0, 0.0, expected_offset], atol=0.05)


@pytest.mark.parametrize(
    ("fields", "field", "fragment"),
    [
        ({"frame": "r_hand"}, "frame", "no contact of the controller is fixed in this frame"),
        ({"frame": "l_sole", "desired_moment": (0, 0, 1)}, "desired_moment", "moment=True"),
        ({"frame": "l_sole", "kp": (0.1, 0.2)}, "kp", "one value per row (3)"),
        ({"frame": "l_sole", "ki": -1.0}, "ki", ">= 0"),
        ({"frame": "l_sole", "desired_force": (1.0, 2.0)}, "desired_force", "expected 3"),
        ({"frame": ""}, "frame", "name the robot frame"),
    ],
)
def test_bad_configurations_name_the_field(model, build, fields, field, fragment):
    with pytest.raises(ConfigError, match=re.escape(fragment)) as info:
        ContactWrenchTerm(ContactWrenchTaskConfig(name="w", **fields), model, build)
    assert info.value.field == field


def test_xml_reading_and_its_errors(standing_configs, icub_plant):
    element = '<task name="w" type="ContactWrench">\n<segment>l_sole</segment>\n'
    config = parse_taskset_string(
        element + '<params moment="true" ki="2" integralLimit="50"/>\n'
        '<desired my="-3" fz="190"/>\n</task>', file="w.xml",
    ).configs[0]  # fmt: skip
    assert config.moment and config.ki == 2.0 and config.integral_limit == 50.0
    assert config.desired_force == (0.0, 0.0, 190.0)  # attributes not given are 0
    assert config.desired_moment == (0.0, -3.0, 0.0)
    for text, line, fragment in [
        (element + "<desired>1 2 3 4</desired>\n</task>", 3, "4 numbers"),
        (element + '<desired mx="1" fz="2"/>\n</task>', 3, "moment=True"),
        (element + '<offset x="0.1" y="0" z="0"/>\n</task>', 3, "<offset> is not used"),
    ]:
        with pytest.raises(TaskSetError, match=re.escape(fragment)) as info:
            parse_taskset_string(text, file="w.xml")
        assert str(info.value).startswith(f"w.xml:{line}: task 'w':"), str(info.value)
    # A frame without contacts is refused when the controller is built, naming the frame.
    lonely = parse_taskset_string(element.replace("l_sole", "r_hand") + "</task>", file="w.xml")
    with pytest.raises(TaskSetError, match="frame='r_hand': no contact"):
        WholeBodyController(plant=icub_plant, taskset=[*standing_configs, *lonely.configs])


def test_a_qp_with_a_heavy_wrench_task_gives_the_desired_sole_wrench(
    icub_plant, standing_q, standing_configs
):
    """60 % of the weight on the left sole, its centre of pressure 1 cm ahead of the sole
    origin and 1.5 cm inward (the right sole's can then balance the CoM, which stays
    between the feet): Σ f and Σ r × f within 0.05 N and 0.01 N·m, the equation of
    motion to 1e-6 N (N·m) (DAQP, an exact active-set solver)."""
    model = RobotModel(icub_plant)
    weight = model.total_mass * 9.81
    force = np.array([0.0, 0.0, 0.6 * weight])
    moment = np.cross([0.01, -0.015, 0.0], force)  # the sole is level, x forward, y left
    task = ContactWrenchTaskConfig(
        name="load", frame="l_sole", moment=True, desired_force=force,
        desired_moment=moment, weight=100.0,
    )  # fmt: skip
    wbc = WholeBodyController(plant=icub_plant, taskset=[*standing_configs, task], solver="daqp")
    context = wbc.CreateDefaultContext()
    x = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    wbc.ExecuteInitializationEvents(context)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    assert wbc.GetOutputPort("status").Eval(context).success
    forces = wbc.GetOutputPort("contact_forces").Eval(context).reshape(-1, 3)
    plant_context = icub_plant.CreateDefaultContext()
    icub_plant.SetPositions(plant_context, standing_q)
    sole = icub_plant.GetFrameByName("l_sole")
    X_WF = sole.CalcPoseInWorld(plant_context)
    total_force, total_moment, others = np.zeros(3), np.zeros(3), np.zeros(3)
    for name, f in zip(wbc.controller.contact_names, forces, strict=True):
        contact = wbc.contacts[name]
        if contact.frame_name != "l_sole":
            others += f
            continue
        total_force += f
        total_moment += np.cross(X_WF.rotation() @ np.asarray(contact.config.p_FC), f)
    np.testing.assert_allclose(total_force, force, atol=0.05)
    np.testing.assert_allclose(total_moment, moment, atol=0.01)
    assert others[2] == pytest.approx(0.4 * weight, abs=1.0)  # the right sole carries the rest
    error = wbc.GetOutputPort("error_load").Eval(context)  # no measurement: vs the command
    np.testing.assert_allclose(error, np.concatenate([moment, force]) -
                               np.concatenate([total_moment, total_force]), atol=1e-9)  # fmt: skip
    assert np.abs(eom_residual(wbc, context)).max() < 1e-6


def eom_residual(wbc, context) -> np.ndarray:
    """M ν̇ + n − B τ − Σ J_kᵀ f_k of the controller's last solution."""
    controller = wbc.controller
    state = controller.robot_state_input.Eval(wbc.GetSubsystemContext(controller, context))
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    forces = wbc.GetOutputPort("contact_forces").Eval(context)
    residual = state.mass_matrix @ dv + state.nonlinear_terms - wbc.model.B @ tau
    start = 0
    for name in controller.contact_names:
        contact = wbc.contacts[name]
        J = contact.jacobian_output.Eval(wbc.GetSubsystemContext(contact, context)).J
        residual -= J.T @ forces[start : start + J.shape[0]]
        start += J.shape[0]
    return residual


def resting_block(ground_first: bool):
    """A 2 kg block on four spheres, at rest on the ground after 1 s: the sensor's reading
    about a frame 10 cm ahead of the block's centre, and whether the block is body A of
    the contact pairs (the registration order decides it)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    plant.set_contact_model(ContactModel.kPoint)
    inertia = SpatialInertia(2.0, np.zeros(3), UnitInertia.SolidBox(0.2, 0.1, 0.05))
    block = plant.AddRigidBody("block", inertia)
    properties = ProximityProperties()
    AddContactMaterial(
        dissipation=10.0,
        point_stiffness=1e5,
        friction=CoulombFriction(1.0, 1.0),
        properties=properties,
    )

    def add_ground():
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(), HalfSpace(), "ground", properties
        )

    if ground_first:
        add_ground()
    for i, (x, y) in enumerate([(-0.1, -0.05), (0.1, -0.05), (0.1, 0.05), (-0.1, 0.05)]):
        plant.RegisterCollisionGeometry(
            block, RigidTransform([x, y, -0.03]), Sphere(0.01), f"s{i}", properties
        )
    if not ground_first:
        add_ground()
    plant.AddFrame(FixedOffsetFrame("ahead", block.body_frame(), RigidTransform([0.1, 0, 0])))
    plant.Finalize()
    sensor = builder.AddSystem(ContactWrenchSensor(plant=plant, frame="ahead", moment=True))
    sensor.connect(builder, plant)
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetFreeBodyPose(context, block, RigidTransform([0.0, 0.0, 0.0401]))
    simulator.AdvanceTo(1.0)
    results = plant.get_contact_results_output_port().Eval(context)
    assert results.num_point_pair_contacts() == 4
    block_is_a = {
        results.point_pair_contact_info(i).bodyA_index() == block.index() for i in range(4)
    }
    assert len(block_is_a) == 1
    wrench = sensor.wrench_output.Eval(sensor.GetMyContextFromRoot(simulator.get_context()))
    return wrench, block_is_a.pop()


def test_the_sensor_reads_a_resting_body_weight_and_moment():
    """F = m g up; about the frame 10 cm ahead (x) of the centre, the ground's reaction has
    the moment (0, 0.1 m · m g, 0). Both orders of the contact pair are covered."""
    weight = 2.0 * 9.81
    orders = set()
    for ground_first in (True, False):
        wrench, block_is_a = resting_block(ground_first)
        orders.add(block_is_a)
        np.testing.assert_allclose(wrench[3:], [0.0, 0.0, weight], atol=1e-3 * weight)
        np.testing.assert_allclose(wrench[:3], [0.0, 0.1 * weight, 0.0], atol=1e-3 * weight)
    assert orders == {True, False}


def test_standing_with_60_percent_of_the_weight_on_the_left_sole(model):
    """tasksets/standing_wrench.xml, 2.5 s: the left sole's measured load (the simulated
    plant's contact forces) is within 1 % of 60 % of the weight after settling."""
    path = TASKSETS / "standing_wrench.xml"
    r = run_simulation(
        SimScenario(taskset=[str(path)], duration=2.5, settle_time=1.5), progress=False
    )
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    assert r.tasks["ComTask"]["max_error_after_settle"] < 5e-3
    weight = model.total_mass * 9.81
    desired = read_taskset(path).config("LeftSoleLoad").desired_force[2]
    assert desired == pytest.approx(0.6 * weight, rel=1e-3)
    assert r.tasks["LeftSoleLoad"]["max_error_after_settle"] < 0.01 * desired
    # The monitor's own reading of the plant: the right sole carries the other 40 %.
    assert r.min_normal_force_n == pytest.approx(0.4 * weight, rel=0.02)

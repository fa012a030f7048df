"""The arm of models/arm/, the generic robot loader, and the arm reach example."""

from __future__ import annotations

import importlib.util
import logging
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.exceptions import InvalidInputError, ModelError
from ocra_drake.model import RobotModel
from ocra_drake.robots.arm import (
    ARM_HOME_JOINTS,
    ARM_JOINTS,
    ARM_MODEL_DIR,
    ARM_TOOL_FRAME,
    ARM_URDF,
    add_arm_simulation,
    arm_home_positions,
    make_arm_control_plant,
)
from ocra_drake.robots.generic import (
    add_robot,
    add_robot_simulation,
    make_control_plant,
    register_packages,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

REPO = Path(__file__).resolve().parents[1]


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def generator():
    return _load(ARM_MODEL_DIR / "generate_model.py", "arm_generate_model")


@pytest.fixture(scope="module")
def arm_plant():
    return make_arm_control_plant()


# ----- the model -------------------------------------------------------------------------------
def test_urdf_is_the_generator_output(generator):
    assert ARM_URDF.read_text() == generator.urdf_text(), (
        "models/arm/arm.urdf differs from its generator: run python models/arm/generate_model.py"
    )


def test_urdf_loads_in_drake_welded_to_the_world_without_warnings(generator, caplog):
    caplog.set_level(logging.WARNING, logger="drake")  # pydrake logs through logging
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    (instance,) = Parser(plant).AddModels(str(ARM_URDF))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", instance))
    plant.Finalize()
    assert [r.getMessage() for r in caplog.records if r.name == "drake"] == []
    assert plant.num_positions() == plant.num_velocities() == plant.num_actuators() == 6
    assert not plant.GetFloatingBaseBodies()
    assert plant.HasFrameNamed(ARM_TOOL_FRAME)
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(9.9)
    # Straight up at q = 0: the tool is 0.2 + 1.05 m above the base.
    tool = plant.GetFrameByName(ARM_TOOL_FRAME).CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(tool, [0.0, 0.0, 1.25], atol=1e-12)
    by_name = {j.name: j for j in generator.JOINTS}
    assert tuple(by_name) == ARM_JOINTS
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        spec = by_name[actuator.name()]
        joint = actuator.joint()
        assert joint.name() == spec.name
        assert actuator.effort_limit() == spec.effort > 0
        assert joint.position_lower_limits()[0] == spec.lower < 0 < spec.upper
        assert joint.position_upper_limits()[0] == spec.upper
        assert joint.velocity_upper_limits()[0] == spec.velocity > 0
        assert joint.default_damping() == spec.damping > 0
    # Every moving link has a positive-definite rotational inertia about its CoM.
    for link in generator.LINKS:
        body = plant.GetBodyByName(link.name)
        inertia = body.default_rotational_inertia()
        assert np.all(np.linalg.eigvalsh(inertia.CopyToFullMatrix3()) > 0)
        assert body.default_mass() == link.mass


def test_effort_limits_are_symmetric_and_above_gravity_at_every_posture(arm_plant, rng):
    """The actuators hold the arm against gravity anywhere in its joint range, with room."""
    np.testing.assert_array_equal(
        arm_plant.GetEffortLowerLimits(), -arm_plant.GetEffortUpperLimits()
    )
    context = arm_plant.CreateDefaultContext()
    lower, upper = arm_plant.GetPositionLowerLimits(), arm_plant.GetPositionUpperLimits()
    worst = np.zeros(6)
    for q in rng.uniform(lower, upper, size=(200, 6)):
        arm_plant.SetPositions(context, q)
        worst = np.maximum(worst, np.abs(arm_plant.CalcGravityGeneralizedForces(context)))
    assert np.all(worst < 0.5 * arm_plant.GetEffortUpperLimits())


# ----- the loader ------------------------------------------------------------------------------
def test_arm_plants_control_and_simulation_agree(arm_plant):
    builder = DiagramBuilder()
    sim = add_arm_simulation(builder)
    assert (sim.root_body, sim.fixed_base) == ("base_link", True)
    plant = sim.plant
    assert plant.time_step() == 1e-3 and arm_plant.time_step() == 0.0
    assert robot_names(arm_plant)[1] == ARM_JOINTS
    q = arm_home_positions(plant, sim.model_instance)
    np.testing.assert_array_equal(q, arm_home_positions(arm_plant))
    np.testing.assert_array_equal(q, [ARM_HOME_JOINTS[n] for n in ARM_JOINTS])
    a, b = plant.CreateDefaultContext(), arm_plant.CreateDefaultContext()
    plant.SetPositions(a, q)
    arm_plant.SetPositions(b, q)
    np.testing.assert_allclose(plant.CalcMassMatrix(a), arm_plant.CalcMassMatrix(b), atol=1e-14)
    tool = arm_plant.GetFrameByName(ARM_TOOL_FRAME).CalcPoseInWorld(b).translation()
    np.testing.assert_allclose(tool, [0.756, 0.0, 0.423], atol=1e-3)
    model = RobotModel(arm_plant)
    assert not model.is_floating and model.na == model.nv == 6
    np.testing.assert_array_equal(model.B, np.eye(6))


def test_floating_base_and_base_pose():
    X_WB = RigidTransform([0.1, -0.2, 1.0])
    plant = make_control_plant(ARM_URDF, fixed_base=False, base_pose=X_WB)
    assert plant.num_positions() == 13 and plant.num_velocities() == 12
    assert RobotModel(plant).is_floating
    context = plant.CreateDefaultContext()
    np.testing.assert_allclose(plant.GetPositions(context)[4:7], [0.1, -0.2, 1.0])
    fixed = make_control_plant(ARM_URDF, fixed_base=True, base_pose=X_WB)
    context = fixed.CreateDefaultContext()
    tool = fixed.GetFrameByName(ARM_TOOL_FRAME).CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(tool, [0.1, -0.2, 2.25], atol=1e-12)


def _arm_text() -> str:
    return ARM_URDF.read_text()


def test_a_file_without_actuators_is_refused_naming_the_fix(tmp_path):
    text = _arm_text()
    start = text.index("  <transmission")
    stripped = "".join(
        part.split("</transmission>\n", 1)[-1] for part in text[start:].split("  <transmission")
    )
    path = tmp_path / "no_actuators.urdf"
    path.write_text(text[:start] + stripped)
    assert "<transmission" not in path.read_text()
    with pytest.raises(ModelError, match=r"declares no actuator.*<transmission"):
        make_control_plant(path, fixed_base=True)


def test_a_joint_left_without_actuator_is_refused_unless_allowed(tmp_path, caplog):
    # Drake skips the transmission of a joint whose effort limit is 0, with a warning.
    caplog.set_level(logging.WARNING, logger="drake")
    path = tmp_path / "passive.urdf"
    path.write_text(_arm_text().replace('effort="8"', 'effort="0"'))
    with pytest.raises(ModelError, match=r"without an actuator: \['wrist_yaw'\]"):
        make_control_plant(path, fixed_base=True)
    plant = make_control_plant(path, fixed_base=True, allow_passive_joints=True)
    assert plant.num_actuators() == 5
    assert any("zero effort limit" in r.getMessage() for r in caplog.records)


def test_a_negative_effort_limit_is_refused(tmp_path):
    path = tmp_path / "negative.urdf"
    path.write_text(_arm_text().replace('effort="60"', 'effort="-60"', 1))
    with pytest.raises(ModelError, match="negative effort limit"):
        make_control_plant(path, fixed_base=True)


def test_bad_paths_and_arguments_are_refused(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        make_control_plant(tmp_path / "missing.urdf", fixed_base=True)
    with pytest.raises(InvalidInputError, match=r"base_pose=.*RigidTransform"):
        make_control_plant(ARM_URDF, fixed_base=True, base_pose=[0, 0, 1])
    with pytest.raises(InvalidInputError, match="time_step"):
        add_robot_simulation(DiagramBuilder(), ARM_URDF, fixed_base=True, time_step=0.0)
    plant = MultibodyPlant(0.0)
    plant.Finalize()
    with pytest.raises(ModelError, match="already finalized"):
        add_robot(plant, ARM_URDF, fixed_base=True)
    two = tmp_path / "two_roots.urdf"
    two.write_text(_arm_text().replace("</robot>", '<link name="loose"/>\n</robot>'))
    with pytest.raises(ModelError, match=r"2 root bodies \['base_link', 'loose'\]"):
        make_control_plant(two, fixed_base=True)


def test_a_file_that_welds_itself_to_the_world_is_fixed_base_as_it_is(tmp_path):
    welded = _arm_text().replace(
        "</robot>",
        '<link name="world"/>\n<joint name="to_world" type="fixed"><parent link="world"/>'
        '<child link="base_link"/><origin xyz="0 0 0.5"/></joint>\n</robot>',
    )
    path = tmp_path / "welded.urdf"
    path.write_text(welded)
    plant = make_control_plant(path, fixed_base=True)
    assert plant.num_positions() == 6
    tool = plant.GetFrameByName(ARM_TOOL_FRAME).CalcPoseInWorld(plant.CreateDefaultContext())
    np.testing.assert_allclose(tool.translation(), [0, 0, 1.75], atol=1e-12)
    with pytest.raises(ModelError, match="attaches its root body 'base_link' to the world"):
        make_control_plant(path, fixed_base=False)


_PENDULUM_SDF = """<?xml version="1.0"?>
<sdf version="1.7">
  <model name="pendulum">
    <link name="base"/>
    <link name="rod">
      <pose>0 0 -0.25 0 0 0</pose>
      <inertial>
        <mass>0.5</mass>
        <inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.001</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
    </link>
    <joint name="hinge" type="revolute">
      <parent>base</parent><child>rod</child>
      <axis><xyz>0 1 0</xyz><limit><lower>-3</lower><upper>3</upper>EFFORT</limit></axis>
    </joint>
  </model>
</sdf>
"""


def test_an_sdformat_file_loads_and_its_effort_limits_are_required(tmp_path):
    path = tmp_path / "pendulum.sdf"
    path.write_text(_PENDULUM_SDF.replace("EFFORT", "<effort>5</effort>"))
    plant = make_control_plant(path, fixed_base=True)
    assert (plant.num_positions(), plant.num_actuators()) == (1, 1)
    np.testing.assert_array_equal(plant.GetEffortUpperLimits(), [5.0])
    # SDFormat's default effort limit is infinite: refused.
    path.write_text(_PENDULUM_SDF.replace("EFFORT", ""))
    with pytest.raises(ModelError, match=r"without a finite effort limit > 0.*\('hinge', inf\)"):
        make_control_plant(path, fixed_base=True)


_CUBE_OBJ = """v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7
f 4 1 5\nf 4 5 8
"""


@pytest.mark.parametrize("with_package_xml", [False, True])
def test_package_uris_resolve_from_the_model_folder(tmp_path, with_package_xml):
    folder = tmp_path / "my_robot"
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "cube.obj").write_text(_CUBE_OBJ)
    name = "my_robot"
    if with_package_xml:
        name = "my_robot_description"
        (folder / "package.xml").write_text(
            f'<?xml version="1.0"?>\n<package format="2"><name>{name}</name><version>0.0.0'
            "</version><description>t</description><maintainer email='a@b.c'>a</maintainer>"
            "<license>BSD</license></package>\n"
        )
    mesh = (
        f'<visual><geometry><mesh filename="package://{name}/meshes/cube.obj" '
        'scale="0.01 0.01 0.01"/></geometry></visual>'
    )
    text = _arm_text().replace('<link name="tool"/>', f'<link name="tool">{mesh}</link>')
    (folder / "urdf").mkdir()
    path = folder / "urdf" / "robot.urdf" if with_package_xml else folder / "robot.urdf"
    path.write_text(text)
    sim = add_robot_simulation(DiagramBuilder(), path, fixed_base=True, ground=True)
    inspector = sim.scene_graph.model_inspector()
    tool = sim.plant.GetBodyByName("tool")
    assert len(sim.plant.GetVisualGeometriesForBody(tool)) == 1
    assert inspector.num_geometries() > 7
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    register_packages(parser, path, {"extra": tmp_path})
    assert parser.package_map().Contains(name) and parser.package_map().Contains("extra")
    with pytest.raises(ModelError, match="not a folder"):
        register_packages(parser, path, {"bad": tmp_path / "nope"})


# ----- the controller on the arm ---------------------------------------------------------------
def _controller(plant, **kwargs):
    frames, joints = robot_names(plant)
    taskset = read_taskset(TASKSETS_DIR / "arm_reach.xml", frames=frames, joints=joints)
    return WholeBodyController(plant=plant, taskset=taskset, **kwargs)


def _tick(wbc, q0, x):
    """A controller initialized at rest at q0, then ticked once at state x."""
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, np.concatenate([q0, np.zeros(q0.size)]))
    wbc.ExecuteInitializationEvents(context)
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    status = wbc.GetOutputPort("status").Eval(context)
    dv = wbc.GetOutputPort("accelerations").Eval(context).copy()
    tau = wbc.GetOutputPort("actuation").Eval(context).copy()
    return status, dv, tau


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_controller_accelerations_are_the_forward_dynamics_of_its_torques(arm_plant, rng, solver):
    """Fixed base, no contact: the QP's ν̇ is what Drake's forward dynamics gives for the
    torques sent (M ν̇ + C ν − τ_g + D ν = τ, damping included)."""
    wbc = _controller(arm_plant, solver=solver)
    q0 = arm_home_positions(arm_plant)
    for _ in range(3):
        x = np.concatenate([q0 + rng.uniform(-0.3, 0.3, 6), rng.normal(scale=0.5, size=6)])
        status, dv, tau = _tick(wbc, q0, x)
        assert status.success
        assert np.all(np.abs(tau) <= arm_plant.GetEffortUpperLimits())
        context = arm_plant.CreateDefaultContext()
        arm_plant.SetPositionsAndVelocities(context, x)
        arm_plant.get_actuation_input_port().FixValue(context, tau)
        vdot = arm_plant.EvalTimeDerivatives(context).CopyToVector()[6:]
        np.testing.assert_allclose(dv, vdot, atol=1e-6 * max(1.0, np.abs(vdot).max()))
        assert np.abs(vdot).max() > 0.5  # a real acceleration, not a trivial zero


def test_simulated_arm_finite_differences_converge_to_the_controller_accelerations(arm_plant, rng):
    """The discrete simulated arm, one step h with the controller's torques held:
    (v(h) − v(0))/h → ν̇ at first order in h (Drake treats joint damping implicitly,
    which makes the O(h) term large on the light wrist)."""
    wbc = _controller(arm_plant, solver="daqp")
    q0 = arm_home_positions(arm_plant)
    x = np.concatenate([q0 + rng.uniform(-0.3, 0.3, 6), rng.normal(scale=0.5, size=6)])
    status, dv, tau = _tick(wbc, q0, x)
    assert status.success
    errors = []
    for h in (1e-4, 1e-5):
        builder = DiagramBuilder()
        sim = add_arm_simulation(builder, time_step=h)
        simulator = Simulator(builder.Build())
        context = sim.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        sim.plant.SetPositionsAndVelocities(context, x)
        sim.plant.get_actuation_input_port().FixValue(context, tau)
        simulator.AdvanceTo(h)
        fd = (sim.plant.GetVelocities(context) - x[6:]) / h
        errors.append(np.abs(fd - dv).max())
    assert errors[1] < 0.02 * max(1.0, np.abs(dv).max())
    assert 5.0 < errors[0] / errors[1] < 20.0  # first order: 10x smaller for 10x smaller h


def test_arm_reach_example_reaches_within_5_mm():
    example = _load(REPO / "examples" / "arm_reach.py", "arm_reach_example")
    error = example.run(duration=1.0)
    assert math.isfinite(error) and error < 5e-3


def test_the_arm_runs_from_the_sim_command_with_a_fixed_base(tmp_path):
    """``ocra_drake.sim --robot FILE --fixed-base`` and the scenario file: the tool
    reaches its target within 5 mm, the arm does not "fall" (it has no floating base)."""
    import json

    from ocra_drake.sim.cli import main

    repo = Path(__file__).resolve().parents[1]
    out = tmp_path / "arm.json"
    args = [str(repo / "tasksets" / "arm_reach.xml"), "--robot", str(repo / "models/arm/arm.urdf")]
    args += ["--fixed-base", "--duration", "1.5", "--no-progress", "--json", str(out)]
    assert main(args) == 0
    report = json.loads(out.read_text())
    assert report["tasks"]["ToolReach"]["final_error"] < 5e-3
    assert report["tasks"]["ToolReach"]["max_error"] > 0.05  # it did move 5.4 cm
    out2 = tmp_path / "arm2.json"
    assert (
        main([str(repo / "diagrams" / "arm_reach.yaml"), "--no-progress", "--json", str(out2)]) == 0
    )
    assert json.loads(out2.read_text())["tasks"]["ToolReach"]["final_error"] < 5e-3


def test_a_floating_robot_without_contacts_is_warned_about():
    from ocra_drake.sim import SimScenario, run_simulation

    repo = Path(__file__).resolve().parents[1]
    report = run_simulation(
        SimScenario(
            taskset=[str(repo / "tasksets" / "arm_reach.xml")],
            robot=str(repo / "models/arm/arm.urdf"),
            duration=0.01,
        ),
        progress=False,
    )
    assert any("floating base but the task set declares no contact" in w for w in report.warnings)


def test_a_fixed_base_summary_and_plot_leave_out_feet_and_base(tmp_path):
    """The arm's summary has no foot, CoP, base-height or CoM rows (they read 0.0 N and
    0.000 m before), its plot no base-height panel, and the joint-limit row is a distance.

    Broken by: the rows printed whatever the base."""
    from PIL import Image

    from ocra_drake.sim import SimScenario, format_summary, plot_series, run_simulation

    repo = Path(__file__).resolve().parents[1]
    report = run_simulation(
        SimScenario(
            taskset=[str(repo / "tasksets" / "arm_reach.xml")],
            robot=str(repo / "models/arm/arm.urdf"),
            fixed_base=True,
            duration=0.05,
        ),
        progress=False,
    )
    assert report.floating_base is False
    summary = format_summary(report)
    for row in ("min foot normal", "min CoP margin", "max foot slip", "base height", "CoM offset"):
        assert row not in summary
    assert "fixed (welded to the world)" in summary
    assert report.max_joint_limit_violation_rad < 0.0
    assert f"{-report.max_joint_limit_violation_rad:.4f} rad inside the nearest limit" in summary
    assert "max excursion" not in summary
    fixed, floating = tmp_path / "fixed.png", tmp_path / "floating.png"
    plot_series(report.series, fixed, floating_base=False)
    plot_series(report.series, floating)
    assert Image.open(fixed).size[1] < Image.open(floating).size[1]  # two panels, not three

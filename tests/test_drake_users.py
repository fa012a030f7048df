"""What a Drake user does first: the one-call set-up, the one-shot tick, a task unit-tested
with FixValue alone, and references in Drake's types (docs/drake_users.md)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from utils import REPO, STANDING, TASKSETS, at_rest, make_controller, moving

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import calc_robot_state
from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController, controller_name
from ocra_drake.tasks.com import ComTask
from ocra_drake.taskset import read_taskset


def _icub_diagram(**options):
    """iCub on the ground and its controller, wired by AddToBuilder (the README's lines)."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)
    wbc = WholeBodyController.AddToBuilder(
        builder,
        plant=sim.plant,
        model_instance=sim.model_instance,
        control_plant=make_icub_control_plant(),
        taskset=read_taskset(STANDING),
        **options,
    )
    return builder.Build(), sim, wbc


def test_one_call_setup_in_under_ten_lines_stands_and_ticks():
    """The one-call set-up: 8 lines from nothing to a running, standing iCub.

    Broken by: AddToBuilder not connecting the actuation (the robot falls: base sinks)."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)
    control_plant, taskset = make_icub_control_plant(), read_taskset(STANDING)
    wbc = WholeBodyController.AddToBuilder(
        builder, plant=sim.plant, control_plant=control_plant, taskset=taskset
    )
    simulator = Simulator(builder.Build())
    context = sim.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    sim.plant.SetPositions(context, icub_standing_positions(sim.plant))
    simulator.AdvanceTo(0.03)
    # The checks (not part of the set-up).
    assert wbc.get_name() == "WholeBodyController_standing"
    status = wbc.status_output.Eval(wbc.GetMyContextFromRoot(simulator.get_context()))
    assert status.ticks == 30 and status.total_failures == 0
    base_z = sim.plant.GetPositions(context)[6]
    assert abs(base_z - icub_standing_positions(sim.plant)[6]) < 1e-3


def test_add_to_builder_names_from_the_taskset_unique_in_its_builder(icub_plant):
    """Broken by: the derived name not made unique (Build refuses two equal names), or a
    global counter (the name would depend on what ran before)."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)
    taskset = read_taskset(STANDING)
    first = WholeBodyController.AddToBuilder(
        builder, plant=sim.plant, control_plant=icub_plant, taskset=taskset
    )
    # A second controller of the same task set, its state and actuation fed by hand.
    second = builder.AddSystem(
        WholeBodyController(plant=icub_plant, taskset=taskset, name=controller_name(taskset) + "_2")
    )
    assert first.get_name() == "WholeBodyController_standing"
    assert second.get_name() == "WholeBodyController_standing_2"
    alone = WholeBodyController(plant=icub_plant, taskset=taskset)
    assert alone.get_name() == first.get_name()  # no counter: the same name every time
    with pytest.raises(InvalidInputError, match="name=''"):
        WholeBodyController(plant=icub_plant, taskset=taskset, name="")


def test_add_to_builder_refuses_a_control_plant_of_another_robot():
    """Broken by: the size check removed (Drake's Connect would say less)."""
    from ocra_drake.robots.generic import make_control_plant

    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)
    arm = make_control_plant(str(REPO / "models/arm/arm.urdf"), fixed_base=True)
    with pytest.raises(InvalidInputError, match=r"state of 77 .* control plant 12"):
        WholeBodyController.AddToBuilder(
            builder,
            plant=sim.plant,
            control_plant=arm,
            taskset=read_taskset(TASKSETS / "arm_reach.xml"),
        )


def test_drake_port_names_and_members(icub_plant):
    """Drake's controllers' port names, and the ports as members."""
    wbc = make_controller(icub_plant)
    assert wbc.estimated_state_input.get_name() == "estimated_state"
    assert wbc.actuation_output.get_name() == "actuation"
    assert wbc.actuation_output.size() == icub_plant.num_actuated_dofs()
    assert wbc.estimated_state_input.size() == (
        icub_plant.num_positions() + icub_plant.num_velocities()
    )
    for old in ("state", "torques"):
        assert not wbc.HasInputPort(old) and not wbc.HasOutputPort(old)


def test_one_shot_tick_is_the_first_simulated_tick_to_the_bit(icub_plant):
    """tick() on a Context with only the state fixed (no Simulator) computes the torques
    that a Simulator's first tick of the controller computes from that Context.

    Broken by: tick() skipping the initialization events (the tasks hold zero
    references: other torques), or returning the held command before the update."""
    x0 = moving(icub_plant, icub_standing_positions(icub_plant), seed=3)
    simulated_wbc = make_controller(icub_plant)
    context = simulated_wbc.CreateDefaultContext()
    simulated_wbc.estimated_state_input.FixValue(context, x0)
    Simulator(simulated_wbc, context).AdvanceTo(0.5e-3)  # the tick at t = 0 only
    simulated = simulated_wbc.actuation_output.Eval(context)

    wbc = make_controller(icub_plant)
    context = wbc.CreateDefaultContext()
    wbc.estimated_state_input.FixValue(context, x0)
    held = wbc.actuation_output.Eval(context).copy()
    result = wbc.tick(context)
    assert np.all(held == 0.0)  # what FixValue + Eval alone gives: the held command
    assert result.status.success and result.status.ticks == 1
    np.testing.assert_array_equal(result.actuation, simulated)
    np.testing.assert_array_equal(wbc.actuation_output.Eval(context), simulated)
    assert context.get_time() == pytest.approx(1e-3)
    assert np.abs(result.actuation).max() > 1.0  # a real command, not zeros
    assert result.accelerations.shape == (icub_plant.num_velocities(),)
    assert result.contact_forces.shape == (3 * len(wbc.controller.contact_names),)
    # The planned forces hold the robot up: their vertical sum is about its weight.
    weight = 9.81 * icub_plant.CalcTotalMass(icub_plant.CreateDefaultContext())
    assert result.contact_forces.reshape(-1, 3)[:, 2].sum() == pytest.approx(weight, rel=0.1)


def test_in_closed_loop_the_first_tick_reads_the_state_after_the_plants_first_step(
    icub_plant,
):
    """Drake's order at t = 0 in a closed loop: the discrete plant's step (an unrestricted
    update: it samples its outputs too) comes before the controller's discrete update,
    so the first tick latches the references at x(0) and solves at x(1 ms). tick() gives
    that command when the state is fixed that way (docs/drake_users.md).

    Broken by: the plant and the controller updated from one state (the latch-and-tick
    at x(0) would then match instead)."""
    diagram, sim, wbc = _icub_diagram()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = sim.plant.GetMyMutableContextFromRoot(root)
    x0 = moving(sim.plant, icub_standing_positions(sim.plant), seed=3)
    sim.plant.SetPositionsAndVelocities(plant_context, x0)
    simulator.AdvanceTo(0.5e-3)
    simulated = wbc.actuation_output.Eval(wbc.GetMyContextFromRoot(root))
    x1 = sim.plant.GetPositionsAndVelocities(plant_context)

    alone = make_controller(icub_plant)
    context = alone.CreateDefaultContext()
    alone.estimated_state_input.FixValue(context, x0)
    alone.ExecuteInitializationEvents(context)
    alone.estimated_state_input.FixValue(context, x1)
    np.testing.assert_array_equal(alone.tick(context).actuation, simulated)
    fresh = alone.CreateDefaultContext()
    alone.estimated_state_input.FixValue(fresh, x0)
    assert np.abs(alone.tick(fresh).actuation - simulated).max() > 1e-3


def test_tick_without_a_state_names_the_port(icub_plant):
    wbc = make_controller(icub_plant)
    with pytest.raises(InvalidInputError, match="'estimated_state' input port has no value"):
        wbc.tick(wbc.CreateDefaultContext())


def test_a_task_unit_tested_with_fixvalue_alone(icub_plant, standing_q):
    """One task system, its robot_state and reference fixed: its error and objective
    follow the PD law, with no controller and no Simulator.

    Broken by: the task reading another reference than its port's."""
    from ocra_drake.model import RobotModel

    model = RobotModel(icub_plant)
    task = ComTask(model=model, name="com", kp=50.0, kd=10.0)
    context = task.CreateDefaultContext()
    x = at_rest(icub_plant, standing_q)
    state = calc_robot_state(model, task.term.requirements, x)
    task.robot_state_input.FixValue(context, state)
    p = task.term.kinematics(state).value
    reference = np.concatenate([p + np.array([0.0, 0.01, 0.0]), np.zeros(6)])
    task.reference_input.FixValue(context, reference)
    np.testing.assert_allclose(task.error_output.Eval(context), [0.0, 0.01, 0.0], atol=1e-12)
    objective = task.objective_output.Eval(context)
    kin = task.term.kinematics(state)
    # b = kp ε + kd ε̇ − J̇ν (at rest ε̇ = 0, J̇ν = 0)
    np.testing.assert_allclose(objective.b, 50.0 * np.array([0.0, 0.01, 0.0]) - kin.Jdot_v)


# ----- references in Drake's types --------------------------------------------------------------
def test_reference_from_pose_reorders_drakes_spatial_vectors():
    """Drake's [ω; v] and [ω̇; a] become the tasks' [p; q; v; ω; a; ω̇] layout.

    Broken by: the translation and rotation halves taken in Drake's order."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.math import SpatialAcceleration, SpatialVelocity

    from ocra_drake.references import reference_from_pose

    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [1.0, 2.0, 3.0])
    V = SpatialVelocity(w=[0.1, 0.2, 0.3], v=[1.0, 2.0, 3.0])
    A = SpatialAcceleration(alpha=[-0.1, -0.2, -0.3], a=[-1.0, -2.0, -3.0])
    q = X.rotation().ToQuaternion().wxyz()
    pose = reference_from_pose("pose", X, V, A)
    np.testing.assert_array_equal(
        pose, [1, 2, 3, *q, 1, 2, 3, 0.1, 0.2, 0.3, -1, -2, -3, -0.1, -0.2, -0.3]
    )
    np.testing.assert_array_equal(
        reference_from_pose("orientation", X, V, A), [*q, 0.1, 0.2, 0.3, -0.1, -0.2, -0.3]
    )
    np.testing.assert_array_equal(
        reference_from_pose("position", X, V.get_coeffs(), None), [1, 2, 3, 1, 2, 3, 0, 0, 0]
    )
    with pytest.raises(InvalidInputError, match=r"kind='twist'.*valid choices"):
        reference_from_pose("twist", X)
    with pytest.raises(InvalidInputError, match=r"V_WB=.*\[ω; v\]"):
        reference_from_pose("pose", X, [1.0, 2.0])


def test_trajectory_reference_of_a_piecewise_pose_and_a_polynomial():
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

    from ocra_drake.references import TrajectoryReference

    X0 = RigidTransform([0.1, 0.2, 0.5])
    X1 = RigidTransform(RotationMatrix.MakeZRotation(0.2), [0.13, 0.2, 0.54])
    trajectory = PiecewisePose.MakeCubicLinearWithEndLinearVelocity(
        [1.0, 3.0], [X0, X1], np.zeros(3), np.zeros(3)
    )
    system = TrajectoryReference(trajectory=trajectory, kind="pose")
    context = system.CreateDefaultContext()
    context.SetTime(2.0)
    reference = system.reference_output.Eval(context)
    V = np.ravel(trajectory.GetVelocity(2.0))
    np.testing.assert_allclose(reference[:3], trajectory.GetPose(2.0).translation())
    np.testing.assert_allclose(reference[7:10], V[3:])  # v
    np.testing.assert_allclose(reference[10:13], V[:3])  # ω
    assert reference[9] > 0.0 and reference[12] > 0.0  # moving up, turning about +z
    points = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 1.0, 2.0], np.array([[0.0, 0.5, 1.0], [0, 0, 0], [1, 1, 1]]), [0, 0, 0], [0, 0, 0]
    )
    position = TrajectoryReference(trajectory=points, kind="position")
    context = position.CreateDefaultContext()
    context.SetTime(1.0)
    np.testing.assert_allclose(position.reference_output.Eval(context)[:3], [0.5, 0, 1])
    with pytest.raises(InvalidInputError, match="'pose' takes a PiecewisePose"):
        TrajectoryReference(trajectory=points, kind="pose")


@pytest.mark.slow
def test_a_piecewise_pose_drives_the_hand_through_the_adapter(icub_plant):
    """Physics as the oracle: a Pose task fed by a PiecewisePose (5 cm in 2 s, cubic,
    a 0.2 rad turn about the vertical), the simulated hand follows it within 2 mm RMS.

    Broken by: the adapter writing [ω; v] in Drake's order (the feedforward velocity
    goes to the rotation rows: the hand lags by centimetres)."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.trajectories import PiecewisePose

    from ocra_drake.references import connect_reference

    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)
    wbc = WholeBodyController.AddToBuilder(
        builder, plant=sim.plant, control_plant=icub_plant,
        taskset=read_taskset(TASKSETS / "hand_pose.xml"),
    )  # fmt: skip
    task = wbc.tasks["LeftHandPose"]
    hand, p_HP = sim.plant.GetFrameByName("l_hand"), np.asarray(task.config.p_FP)
    probe = sim.plant.CreateDefaultContext()
    sim.plant.SetPositions(probe, icub_standing_positions(sim.plant))
    X0 = hand.CalcPoseInWorld(probe) @ RigidTransform(p_HP)
    X1 = RigidTransform(
        RotationMatrix.MakeZRotation(0.2) @ X0.rotation(),
        X0.translation() + np.array([0.03, 0.0, 0.04]),
    )
    start, end = 0.3, 2.3
    path = PiecewisePose.MakeCubicLinearWithEndLinearVelocity(
        [start, end], [X0, X1], np.zeros(3), np.zeros(3)
    )
    connect_reference(builder, wbc, "LeftHandPose", path)
    simulator = Simulator(builder.Build())
    context = sim.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    sim.plant.SetPositions(context, icub_standing_positions(sim.plant))
    errors, angles = [], []
    for t in np.arange(start, end + 1e-9, 0.02):
        simulator.AdvanceTo(t)
        X = hand.CalcPoseInWorld(context) @ RigidTransform(p_HP)
        errors.append(np.linalg.norm(X.translation() - path.GetPose(t).translation()))
        R_error = path.GetPose(t).rotation() @ X.rotation().inverse()
        angles.append(abs(R_error.ToAngleAxis().angle()))
    rms = float(np.sqrt(np.mean(np.square(errors))))
    print(f"hand RMS {rms * 1e3:.3f} mm, max {max(errors) * 1e3:.3f} mm, max angle "
          f"{max(angles):.4f} rad")  # fmt: skip
    assert rms < 2e-3
    assert max(angles) < 0.02


# ----- quiet, clear commands ------------------------------------------------------------------
def test_clarabel_timeouts_are_not_logged_per_solve(caplog):
    """A Clarabel solve that stops on its time limit is counted (timed_out), not printed
    ("INFO:drake:Clarabel returns MaxTime" once per tick); other Drake messages pass.

    Broken by: the filter removed (the line is back on stderr)."""
    import logging

    from ocra_drake.controllers.qp import QpMatrices
    from ocra_drake.controllers.solvers import _CLARABEL_TIMEOUT_FILTER, DrakeProgramBackend

    n, m = 120, 90
    rng = np.random.default_rng(0)
    M = rng.normal(size=(n, n))
    qp = QpMatrices(
        H=M @ M.T + np.eye(n), g=rng.normal(size=n), A=rng.normal(size=(m, n)),
        lower=-np.ones(m), upper=np.ones(m), constraint_names=["c"],
        constraint_rows=[slice(0, m)], var_lower=np.full(n, -np.inf), var_upper=np.full(n, np.inf),
    )  # fmt: skip
    backend = DrakeProgramBackend("clarabel", time_limit=1e-7)
    caplog.set_level(logging.INFO, logger="drake")
    assert backend.solve(qp, np.zeros(n)).timed_out
    assert "MaxTime" not in caplog.text
    drake_logger = logging.getLogger("drake")
    drake_logger.info("another Drake message")
    assert "another Drake message" in caplog.text
    drake_logger.removeFilter(_CLARABEL_TIMEOUT_FILTER)
    try:
        assert backend.solve(qp, np.zeros(n)).timed_out
        assert "Clarabel returns MaxTime" in caplog.text  # what the filter drops
    finally:
        drake_logger.addFilter(_CLARABEL_TIMEOUT_FILTER)


@pytest.mark.parametrize("folder", ["nowhere", "."])
def test_bench_peers_names_a_wrong_peers_folder(folder, tmp_path, capsys, monkeypatch):
    """Broken by: importing 'scenario' from wherever it is found ("No module named
    'scenario'", or another module of that name)."""
    from ocra_drake.bench_peers import main

    monkeypatch.chdir(tmp_path)
    assert main(["--peers", folder]) == 2
    err = capsys.readouterr().err
    assert f"--peers {folder!r}" in err and "scenario.py" in err
    assert ("is not a folder" if folder == "nowhere" else "has no scenario.py") in err

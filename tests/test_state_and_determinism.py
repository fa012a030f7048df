"""State that no reader modifies, and Contexts that behave as values.

- A RobotState survives a copy (FixValue deep-copies its input) with q, ν and
  every quantity intact, and a task evaluated on a fixed robot-state input gives
  the objective it gives inside the controller.
- ``Context.Clone()`` of a running simulation, advanced beside the original,
  gives identical torques with every solver.
- The same physical contact declared on two frames gives the same rows.
"""

from __future__ import annotations

import ast
import copy
import os
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import InitializeParams, Simulator
from utils import TASKSETS

from ocra_drake.constraints.point_contact import PointContact
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.model import Requirements, RobotModel, calc_robot_state
from ocra_drake.rotations import matrix_to_quaternion
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, build_simulation
from ocra_drake.taskset import read_taskset
from ocra_drake.terms import DV, force_block


def moving_state(plant, standing_q, seed=3):
    rng = np.random.default_rng(seed)
    q = standing_q.copy()
    q[7:] += rng.normal(scale=0.05, size=q.size - 7)
    v = rng.normal(scale=0.5, size=plant.num_velocities())
    return np.concatenate([q, v])


def test_a_copied_robot_state_keeps_its_state(icub_plant, standing_q):
    model = RobotModel(icub_plant)
    x = moving_state(icub_plant, standing_q)
    state = calc_robot_state(model, Requirements(dynamics=True, com=True), x)
    clone = copy.deepcopy(state)
    np.testing.assert_array_equal(clone.q, x[: model.nq])
    np.testing.assert_array_equal(clone.v, x[model.nq :])
    np.testing.assert_array_equal(clone.com.p_WCom, state.com.p_WCom)
    assert clone.com.p_WCom[2] > 0.4  # the standing CoM, not a default configuration's
    with pytest.raises(ValueError):  # readers cannot modify it
        clone.mass_matrix[0, 0] = 1.0


def test_a_task_on_a_fixed_robot_state_gives_the_controller_objective(icub_plant, standing_q):
    wbc = WholeBodyController(plant=icub_plant, taskset=read_taskset(TASKSETS / "standing.xml"))
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(
        context, np.concatenate([standing_q, np.zeros(38)])
    )
    wbc.ExecuteInitializationEvents(context)
    x = moving_state(icub_plant, standing_q)
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    for name, task in wbc.tasks.items():
        task_context = wbc.GetSubsystemContext(task, context)
        inside = task.objective_output.Eval(task_context)
        robot_state = task.robot_state_input.Eval(task_context)
        alone = task.CreateDefaultContext()
        task.robot_state_input.FixValue(alone, robot_state)  # a deep copy
        alone.SetDiscreteState(task_context.get_discrete_state())
        fixed = task.objective_output.Eval(alone)
        np.testing.assert_array_equal(fixed.b, inside.b, err_msg=name)
        np.testing.assert_array_equal(fixed.A[DV], inside.A[DV], err_msg=name)
        np.testing.assert_array_equal(fixed.weight, inside.weight, err_msg=name)
        assert np.abs(inside.b).max() > 0  # a moving state: the objective is not trivial


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_cloned_simulation_context_gives_identical_torques(solver, standing_q):
    scenario = SimScenario(taskset=[str(TASKSETS / "shift_and_reach.xml")], solver=solver)
    diagram, plant, controller, instance = build_simulation(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), instance, standing_q)
    simulator.AdvanceTo(0.1)
    twin = Simulator(diagram, root.Clone())
    # The clone is a running simulation: its initialization events (which latch
    # the tasks' references at the start) already happened.
    twin.Initialize(InitializeParams(suppress_initialization_events=True))
    torques = controller.GetOutputPort("actuation")
    differences = []
    for t in np.arange(0.11, 0.6, 0.01):
        simulator.AdvanceTo(t)
        twin.AdvanceTo(t)
        a = torques.Eval(controller.GetMyContextFromRoot(simulator.get_context()))
        b = torques.Eval(controller.GetMyContextFromRoot(twin.get_context()))
        differences.append(np.abs(a - b).max())
    assert max(differences) == 0.0
    status = controller.GetOutputPort("status").Eval(
        controller.GetMyContextFromRoot(twin.get_context())
    )
    assert status.ticks >= 590 and status.total_failures == 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_each_context_warm_starts_from_its_own_state(solver, icub_plant, standing_q):
    """Two Contexts of one controller, ticked in turn at different states, each start
    their solve from their own previous solution: Context A, ticked between ticks of a
    Context B far away, sends exactly what its clone C, never interleaved with B, sends
    at the same state (C starts from A's state, cloned).

    Broken by: the warm start (the previous solution or active set) kept in the system,
    shared by every Context, instead of in each Context's state (A then starts from B's
    solution and its iterations end elsewhere)."""
    wbc = WholeBodyController(
        plant=icub_plant, taskset=read_taskset(TASKSETS / "standing.xml"), solver=solver
    )
    rest = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])

    def started(x):
        context = wbc.CreateDefaultContext()
        wbc.GetInputPort("estimated_state").FixValue(context, rest)
        wbc.ExecuteInitializationEvents(context)
        return context

    def tick(context, x):
        wbc.GetInputPort("estimated_state").FixValue(context, x)
        context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
        context.SetTime(context.get_time() + wbc.controller.period)
        status = wbc.GetOutputPort("status").Eval(context)
        assert status.success, (solver, status.solver_result)
        return wbc.GetOutputPort("actuation").Eval(context).copy()

    a, b = started(rest), started(rest)
    states_a = [moving_state(icub_plant, standing_q, seed=20 + k) for k in range(4)]
    for x in states_a[:2]:
        tick(a, x)
    c = a.Clone()
    far = moving_state(icub_plant, standing_q, seed=99)
    far[icub_plant.num_positions() :] *= 4  # a much faster state: another solution
    tau_b = [tick(b, far) for _ in range(3)]
    for x in states_a[2:]:
        tau_a = tick(a, x)
        tick(b, far)  # B's ticks in between
        tau_c = tick(c, x)
        np.testing.assert_array_equal(tau_a, tau_c, err_msg=solver)
    assert np.abs(tau_b[-1] - tau_a).max() > 1.0  # B's solutions are really elsewhere


def test_the_same_contact_on_two_frames_gives_the_same_rows(icub_plant, standing_q):
    """A sole point declared on l_sole and on its body l_ankle_2 (another origin)."""
    model = RobotModel(icub_plant)
    p_SC = np.array([0.06, 0.02, 0.0])
    R_SC = RollPitchYaw(np.pi, 0.0, 0.3).ToRotationMatrix()
    X_BS = icub_plant.GetFrameByName("l_sole").GetFixedPoseInBodyFrame()
    body = icub_plant.GetFrameByName("l_sole").body().name()
    X_BC = X_BS @ RigidTransform(R_SC, p_SC)
    on_sole = PointContact(
        model=model,
        name="c",
        frame="l_sole",
        p_FC=p_SC,
        quaternion_FC=matrix_to_quaternion(R_SC.matrix()),
    )
    on_body = PointContact(
        model=model,
        name="c",
        frame=body,
        p_FC=X_BC.translation(),
        quaternion_FC=matrix_to_quaternion(X_BC.rotation().matrix()),
    )
    assert np.linalg.norm(X_BS.translation()) > 0.05  # the two origins really differ
    x = moving_state(icub_plant, standing_q, seed=11)
    rows = []
    for contact in (on_sole, on_body):
        state = calc_robot_state(model, contact.term.requirements, x)
        rows.append(
            contact.term.constraints(state, contact._params(contact.CreateDefaultContext()))
        )
    for a, b in zip(rows[0].linear, rows[1].linear, strict=True):
        for block in a.A:
            np.testing.assert_allclose(a.A[block], b.A[block], atol=1e-12, err_msg=a.name)
        np.testing.assert_allclose(a.lower, b.lower, atol=1e-9, err_msg=a.name)
        np.testing.assert_allclose(a.upper, b.upper, atol=1e-9, err_msg=a.name)
    no_motion = rows[0].linear[2]
    assert no_motion.name.endswith("no_motion")
    assert np.abs(no_motion.lower).max() > 0.1  # a moving foot: the target is not trivially 0
    assert force_block("c") in rows[0].linear[0].A


def test_building_a_controller_makes_blas_single_threaded(tmp_path):
    """In a fresh process where nothing else limited BLAS, building a controller leaves
    every BLAS library on one thread (the controllers' small matrices: a threaded SVD
    made GHC's tick 167 ms against 30 ms on a loaded machine).

    Broken by: the controller not calling ``single_threaded_blas``."""
    standing = str(TASKSETS / "standing.xml")
    script = "\n".join(
        [
            "import numpy, threadpoolctl",
            "from ocra_drake.robots.icub import make_icub_control_plant",
            "from ocra_drake.server import WholeBodyController",
            "from ocra_drake.taskset import read_taskset",
            "plant = make_icub_control_plant()",
            f"WholeBodyController(plant=plant, taskset=read_taskset({standing!r}))",
            "info = threadpoolctl.threadpool_info()",
            "print([i['num_threads'] for i in info if i['user_api'] == 'blas'])",
        ]
    )
    env = {k: v for k, v in os.environ.items() if not k.endswith("NUM_THREADS")}
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
    )
    counts = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert counts and all(n == 1 for n in counts), out.stdout

"""The hierarchical controller systems (HOCRA, GHC) in Diagrams: they agree with the
weighted controller where they must, keep balance above a reach it cannot make,
and change priorities smoothly (the algorithms themselves: tests/test_hierarchy.py)."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from utils import TASKSETS, last_problem, make_controller, started, tick

from ocra_drake.controllers.solvers import make_backend
from ocra_drake.controllers.strategies import Strategy, StrategySolution, register_strategy
from ocra_drake.exceptions import InvalidInputError, TaskSetError
from ocra_drake.robots.arm import add_arm_simulation, arm_home_positions, make_arm_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.taskset import read_taskset, robot_names


def tick_once(wbc, x):
    """One controller tick from ``x``; returns (torques, status, controller Context)."""
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    wbc.ExecuteInitializationEvents(context)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    return (
        wbc.GetOutputPort("actuation").Eval(context).copy(),
        wbc.GetOutputPort("status").Eval(context),
        context,
    )


def icub_state(plant, q0, rng):
    x = np.concatenate([q0, np.zeros(plant.num_velocities())])
    x[7 : plant.num_positions()] += rng.normal(scale=0.02, size=plant.num_positions() - 7)
    x[plant.num_positions() + 6 :] = rng.normal(scale=0.1, size=plant.num_velocities() - 6)
    return x


def read(plant, path):
    frames, joints = robot_names(plant)
    return read_taskset(path, frames=frames, joints=joints)


@pytest.mark.parametrize("strategy", ["hocra", "ghc"])
def test_one_level_is_the_weighted_controller(icub_plant, standing_q, rng, strategy):
    """Every task on one level (and α = 0): the hierarchy has nothing to order, and
    its torques are the weighted QP's, same backend."""
    taskset = read(icub_plant, TASKSETS / "shift_and_reach.xml")
    assert {c.hierarchy_level for c in taskset.configs if hasattr(c, "hierarchy_level")} == {0}
    x = icub_state(icub_plant, standing_q, rng)
    weighted = WholeBodyController(plant=icub_plant, taskset=taskset, solver="daqp")
    other = WholeBodyController(plant=icub_plant, taskset=taskset, strategy=strategy)
    tau_w, status_w, _ = tick_once(weighted, x)
    tau, status, _ = tick_once(other, x)
    assert status_w.success and status.success
    np.testing.assert_allclose(tau, tau_w, atol=1e-5 * (1 + np.abs(tau_w).max()))


def test_hocra_keeps_the_balance_level_and_reports_each_level(icub_plant, standing_q, rng):
    """hierarchy.xml from a perturbed state: the CoM level (0) is met (its optimum is
    its target, which the feet allow), the hand gets less than under weights, and the
    status gives one residual per level."""
    taskset = read(icub_plant, TASKSETS / "hierarchy.xml")
    x = icub_state(icub_plant, standing_q, rng)
    hocra = WholeBodyController(plant=icub_plant, taskset=taskset, strategy="hocra")
    weighted = WholeBodyController(
        plant=icub_plant, taskset=taskset, strategy="wocra", solver="daqp"
    )
    _, status, context = tick_once(hocra, x)
    assert status.success and status.strategy.failed_level is None
    assert sorted(set(hocra.controller.strategy_setup.task_levels)) == [0, 1]
    assert len(status.strategy.level_residuals) == 2
    com = status.strategy.level_residuals[0]
    assert com < 1e-4
    # The weighted controller trades the CoM away for the hand.
    w_context = tick_once(weighted, x)[2]
    com_rows = weighted.tasks["ComTask"]
    w_error = _com_residual(weighted, w_context, com_rows)
    assert w_error > 100 * max(com, 1e-6)
    # Copies of the Context tick alike (the per-level warm starts are Context state).
    twin = copy.deepcopy(context)
    a = hocra.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value().copy()
    b = hocra.EvalUniquePeriodicDiscreteUpdate(twin).get_vector(0).value().copy()
    np.testing.assert_array_equal(a, b)


def _com_residual(wbc, context, task):
    """‖A x − b‖ of a task's objective at the controller's solution x (weighted rows)."""
    ctrl = wbc.controller
    ctrl_context = wbc.GetSubsystemContext(ctrl, context)
    x = ctrl_context.get_discrete_state(ctrl._x_index).get_value()
    objective = task.objective_output.Eval(wbc.GetSubsystemContext(task, context))
    layout = ctrl.layout
    r = -objective.b.copy()
    for block, A in objective.A.items():
        r += A @ x[layout[block]]
    return float(np.linalg.norm(np.sqrt(objective.weight) * r))


def test_strategy_and_priority_errors(icub_plant):
    taskset = read(icub_plant, TASKSETS / "hierarchy.xml")
    with pytest.raises(InvalidInputError, match="valid choices"):
        WholeBodyController(plant=icub_plant, taskset=taskset, strategy="lexicographic")
    with pytest.raises(InvalidInputError, match="strategy='ghc'"):
        WholeBodyController(
            plant=icub_plant, taskset=taskset, strategy="wocra", priorities={("a", "b"): 1.0}
        )
    with pytest.raises(TaskSetError, match="no task 'Nope'"):
        WholeBodyController(
            plant=icub_plant,
            taskset=taskset,
            strategy="ghc",
            priorities={("ComTask", "Nope"): 1.0},
        )
    with pytest.raises(TaskSetError, match=r"alpha=1\.5"):
        WholeBodyController(
            plant=icub_plant,
            taskset=taskset,
            strategy="ghc",
            priorities={("ComTask", "LeftHandFarReach"): 1.5},
        )
    wbc = WholeBodyController(plant=icub_plant, taskset=taskset, strategy="ghc")
    context = wbc.CreateDefaultContext()
    # The default matrix follows the levels: each task yields to every higher level.
    assert wbc.priorities(context) == {
        ("FullPosture", "ComTask"): 1.0,
        ("LeftHandFarReach", "ComTask"): 1.0,
        ("TorsoOrientationTask", "ComTask"): 1.0,
    }
    with pytest.raises(InvalidInputError, match="tasks:"):
        wbc.set_priority(context, "ComTask", "Nope", 1.0)
    with pytest.raises(InvalidInputError, match=r"alpha=-0\.1"):
        wbc.set_priority(context, "ComTask", "FullPosture", -0.1)
    # hierarchy.xml chooses HOCRA (<controller strategy="hocra"/>); the API may override.
    assert WholeBodyController(plant=icub_plant, taskset=taskset).strategy == "hocra"
    weighted = WholeBodyController(plant=icub_plant, taskset=taskset, strategy="wocra")
    with pytest.raises(InvalidInputError, match="strategy is 'wocra'"):
        weighted.priorities(weighted.CreateDefaultContext())


ARM_LEVELS = (
    ('<params kp="10.0" weight="0.001"/>', '<params kp="10.0" weight="1" hierarchyLevel="0"/>'),
    (
        '<params kp="40.0" weight="1.0" axes="XYZ"/>',
        '<params kp="40.0" weight="1.0" axes="XYZ" hierarchyLevel="1"/>',
    ),
)


def arm_priority_swap(tmp_path, transition_time: float):
    """The arm's posture (level 0, 6 rows: all the arm's freedom) above its reach, then
    the two swapped at 0.5 s. Returns (tick-to-tick torque steps, reach error before
    the swap and at the end, the matrix in effect after the transition, failures)."""
    text = (TASKSETS / "arm_reach.xml").read_text()
    for old, new in ARM_LEVELS:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "arm_levels.xml"
    path.write_text(text)
    builder = DiagramBuilder()
    sim = add_arm_simulation(builder, time_step=1e-3)
    control_plant = make_arm_control_plant()
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=control_plant,
            taskset=read(control_plant, path),
            strategy="ghc",
            priority_transition_time=transition_time,
        )
    )
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))
    simulator = Simulator(builder.Build())
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, arm_home_positions(plant, instance)
    )
    torques = []
    port = wbc.GetOutputPort("actuation")
    simulator.set_monitor(lambda r: torques.append(port.Eval(wbc.GetMyContextFromRoot(r))))

    def reach_error():
        error = wbc.GetOutputPort("error_ToolReach").Eval(wbc.GetMyContextFromRoot(root))
        return float(np.linalg.norm(error))

    simulator.AdvanceTo(0.5)
    before = reach_error()
    wbc.swap_priorities(wbc.GetMyMutableContextFromRoot(root), "FullPosture", "ToolReach")
    simulator.AdvanceTo(0.5 + transition_time + 2e-3)
    after_transition = wbc.priorities(wbc.GetMyContextFromRoot(root))
    simulator.AdvanceTo(1.5)
    steps = np.abs(np.diff(np.array(torques), axis=0)).max(axis=1)
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(root))
    return steps, before, reach_error(), after_transition, status.total_failures


def test_a_ghc_priority_swap_ramps_the_torques(tmp_path):
    """Swapping posture and reach: at once, the torques jump (≥ 10× the steady
    tick-to-tick change); over 0.1 s, their largest step is under a third of that
    jump. The swap completes within its transition time and then does its job: the
    reach, held back while under the posture, is made."""
    instant, before, after, alpha, failures = arm_priority_swap(tmp_path, 0.0)
    smooth, before_s, after_s, alpha_s, failures_s = arm_priority_swap(tmp_path, 0.1)
    assert failures == failures_s == 0
    swapped = {("FullPosture", "ToolReach"): 1.0}
    assert alpha == swapped and alpha_s == swapped
    steady = np.median(instant[300:495])
    # the monitor's sample k is after tick k: the swap's first tick is sample ~501
    jump = instant[495:700].max()
    assert jump >= 10 * steady
    assert smooth[495:700].max() <= jump / 3
    # Under the posture the reach hardly moves; above it, it is made.
    assert before > 0.04 and before_s > 0.04
    assert after < 2e-3 and after_s < 2e-3


@pytest.mark.slow
def test_hierarchy_xml_stands_under_hocra_and_falls_under_wocra():
    """The issue's case: a reach 45 cm forward, 10 cm up, out of the arm's reach. Under
    HOCRA the simulation's verdict is OK for 5 s: no QP fails, the CoM stays within 5 mm
    of its target, both soles keep their contact (no loss, no slip over 1 mm, the centre
    of pressure inside each sole's support region), and the hand's error drops by more
    than a third; the weighted controller gives the CoM away and falls."""
    hocra = run_simulation(
        SimScenario(taskset=[str(TASKSETS / "hierarchy.xml")], duration=5.0), progress=False
    )
    assert hocra.controller == "hocra"
    assert hocra.ok, hocra.problems
    assert hocra.qp_failures == 0 and not hocra.lost_support
    assert hocra.max_foot_slip_m < 1e-3
    assert hocra.min_cop_margin_m > 0.0
    assert hocra.tasks["ComTask"]["max_error"] < 5e-3
    hand = hocra.tasks["LeftHandFarReach"]
    assert hand["final_error"] < hand["max_error"] * 2 / 3
    wocra = run_simulation(
        SimScenario(taskset=[str(TASKSETS / "hierarchy.xml")], duration=1.5, controller="wocra"),
        progress=False,
    )
    assert wocra.tasks["ComTask"]["final_error"] > 0.05


PRIORITY_XML = """<taskSet>
  <controller strategy="ghc"/>
  <priority task="LeftHandFarReach" under="ComTask" alpha="0.5"/>
  <priority task="ComTask" under="LeftHandFarReach" alpha="0.25"/>
</taskSet>
"""


def test_the_strategy_and_priorities_come_from_the_task_set(icub_plant, tmp_path):
    """``<controller strategy=...>`` and ``<priority task under alpha>``: read with their
    lines, and the GHC controller starts from the levels' matrix with those overrides."""
    extra = tmp_path / "ghc.xml"
    extra.write_text(PRIORITY_XML.replace('<controller strategy="ghc"/>', ""))
    taskset = read(icub_plant, TASKSETS / "hierarchy.xml")
    assert taskset.strategy == "hocra" and taskset.priorities == {}
    frames, joints = robot_names(icub_plant)
    both = read_taskset(TASKSETS / "hierarchy.xml", extra, frames=frames, joints=joints)
    assert both.priorities == {
        ("LeftHandFarReach", "ComTask"): 0.5,
        ("ComTask", "LeftHandFarReach"): 0.25,
    }
    wbc = WholeBodyController(plant=icub_plant, taskset=both, strategy="ghc")
    alpha = wbc.priorities(wbc.CreateDefaultContext())
    assert alpha[("LeftHandFarReach", "ComTask")] == 0.5
    assert alpha[("ComTask", "LeftHandFarReach")] == 0.25
    assert alpha[("FullPosture", "ComTask")] == 1.0  # from the levels


@pytest.mark.parametrize(
    ("element", "fragment"),
    [
        ('<controller strategy="lexicographic"/>', "valid strategies are wocra, hocra, ghc"),
        ('<controller mode="hocra"/>', "takes no attribute(s) ['mode']"),
        ('<priority task="ComTask" under="LeftHandFarReach"/>', "needs the attribute(s) alpha"),
        ('<priority task="ComTask" under="LeftHandFarReach" alpha="2"/>', "in [0, 1]"),
        ('<priority task="ComTask" under="LeftHandFarReach" alpha="１"/>', "in [0, 1]"),
        ('<priority task="ComTask" under="Nope" alpha="1"/>', "no task 'Nope'; tasks: "),
        ('<priority task="ComTask" under="ComTask" alpha="1"/>', "two different tasks"),
    ],
)
def test_bad_strategy_and_priority_elements_name_their_line(
    icub_plant, tmp_path, element, fragment
):
    text = (TASKSETS / "hierarchy.xml").read_text()
    marker = '<controller strategy="hocra"/>'
    assert marker in text
    path = tmp_path / "bad.xml"
    at = text.rindex(marker)  # the element (the header comment quotes it too)
    path.write_text(text[:at] + element + text[at + len(marker) :])
    line = text[:at].count("\n") + 1
    with pytest.raises(TaskSetError, match=re.escape(fragment)) as error:
        read(icub_plant, path)
    assert f"bad.xml:{line}" in str(error.value)


# ----- a strategy written outside the library, selected by its name -----------------------------


@register_strategy
class DampedLeastSquares(Strategy):
    """Damped least squares: the weighted sum of the tasks plus λ‖z‖² (a strategy of one
    module's worth, here in a test)."""

    name = "test-damped-least-squares"
    settings = ("damping",)

    def __init__(self, setup, damping: float = 1e-2):
        super().__init__(setup)
        self.damping = float(damping)
        self.backend = make_backend(setup.solver, setup.solver_options, cones=setup.cones)

    def solve(self, problem, guess, state, params):
        n = self.setup.num_z
        H, g = np.zeros((n, n)), np.zeros(n)
        problem.weighted_cost(H, g)
        H[np.diag_indices(n)] += self.damping
        solution = self.backend.solve(problem.qp.with_cost(H, g), guess)
        return StrategySolution(
            z=solution.x,
            success=solution.success,
            status=solution.status,
            status_code=solution.status_code,
            solve_time=solution.solve_time,
        )


def test_a_strategy_of_one_module_is_selected_by_its_name(icub_plant, standing_q):
    """The damped-least-squares strategy above, selected by name with its setting: its
    command is the solution of its QP, written here from the controller's problem (the
    tasks' rows, λ I and every constraint) and solved by Clarabel, an independent solver;
    and it differs from the weighted strategy's (the damping does something)."""
    x = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    x[icub_plant.num_positions() + 6 :] = 0.2  # every joint moving: the tasks pull
    wbc = make_controller(
        icub_plant,
        strategy="test-damped-least-squares",
        strategy_settings={"damping": 10.0},
        solver="daqp",
    )
    context = started(wbc, x)
    status = tick(wbc, context, x)
    assert status.success and wbc.controller.strategy == "test-damped-least-squares"
    problem = last_problem(wbc, context)
    n = problem.qp.H.shape[0]
    H, g = np.zeros((n, n)), np.zeros(n)
    problem.weighted_cost(H, g)
    H[np.diag_indices(n)] += 10.0
    reference = make_backend("clarabel").solve(problem.qp.with_cost(H, g), None)
    assert reference.success
    ctrl = wbc.controller
    z = ctrl._ws(wbc.GetSubsystemContext(ctrl, context)).formulation.guess(
        wbc.GetSubsystemContext(ctrl, context).get_discrete_state(ctrl._x_index).get_value()
    )
    np.testing.assert_allclose(z, reference.x, atol=1e-5 * (1 + np.abs(reference.x).max()))
    weighted = make_controller(icub_plant, solver="daqp")
    w_context = started(weighted, x)
    tick(weighted, w_context, x)
    tau_w = weighted.GetOutputPort("actuation").Eval(w_context)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    assert np.abs(tau - tau_w).max() > 1e-2
    with pytest.raises(InvalidInputError, match=r"unknown settings.*'dampening'"):
        make_controller(
            icub_plant,
            strategy="test-damped-least-squares",
            strategy_settings={"dampening": 1.0},
        )

"""Ramped run-time parameters (a task's ``active``, GHC's priorities): the value in
effect is computed from the Context's time, so an activation change takes effect in
any Context, a bare ``CreateDefaultContext()`` one as well as a Simulator's, and in a
Simulator it ramps over the transition time from the tick that first sees it."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from utils import TASKSETS

from ocra_drake.model import RobotModel, calc_robot_state
from ocra_drake.registry import BuildContext
from ocra_drake.robots.arm import make_arm_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.tasks.com import ComTask
from ocra_drake.taskset import read_taskset

PERIOD = 1e-3  # s, the control period
T = 0.1  # s, the default transition time
WEIGHT = np.array([2.0, 3.0, 4.0])


def sigma(s: float) -> float:
    """The ramps' smooth step 3s² − 2s³, s clamped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


@pytest.fixture(scope="module")
def task(model):
    """A CoM task alone (transition time T), with weights (2, 3, 4)."""
    return ComTask(
        model=model, name="com", kp=50.0, weight=WEIGHT, build=BuildContext(period=PERIOD)
    )


def bare_context(task, model, standing_q):
    """The task's ``CreateDefaultContext()`` at the standing state: no event has run."""
    context = task.CreateDefaultContext()
    x = np.concatenate([standing_q, np.zeros(model.nv)])
    task.robot_state_input.FixValue(context, calc_robot_state(model, task.term.requirements, x))
    return context


def weight(task, context) -> np.ndarray:
    """The weight the task's objective output gives the controller, per row."""
    return task.objective_output.Eval(context).weight.copy()


# ----- a bare Context -------------------------------------------------------------------------
def test_a_deactivation_in_a_bare_context_ramps_to_zero_with_the_time(task, model, standing_q):
    """set_active(False) at t0, no Simulator: the weight follows (1 − σ((t − t0)/T)) of
    the full weight as the Context's time moves (half at t0 + T/2), is 0 from t0 + T on,
    and is_active turns False then; the objective output follows the time (no stale
    cache entry). Reactivated halfway, the ramp goes up again from where it was.

    Broken by: the ramp not registered by set() (the weight stays full), the value not
    computed from the time (it stays where set() left it), the objective output not
    depending on the time (it keeps the first value it computed), is_active reading
    the stored flag (False at once)."""
    context = bare_context(task, model, standing_q)
    t0 = 0.37
    context.SetTime(t0)
    np.testing.assert_array_equal(weight(task, context), WEIGHT)
    task.set_active(context, False)
    np.testing.assert_array_equal(weight(task, context), WEIGHT)  # σ(0): no jump
    for fraction in (0.25, 0.5, 0.75):
        context.SetTime(t0 + fraction * T)
        np.testing.assert_allclose(weight(task, context), (1 - sigma(fraction)) * WEIGHT)
        assert task.is_active(context)  # ramping: it still counts
    context.SetTime(t0 + 0.5 * T)
    halfway = weight(task, context)
    np.testing.assert_allclose(halfway, 0.5 * WEIGHT, rtol=1e-12)  # σ(1/2) = 1/2
    assert np.all(halfway > 0) and np.all(halfway < WEIGHT)
    for t in (t0 + T, t0 + 5 * T):
        context.SetTime(t)
        np.testing.assert_array_equal(weight(task, context), np.zeros(3))
        assert not task.is_active(context)
        assert not task.objective_output.Eval(context).active
    # Back at t0 + T/2, on again: the ramp starts from 1/2 and reaches 1 at t0 + 3T/2.
    context.SetTime(t0 + 0.5 * T)
    task.set_active(context, True)
    context.SetTime(t0 + T)
    np.testing.assert_allclose(weight(task, context), (0.5 + 0.5 * sigma(0.5)) * WEIGHT)
    context.SetTime(t0 + 1.5 * T)
    np.testing.assert_array_equal(weight(task, context), WEIGHT)
    assert task.is_active(context)


def test_a_controller_in_a_bare_context_sees_a_deactivated_task_at_weight_zero(
    icub_plant, standing_q
):
    """The issue's case: a WholeBodyController's CreateDefaultContext(), its CoM task
    deactivated at t0 = 0.2 s: the objective the controller reads has half its weight
    at t0 + T/2 and weight 0 (and the task inactive) at t0 + T.

    Broken by: the ramp advanced by the periodic event only (no Simulator runs it here:
    the weight stays full)."""
    wbc = WholeBodyController(
        plant=icub_plant,
        taskset=read_taskset(TASKSETS / "standing.xml"),
    )
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(
        context, np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    )
    com = wbc.tasks["ComTask"]
    controller_context = wbc.GetSubsystemContext(wbc.controller, context)
    command = wbc.controller.command_inputs["ComTask"]
    robot_state = wbc.controller.robot_state_input

    def weight_read():  # what the controller's tick evaluates: the term on the command
        cmd = command.Eval(controller_context)
        state = robot_state.Eval(controller_context)
        return com.term.objective(state, cmd.reference, cmd.params, **cmd.extras).weight

    full = weight_read().copy()
    assert np.all(full > 0)
    context.SetTime(0.2)
    com.set_active(wbc.GetMutableSubsystemContext(com, context), False)
    context.SetTime(0.2 + T / 2)
    np.testing.assert_allclose(weight_read(), 0.5 * full)
    context.SetTime(0.2 + T)
    np.testing.assert_array_equal(weight_read(), 0.0)
    assert not com.is_active(wbc.GetSubsystemContext(com, context))


def test_ghc_priorities_in_a_bare_context_ramp_with_the_time():
    """GHC's priority matrix, set in a bare Context at t0: α in effect (what the tick
    solves with) is σ((t − t0)/T) of the new value, 1/2 at t0 + T/2, whole at t0 + T.

    Broken by: the ramp advanced by the periodic event only (α stays 0)."""
    plant = make_arm_control_plant()
    wbc = WholeBodyController(
        plant=plant,
        taskset=read_taskset(TASKSETS / "arm_reach.xml"),
        strategy="ghc",
    )
    context = wbc.CreateDefaultContext()
    assert wbc.priorities(context) == {}
    t0 = 0.25
    context.SetTime(t0)
    wbc.set_priority(context, "ToolReach", "FullPosture", 1.0)
    assert wbc.priorities(context) == {}  # σ(0)
    context.SetTime(t0 + T / 2)
    assert wbc.priorities(context) == {("ToolReach", "FullPosture"): pytest.approx(0.5)}
    context.SetTime(t0 + T)
    assert wbc.priorities(context) == {("ToolReach", "FullPosture"): 1.0}


def test_a_port_fixed_to_zero_in_a_bare_context_counts_from_the_last_registered_start(
    task, model, standing_q
):
    """``active`` fixed by FixValue in a bare Context (no event ever ran, so none
    registered it): the change counts from the last registered start, time 0 in a
    fresh Context, else the time of the last set() that started a ramp.

    Broken by: the value in effect ignoring a port value that no event registered (the
    task stays active), or counting it from the Context's time of reading (it never
    ramps down), is_active reading the stored flag (still True at T)."""
    context = bare_context(task, model, standing_q)
    task.GetInputPort("active").FixValue(context, [0.0])
    context.SetTime(T / 2)
    np.testing.assert_allclose(weight(task, context), 0.5 * WEIGHT, rtol=1e-12)
    assert task.is_active(context)
    context.SetTime(T)
    np.testing.assert_array_equal(weight(task, context), np.zeros(3))
    assert not task.is_active(context)
    # set_active(False) at t1 starts a ramp 1 → 0 there; a port fixed at 0.5 then
    # replaces its target from t1 on: 1 → 0.5 from t1.
    other = bare_context(task, model, standing_q)
    t1 = 1.0
    other.SetTime(t1)
    task.set_active(other, False)
    task.GetInputPort("active").FixValue(other, [0.5])
    other.SetTime(t1 + T / 2)
    np.testing.assert_allclose(weight(task, other), (1 - 0.5 * sigma(0.5)) * WEIGHT)
    other.SetTime(t1 + T)
    np.testing.assert_allclose(weight(task, other), 0.5 * WEIGHT, rtol=1e-12)


def test_after_a_check_a_port_change_counts_from_the_next_check(task, model, standing_q):
    """Once an event has compared the port with the target (the initialization, a
    tick), a new port value counts from the next tick, one period later: at that tick
    (where a controller first sees it) the value in effect is still the old one, and
    it ramps from there. The tick that registers it changes no value.

    Broken by: a port's change counted from the last registered start even after a
    check (at the next tick the weight would have left its full value already)."""
    context = bare_context(task, model, standing_q)
    task.ExecuteInitializationEvents(context)  # checked at t = 0
    port = task.GetInputPort("active")
    port.FixValue(context, [0.0])
    context.SetTime(PERIOD)
    np.testing.assert_array_equal(weight(task, context), WEIGHT)
    context.SetTime(PERIOD + T / 2)
    np.testing.assert_allclose(weight(task, context), 0.5 * WEIGHT, rtol=1e-12)
    # A tick at t_e = PERIOD + T/2 registers the change: the same weights after it...
    t_e = PERIOD + T / 2
    context.SetDiscreteState(task.EvalUniquePeriodicDiscreteUpdate(context))
    for t in (t_e, t_e + PERIOD, PERIOD + T):
        context.SetTime(t)
        np.testing.assert_allclose(
            weight(task, context), (1 - sigma((t - PERIOD) / T)) * WEIGHT, atol=1e-15
        )
    # ...and, checked at t_e, the port back at 1 counts from t_e + PERIOD, from the
    # value in effect then.
    context.SetTime(t_e)
    port.FixValue(context, [1.0])
    context.SetTime(t_e + PERIOD)
    here = 1 - sigma(t_e / T)  # the ramp down from PERIOD, at t_e + PERIOD
    np.testing.assert_allclose(weight(task, context), here * WEIGHT, rtol=1e-12)
    context.SetTime(t_e + PERIOD + T / 2)
    np.testing.assert_allclose(weight(task, context), (here + 0.5 * (1 - here)) * WEIGHT)


# ----- in a Simulator -------------------------------------------------------------------------
def simulated_weights(task, model, standing_q, switch, port_from_start):
    """The task's weight right after ``switch(context)``, applied after AdvanceTo(0.2)
    (before the tick at 0.2), and at each tick after it until 0.2 s + 1.5 T: (time,
    weight) as a controller ticking then reads them. ``port_from_start``: the
    ``active`` port fixed at 1 from the start."""
    simulator = Simulator(task)
    context = simulator.get_mutable_context()
    x = np.concatenate([standing_q, np.zeros(model.nv)])
    task.robot_state_input.FixValue(context, calc_robot_state(model, task.term.requirements, x))
    if port_from_start:
        task.GetInputPort("active").FixValue(context, [1.0])
    seen = []
    simulator.set_monitor(lambda c: seen.append((c.get_time(), weight(task, c))))
    simulator.AdvanceTo(0.2)
    switch(context)
    at_switch = weight(task, context)
    del seen[:]
    simulator.AdvanceTo(0.2 + 1.5 * T)
    return at_switch, seen


@pytest.mark.parametrize("route", ["set_active", "port", "port_fixed_late"])
def test_a_switch_in_a_simulator_ramps_over_the_transition_time(task, model, standing_q, route):
    """Switched off at 0.2 s through set_active (API) or the ``active`` port (fixed at 1
    from the start, or fixed for the first time at 0.2 s): at the tick
    k periods later the weight is (1 − σ(k·period/T)) of the full weight, as when the
    ramp advanced by one period per tick: full at the switch's own tick, 0 from T on.

    Broken by: a port's change counted from the last registered start (in effect at
    once), the event not noting the time of its checks (the same), or noting it only
    where a port was connected (the same for the port fixed late), the value not
    computed from the time (the weight stays full)."""
    if route == "set_active":
        switch = lambda c: task.set_active(c, False)  # noqa: E731
    else:
        switch = lambda c: task.GetInputPort("active").FixValue(c, [0.0])  # noqa: E731
    at_switch, seen = simulated_weights(task, model, standing_q, switch, route == "port")
    np.testing.assert_array_equal(at_switch, WEIGHT)
    ticks = [(round((t - 0.2) / PERIOD), w) for t, w in seen]
    assert [k for k, _ in ticks] == list(range(1, len(ticks) + 1))  # one sample per tick
    for k, w in ticks:
        np.testing.assert_allclose(w, (1 - sigma(k * PERIOD / T)) * WEIGHT, atol=1e-12)
    steps = round(T / PERIOD)
    assert np.all(ticks[steps - 2][1] > 1e-4)  # k = steps − 1: not yet off
    assert all(np.all(w == 0) for k, w in ticks if k > steps)

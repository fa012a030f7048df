"""Balance past the ankle (issue 18): the capture-point law, the contacts' position
feedback, push recovery standing still (docs/balance.md)."""

from __future__ import annotations

import numpy as np
import pytest
from utils import REPO, at_rest, make_controller, started

from ocra_drake.balance import (
    cmp_split,
    convex_hull,
    lip_omega,
    polygon_margin,
    shrink_polygon,
)

SQUARE = convex_hull([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])


# ----- the pendulum's geometry ---------------------------------------------------------------
def test_the_split_leaves_the_momentum_alone_inside_and_clips_it_outside():
    # Inside: the CoP is the desired CMP, no extra shift.
    p, delta, r = cmp_split([0.05, 0.05], SQUARE, [0.0, 0.0], 0.03)
    np.testing.assert_allclose(p, [0.05, 0.05])
    np.testing.assert_allclose(delta, 0.0)
    np.testing.assert_allclose(r, [0.05, 0.05])
    # 2 cm past an edge: the CoP on the edge, the momentum carries the 2 cm.
    p, delta, r = cmp_split([0.12, 0.05], SQUARE, [0.0, 0.0], 0.03)
    np.testing.assert_allclose(p, [0.1, 0.05])
    np.testing.assert_allclose(delta, [0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(r, [0.12, 0.05])
    # 5 cm past it: the shift is clipped at 3 cm, the CMP falls short.
    p, delta, r = cmp_split([0.15, 0.05], SQUARE, [0.0, 0.0], 0.03)
    np.testing.assert_allclose(delta, [0.03, 0.0], atol=1e-12)
    np.testing.assert_allclose(r, [0.13, 0.05])
    # Past the edge the damping's own shift (here +1 cm) is dropped, not paid for.
    p, delta, r = cmp_split([0.12, 0.05], SQUARE, [0.01, 0.0], 0.03)
    np.testing.assert_allclose(p, [0.1, 0.05])
    np.testing.assert_allclose(r, [0.12, 0.05])
    np.testing.assert_allclose(delta, [0.01, 0.0], atol=1e-12)  # r = p + d + δ
    # Inside, the CoP makes room for the damping: p = r_des − d.
    p, delta, r = cmp_split([0.05, 0.05], SQUARE, [0.01, 0.0], 0.03)
    np.testing.assert_allclose(p, [0.04, 0.05])
    np.testing.assert_allclose(delta, 0.0)


def test_the_shrunk_support_keeps_its_margin():
    shrunk = shrink_polygon(SQUARE, 0.01)
    np.testing.assert_allclose(
        sorted(map(tuple, shrunk)), [(0.01, 0.01), (0.01, 0.09), (0.09, 0.01), (0.09, 0.09)]
    )
    assert polygon_margin(SQUARE, [0.05, 0.05]) == pytest.approx(0.05)
    assert polygon_margin(SQUARE, [0.13, 0.05]) == pytest.approx(-0.03)
    # Thinner than twice the margin: its centroid.
    np.testing.assert_allclose(shrink_polygon(SQUARE, 0.06), [[0.05, 0.05]])


# ----- the task ------------------------------------------------------------------------------
def _balance_plan(icub_plant, standing_q, com_velocity):
    """The Balance task's plan in standing_balance.xml, the base moving at ``com_velocity``
    (x, y, m/s) from the standing state its reference latched at."""
    wbc = make_controller(icub_plant, "standing_balance.xml")
    x = at_rest(icub_plant, standing_q)
    context = started(wbc, x)
    moved = x.copy()
    nq = icub_plant.num_positions()
    moved[nq + 3 : nq + 5] = com_velocity  # the floating base's linear velocity (world)
    wbc.GetInputPort("estimated_state").FixValue(context, moved)
    task = wbc.tasks["Balance"]
    return task, task.balance_plan(wbc.GetSubsystemContext(task, context))


def test_over_the_feet_the_task_is_a_com_pd_and_asks_no_momentum(icub_plant, standing_q):
    """With ξ over the feet, δ = 0 and c̈ = ω Kξ (c_ref − c) − (ω + Kξ) ċ (docs/balance.md)."""
    v = np.array([0.02, -0.01])
    task, plan = _balance_plan(icub_plant, standing_q, v)
    kp = task.config.kp
    np.testing.assert_allclose(plan.offset, 0.0, atol=1e-12)
    assert polygon_margin(plan.support, plan.capture_point) > 0.01
    # The reference latched at rest, where the CoM is: c_ref − c = 0; ċ is the base's
    # velocity (the joints at rest move the CoM with it).
    expected = -(plan.omega + kp) * v
    np.testing.assert_allclose(plan.com_acceleration, expected, rtol=1e-6, atol=1e-9)
    # The momentum rows only damp k (zero at rest): k̇ = 0.
    np.testing.assert_allclose(plan.momentum_rate, 0.0, atol=1e-9)


def test_past_the_heels_the_cop_sits_on_the_edge_and_the_momentum_takes_the_rest(
    icub_plant, standing_q
):
    """Pushed backward (ċ_x = −0.3 m/s: ξ about 7 cm behind the CoM, past the heels): the
    CoP on the support's back edge (less the margin), the momentum's shift δ toward −x,
    bounded by maxCmpOffset, and the k̇_y it asks is m g δ_x."""
    task, plan = _balance_plan(icub_plant, standing_q, [-0.3, 0.0])
    assert polygon_margin(plan.support, plan.capture_point) < -0.02
    margin = task.config.cop_margin
    assert polygon_margin(plan.support, plan.cop) == pytest.approx(margin, abs=1e-6)
    assert plan.cop[0] < plan.support[:, 0].min() + 2 * margin  # the heels' edge
    assert plan.offset[0] < -0.01
    assert np.linalg.norm(plan.offset) <= task.config.max_cmp_offset + 1e-12
    weight = task.term.mass * 9.81
    np.testing.assert_allclose(plan.momentum_rate[1], weight * plan.offset[0], rtol=1e-9)
    assert plan.omega == pytest.approx(lip_omega(plan.height))


# ----- the contacts' position feedback --------------------------------------------------------
def test_a_lifted_sole_is_pulled_back_to_its_anchor(icub_plant, standing_q):
    """A sole 4 mm above where its contacts latched their anchors: each corner's no-motion
    target gains kp × 4 mm downward (the sole at rest, no rotation)."""
    from ocra_drake.constraints.point_contact import PointContactTerm

    wbc = make_controller(icub_plant, "standing_balance.xml")
    x = at_rest(icub_plant, standing_q)
    context = started(wbc, x)
    name = "RightSole_Toe_Outer"
    system = wbc.contacts[name]
    anchor = system.anchor(wbc.GetSubsystemContext(system, context))
    assert anchor is not None and anchor.shape == (12,)
    term = system.term
    assert isinstance(term, PointContactTerm) and term.anchored
    state = system.robot_state_input.Eval(wbc.GetSubsystemContext(system, context))
    lifted = anchor.copy()
    lifted[2] -= 0.004  # the anchor 4 mm below the sole now
    at = term.no_motion_target(state, anchor)
    below = term.no_motion_target(state, lifted)
    np.testing.assert_allclose(below - at, [0.0, 0.0, -term._kp * 0.004], atol=1e-12)


# ----- push recovery, standing still ----------------------------------------------------------
@pytest.mark.slow
def test_without_a_push_push_recovery_stands_still_and_takes_no_step():
    """diagrams/push_recovery.yaml without a push, 2 s: the CoM within 5 mm of its start, no
    contact switched (no step), every QP solved."""
    from ocra_drake.sim import load_scenario, run_simulation

    scenario = load_scenario(REPO / "diagrams" / "push_recovery.yaml")
    scenario.duration = 2.0
    scenario.settle_time = 1.5
    report = run_simulation(scenario, progress=False)
    assert report.completed and not report.fell
    assert report.qp_failures == 0
    assert report.com_offset_xy_max_m < 0.005, report.com_offset_xy_max_m
    assert report.contact_events == []


# ----- a lifted sole lands again ---------------------------------------------------------------
def _side_push_figures(monkeypatch, taskset):
    """iCub under ``taskset`` pushed 130 N toward +y for 0.1 s at 1 s (2 s simulated): the
    report, each support's simulated normal force per tick, and each tick's RMS over
    joints of τ_k − τ_k−1 (N·m)."""
    from ocra_drake import robustness
    from ocra_drake.sim import monitor as sim_monitor

    loads, changes = [], []
    lost_support, tick = sim_monitor.RunMonitor._lost_support, sim_monitor.RunMonitor._tick

    def spy_load(self, support, load, ctrl_context, t):
        loads.append((t, support.frame.name(), float(load)))
        return lost_support(self, support, load, ctrl_context, t)

    def spy_tick(self, status, tau):
        if self._last_tau is not None and np.all(np.isfinite(tau)):
            t = (status.ticks - 1) * self.period
            changes.append((t, float(np.sqrt(np.mean((tau - self._last_tau) ** 2)))))
        return tick(self, status, tau)

    monkeypatch.setattr(sim_monitor.RunMonitor, "_lost_support", spy_load)
    monkeypatch.setattr(sim_monitor.RunMonitor, "_tick", spy_tick)
    report = robustness.run_case(robustness.push_case("+y", 130.0), taskset, duration=2.0)
    return report, loads, np.array(changes)


def touchdown_figures(report, loads, changes, weight):
    """(the lifted sole, when its simulated load came back above 1 % of the weight for
    good, s, the largest tick-to-tick torque change from 5 ms before to 20 ms after, over
    the median of the steady ticks 0.5-1.0 s)."""
    threshold = 0.01 * weight
    lifted = {name for t, name, load in loads if t > 1.0 and load < threshold}
    assert len(lifted) == 1, lifted
    (name,) = lifted
    last_low = max(t for t, n, load in loads if n == name and t > 1.0 and load < threshold)
    steady = np.median(changes[(changes[:, 0] >= 0.5) & (changes[:, 0] < 1.0), 1])
    around = (changes[:, 0] >= last_low - 0.005) & (changes[:, 0] <= last_low + 0.02)
    return name, last_low, float(changes[around, 1].max() / steady)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured: the right sole back at 1.480 s (0.38 s after the push; standing.xml: "
    "1.42 s), the largest tick-to-tick torque change around the touch-down 1.9e4x the "
    "median one while standing still",
)
def test_after_a_130_n_side_push_the_lifted_sole_lands_within_0_3_s(monkeypatch):
    """standing_balance.xml (the soles' position feedback, kp = 100 1/s²): the push tips
    iCub onto its left sole's outer edge and lifts the right sole; the position feedback
    brings it back to the ground it left within 0.3 s of the push's end (1.1 s). Measured
    (standing.xml, velocity feedback alone: it hovered and landed at 1.42 s)."""
    report, loads, changes = _side_push_figures(
        monkeypatch, REPO / "tasksets" / "standing_balance.xml"
    )
    assert report.completed and not report.fell and report.qp_failures == 0
    name, landed, jump = touchdown_figures(report, loads, changes, 33.0 * 9.81)
    print(f"{name} back at {landed:.3f} s, touchdown Δτ {jump:.2f}× the steady one")
    assert landed <= 1.4
    assert jump <= 3.0


# ----- push recovery -------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured: two recovery steps backward (the right sole 1.036-1.362 s, the left "
    "1.363-1.628 s, 0 failed QPs), the torso pitching at 10x its velocity limit; it still "
    "falls at 1.73 s",
)
def test_push_recovery_survives_a_150_n_push_from_the_front():
    """diagrams/push_recovery.yaml, 150 N toward -x for 0.1 s at 1 s: it steps (the
    capture point leaves the support at once) and stands again on both soles."""
    from ocra_drake.sim import Push, load_scenario, run_simulation

    scenario = load_scenario(REPO / "diagrams" / "push_recovery.yaml")
    scenario.pushes = [Push(force=[-150.0, 0.0, 0.0], start=1.0, duration=0.1)]
    scenario.duration = 4.0
    report = run_simulation(scenario, progress=False)
    assert any(not e["on"] for e in report.contact_events)  # it stepped
    assert report.completed and not report.fell and report.qp_failures == 0
    # Both soles on again within 3 s of the push.
    last = {}
    for e in report.contact_events:
        last[e["contact"]] = e
    assert all(e["on"] and e["time_s"] <= 4.0 for e in last.values())

"""Stepping: the client shifts, lifts, swings and puts down each foot in a Drake
simulation of iCub, and the contacts follow the simulated touch-downs."""

from __future__ import annotations

import json
from collections import deque

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from utils import REPO

import ocra_drake.sim.run as run_module
from ocra_drake.clients.stepping import Foot, StepPhase, SteppingClient, SteppingConfig
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.sim import RunMonitor, load_scenario
from ocra_drake.sim.cli import main

SCENARIO = REPO / "diagrams" / "stepping.yaml"


def test_bad_stepping_configurations_are_refused(icub_plant):
    with pytest.raises(InvalidInputError, match="first_swing='middle'"):
        SteppingClient(plant=icub_plant, config=SteppingConfig(first_swing="middle"))
    with pytest.raises(InvalidInputError, match="shift_time=0"):
        SteppingClient(plant=icub_plant, config=SteppingConfig(shift_time=0))
    with pytest.raises(InvalidInputError, match="no foot frame 'l_foot_x'"):
        SteppingClient(plant=icub_plant, config=SteppingConfig(left=Foot(frame="l_foot_x")))
    with pytest.raises(InvalidInputError, match=r"approach_height=0\.002: expected at most"):
        SteppingClient(plant=icub_plant, config=SteppingConfig(step_height=0.001))
    with pytest.raises(InvalidInputError, match="approach_speed=0"):
        SteppingClient(plant=icub_plant, config=SteppingConfig(approach_speed=0.0))


def test_the_swing_reference_is_smooth_and_consistent(icub_plant, standing_q):
    """The swing foot's reference, swing and approach: its rates are the derivatives of
    its values (central differences), value, rate and acceleration are continuous where
    its pieces meet, it starts at rest, rises by step_height, ends the swing step_length
    ahead and approach_height up at approach_speed down, and comes no faster than that
    wherever it is within approach_height of the start height (the ground the foot left),
    down to press_depth below it, where it stops."""
    config = SteppingConfig()
    client = SteppingClient(plant=icub_plant, config=config)
    x = np.zeros(client.state_size)
    x[10:17] = [0.1, 0.07, 0.0, 1.0, 0.0, 0.0, 0.0]
    x[32:34] = [config.step_length, 0.0]  # a planned step's displacement
    T = config.swing_time
    # The approach reaches the floor press_depth below the start at this time, s.
    t_floor = T + (config.approach_height + config.press_depth) / config.approach_speed
    h = 1e-5
    checked = 0
    for t in np.linspace(0.01, t_floor + 0.2, 97):
        if abs(t - t_floor) < 3 * h:  # the approach's velocity steps to 0 at the floor
            continue
        _, v, a = client._swing_pose(x, t)
        ahead, v_ahead, _ = client._swing_pose(x, t + h)
        behind, v_behind, _ = client._swing_pose(x, t - h)
        np.testing.assert_allclose(v, (ahead[:3] - behind[:3]) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(a, (v_ahead - v_behind) / (2 * h), atol=1e-3)
        checked += 1
    assert checked >= 95
    # Where the pieces meet (rise/descent, descent/approach), all three are continuous.
    for t in (0.5 * T, T):
        before = np.concatenate([r[:3] for r in client._swing_pose(x, t - 1e-9)])
        after = np.concatenate([r[:3] for r in client._swing_pose(x, t + 1e-9)])
        np.testing.assert_allclose(before, after, atol=1e-6)
    start, v0, a0 = client._swing_pose(x, 0.0)
    np.testing.assert_allclose([*v0, *a0], 0.0, atol=1e-12)
    assert client._swing_pose(x, 0.5 * T)[0][2] == pytest.approx(config.step_height)
    end, v1, a1 = client._swing_pose(x, T)
    np.testing.assert_allclose(
        end[:3] - start[:3], [config.step_length, 0, config.approach_height], atol=1e-12
    )
    np.testing.assert_allclose([*v1, *a1], [0, 0, -config.approach_speed, 0, 0, 0], atol=1e-12)
    # Near the ground the reference is slow, and it never rises on the way down.
    times = np.linspace(0.5 * T, t_floor + 0.2, 2001)
    z = np.array([client._swing_pose(x, t)[0][2] for t in times])
    vz = np.array([client._swing_pose(x, t)[1][2] for t in times])
    assert np.all(np.diff(z) <= 1e-12)
    near = z <= config.approach_height + 1e-9
    assert near.sum() > 1000
    assert np.all(np.abs(vz[near]) <= config.approach_speed + 1e-9)
    floor, v_floor, a_floor = client._swing_pose(x, t_floor + 0.1)
    assert floor[2] == pytest.approx(-config.press_depth, abs=1e-12)
    np.testing.assert_allclose([*v_floor, *a_floor], 0.0, atol=1e-12)
    assert floor[0] - start[0] == pytest.approx(config.step_length)


#: A touch-down: the simulated plant's contact results put more than this normal force
#: on a sole, N, ...
TOUCH_FORCE = 0.5
#: ... that was in the air (no contact force, this much above its start height, m).
AIRBORNE_HEIGHT = 0.005
#: The sole's vertical velocity is checked over this many simulation steps up to and
#: including the touch-down (10 ms at the scenario's 1 ms step).
TOUCHDOWN_WINDOW = 11


class TouchdownMonitor(RunMonitor):
    """The run's monitor, which also books each touch-down of a sole on the simulated
    plant: its time, the sole frame's largest vertical speed |v_z| (m/s) over the last
    :data:`TOUCHDOWN_WINDOW` steps up to and including it, and the largest vertical speed
    of the sole's points in contact at that step."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.touchdowns: list[dict] = []
        self._feet = {
            s.frame.name(): {"airborne": False, "z0": None, "vz": deque(maxlen=TOUCHDOWN_WINDOW)}
            for s in self.supports
        }

    def __call__(self, root_context):
        status = super().__call__(root_context)
        plant = self.plant
        plant_context = self.diagram.GetSubsystemContext(plant, root_context)
        contacts = plant.get_contact_results_output_port().Eval(plant_context)
        normal, points = {}, {}
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            body, sign = (b, 1.0) if a == self.world else (a, -1.0)  # force on B
            normal[body] = normal.get(body, 0.0) + sign * info.contact_force()[2]
            points.setdefault(body, []).append(info.contact_point())
        for support in self.supports:
            foot = self._feet[support.frame.name()]
            z = support.frame.CalcPoseInWorld(plant_context).translation()[2]
            v_z = support.frame.CalcSpatialVelocityInWorld(plant_context).translational()[2]
            foot["vz"].append(v_z)
            if foot["z0"] is None:
                foot["z0"] = z
            force = normal.get(support.body, 0.0)
            if force <= 0.0 and z > foot["z0"] + AIRBORNE_HEIGHT:
                foot["airborne"] = True
            elif foot["airborne"] and force > TOUCH_FORCE:
                foot["airborne"] = False
                body = plant.get_body(support.body)
                V_WB = body.EvalSpatialVelocityInWorld(plant_context)
                p_WBo = body.EvalPoseInWorld(plant_context).translation()
                self.touchdowns.append(
                    {
                        "frame": support.frame.name(),
                        "time_s": root_context.get_time(),
                        "sole_speed": float(np.max(np.abs(foot["vz"]))),
                        "contact_point_speed": max(
                            abs(V_WB.Shift(p_WC - p_WBo).translational()[2])
                            for p_WC in points[support.body]
                        ),
                    }
                )
        return status


@pytest.mark.slow
def test_icub_takes_four_steps(tmp_path, monkeypatch):
    """diagrams/stepping.yaml: four steps without falling or a failed QP, four contact
    switches off and four on, each on after its foot touched down on the simulated
    ground, every touch-down with the sole moving down at 1 cm/s at most (measured on the
    simulated plant), each foot 10 ± 1 cm ahead at the end, and no support slipping 2 mm."""
    out = tmp_path / "stepping.json"
    monitors = []

    def monitor(*args, **kwargs):
        monitors.append(TouchdownMonitor(*args, **kwargs))
        return monitors[-1]

    monkeypatch.setattr(run_module, "RunMonitor", monitor)
    # A generous solve budget: the outcome must not depend on how loaded the machine is
    # (the controller's wall-clock budgets turn slow solves into failures).
    args = [str(SCENARIO), "--no-progress", "--json", str(out)]
    status = main(args)
    report = json.loads(out.read_text())
    assert report["completed"] and not report["fell"], report["fall_reason"]
    assert report["qp_failures"] == 0
    events = report["contact_events"]
    assert [e["on"] for e in events].count(False) == 4
    assert [e["on"] for e in events].count(True) == 4
    (recorder,) = monitors
    touchdowns = recorder.touchdowns
    assert [td["frame"] for td in touchdowns] == ["l_sole", "r_sole", "l_sole", "r_sole"]
    soles = {"LeftSole": "l_sole", "RightSole": "r_sole"}
    # Contacts alternate: each foot off, then on again (once it has touched down), before
    # the other lifts.
    for off, on, touchdown in zip(events[0::2], events[1::2], touchdowns, strict=True):
        assert not off["on"] and on["on"] and off["contact"] == on["contact"]
        assert on["time_s"] > off["time_s"] + 0.5  # the swing takes 0.8 s
        assert soles[on["contact"]] == touchdown["frame"]
        assert off["time_s"] < touchdown["time_s"] <= on["time_s"]
    for touchdown in touchdowns:
        assert touchdown["sole_speed"] <= 0.01, touchdowns
        assert touchdown["contact_point_speed"] <= 0.01, touchdowns
    for frame, foot in report["feet"].items():
        advance = foot["end"][0] - foot["start"][0]
        assert advance == pytest.approx(0.10, abs=0.01), frame
        assert abs(foot["end"][1] - foot["start"][1]) < 0.01, frame
        assert foot["supported_slip_m"] < 2e-3, frame
    assert status == 0, report["problems"]


def test_a_touch_down_is_what_switches_the_contact_on(icub_plant):
    """Without ground under the swing foot (its measured force stays 0), the client
    does not switch the contact back on: it waits, then stops (phase FAILED)."""
    config = SteppingConfig(
        steps=1,
        start_delay=0.0,
        shift_time=0.1,
        swing_time=0.1,
        release_time=0.01,
        touchdown_timeout=0.05,
    )
    builder = DiagramBuilder()
    client = builder.AddSystem(SteppingClient(plant=icub_plant, config=config, period=1e-3))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    from ocra_drake.robots.icub import icub_standing_positions

    q = icub_standing_positions(icub_plant)
    x = np.concatenate([q, np.zeros(icub_plant.num_velocities())])
    sub = client.GetMyMutableContextFromRoot(context)
    client.state_input.FixValue(sub, x)
    for port in client.force_inputs:
        port.FixValue(sub, np.zeros(3))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.4)
    assert client.phase(sub) is StepPhase.FAILED
    assert client.contact_active_outputs[0].Eval(sub)[0] == 0.0
    # With the force there, the same client switches it back on.
    context2 = diagram.CreateDefaultContext()
    sub2 = client.GetMyMutableContextFromRoot(context2)
    client.state_input.FixValue(sub2, x)
    client.force_inputs[0].FixValue(sub2, [0.0, 0.0, 100.0])
    client.force_inputs[1].FixValue(sub2, [0.0, 0.0, 300.0])
    simulator2 = Simulator(diagram, context2)
    simulator2.AdvanceTo(1.0)
    assert client.phase(sub2) is StepPhase.DONE
    assert client.contact_active_outputs[0].Eval(sub2)[0] == 1.0


def test_the_approach_runs_on_from_the_swing_and_a_failure_holds_it(icub_plant, standing_q):
    """Without ground under the swing foot, the client's reference output for it runs on
    from the swing into the approach without a jump (each tick's change is the integral
    of its velocities), down at approach_speed to press_depth below the start, and holds
    that pose once the client gives up (FAILED)."""
    config = SteppingConfig(
        steps=1, start_delay=0.0, shift_time=0.1, release_time=0.01, swing_time=0.2
    )
    builder = DiagramBuilder()
    client = builder.AddSystem(SteppingClient(plant=icub_plant, config=config, period=1e-3))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sub = client.GetMyMutableContextFromRoot(context)
    client.state_input.FixValue(
        sub, np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    )
    for port in client.force_inputs:
        port.FixValue(sub, np.zeros(3))
    samples = []

    def record(root):
        reference = client.foot_reference_outputs[0].Eval(sub)
        samples.append((root.get_time(), client.phase(sub), reference[2], reference[9]))
        return EventStatus.Succeeded()

    simulator = Simulator(diagram, context)
    simulator.set_monitor(record)
    simulator.AdvanceTo(0.32 + config.swing_time + config.touchdown_timeout + 0.1)
    t, phase, z, vz = (np.array(column) for column in zip(*samples, strict=True))
    z0 = z[phase == StepPhase.RELEASE][0]
    moving = (phase == StepPhase.SWING) | (phase == StepPhase.TOUCHDOWN)
    assert moving.sum() > 0.9e3 * (config.swing_time + config.touchdown_timeout)
    steps = np.flatnonzero(moving[:-1] & moving[1:])
    integral = 0.5 * (vz[steps] + vz[steps + 1]) * np.diff(t)[steps]
    # 5 µm: the trapezoid's error (2.5 µm where the approach stops at the floor); a
    # misplaced clock would jump by millimetres.
    np.testing.assert_allclose(np.diff(z)[steps], integral, atol=5e-6)
    approach = phase == StepPhase.TOUCHDOWN
    above_floor = approach & (z > z0 - config.press_depth + 1e-9)
    assert above_floor.sum() > 0.9e3 * (config.approach_height + config.press_depth) / 0.005
    np.testing.assert_allclose(vz[above_floor], -config.approach_speed)
    failed = phase == StepPhase.FAILED
    assert failed.sum() > 50
    np.testing.assert_allclose(z[failed], z0 - config.press_depth, atol=1e-12)
    np.testing.assert_allclose(vz[failed], 0.0)
    assert z[approach][-1] == pytest.approx(z0 - config.press_depth, abs=1e-12)


def test_the_scenario_file_loads_through_drakes_config_machinery():
    scenario = load_scenario(SCENARIO)
    assert scenario.stepping.steps == 4
    assert scenario.plant_config.time_step == 0.001
    assert scenario.plant_config.discrete_contact_approximation == "lagged"
    assert scenario.stepping.right.contact == "RightSole"

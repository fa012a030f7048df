"""Behaviour in a Drake simulation: the robot stands, the CoM shifts, the hand reaches."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from utils import TASKSETS

from ocra_drake.sim import SimScenario, load_scenario, main, run_simulation

REPO = TASKSETS.parent


@pytest.fixture(scope="module")
def standing_report():
    return run_simulation(
        SimScenario(taskset=[str(TASKSETS / "standing.xml")], duration=2.0, settle_time=1.0),
        progress=False,
    )


def test_standing_keeps_the_com_within_5_mm(standing_report):
    r = standing_report
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.simulated_s == pytest.approx(2.0)
    assert r.qp_failures == 0
    assert r.tasks["ComTask"]["max_error"] < 5e-3
    assert r.max_torque_ratio <= 1.0
    assert r.max_foot_slip_m < 1e-3
    # Both feet carry the robot: each foot's normal force stays well above zero.
    assert r.min_normal_force_n > 0.25 * 33.06 * 9.81
    for name, t in r.tasks.items():
        assert t["rms_error"] < (0.05 if name != "ComTask" else 5e-3), name


@pytest.mark.parametrize("solver", ["osqp", pytest.param("clarabel", marks=pytest.mark.slow)])
def test_shift_and_reach_reaches_its_targets(solver):
    r = run_simulation(
        SimScenario(
            taskset=[str(TASKSETS / "shift_and_reach.xml")],
            duration=3.3,
            solver=solver,
            settle_time=3.0,
        ),
        progress=False,
    )
    assert r.ok, r.fall_reason or r.error
    assert r.qp_failures == 0
    # The targets are 2 cm and 5 cm away at the start...
    assert r.tasks["ComTask"]["max_error"] > 0.019
    assert r.tasks["LeftHandReach"]["max_error"] > 0.049
    # ...and reached within 5 mm after 3 s.
    assert r.tasks["ComTask"]["max_error_after_settle"] < 5e-3
    assert r.tasks["LeftHandReach"]["max_error_after_settle"] < 5e-3


def test_without_contacts_the_robot_falls_and_the_run_says_so(tmp_path):
    xml = tmp_path / "no_contacts.xml"
    xml.write_text('<task name="posture" type="FullPosture"><params kp="5" weight="1"/></task>\n')
    code = main(
        [str(xml), "--duration", "1.5", "--json", str(tmp_path / "r.json"), "--no-progress"]
    )
    report = json.loads((tmp_path / "r.json").read_text())
    assert code == 1
    assert report["fell"] is True and report["fall_reason"]


def test_cli_writes_the_report(tmp_path, capsys):
    out = tmp_path / "s.json"
    plot = tmp_path / "s.png"
    code = main(
        [
            str(TASKSETS / "standing.xml"),
            "--duration",
            "0.2",
            "--json",
            str(out),
            "--plot",
            str(plot),
            "--no-progress",
        ]
    )
    assert code == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads(out.read_text())
    for key in (
        "duration_s",
        "control_rate_hz",
        "solver",
        "fell",
        "qp_failures",
        "max_torque_ratio",
        "min_normal_force_n",
        "max_foot_slip_m",
        "controller_time_ms",
        "real_time_factor",
        "tasks",
    ):
        assert key in report
    assert set(report["controller_time_ms"]) == {"median", "p99", "max"}
    assert set(report["tasks"]) == {"FullPosture", "ComTask", "TorsoOrientationTask"}
    assert report["duration_s"] == 0.2 and report["fell"] is False
    assert "ComTask" in capsys.readouterr().out


def test_cli_reports_a_bad_task_set_with_file_and_line(tmp_path, capsys):
    xml = tmp_path / "bad.xml"
    xml.write_text(
        '<?xml version="1.0"?>\n<task name="x" type="CoM">\n  <params kp="abc"/>\n</task>\n'
    )
    assert main([str(xml), "--duration", "0.1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{xml}:3" in err and "'x'" in err
    assert "Traceback" not in err


def test_scenario_files_load(tmp_path):
    scenario = load_scenario(REPO / "diagrams" / "standing.yaml")
    assert scenario.duration == 5.0 and scenario.solver == "osqp"
    assert scenario.taskset == [str(TASKSETS / "standing.xml")]
    bad = SimScenario(taskset=["x.xml"], solver="quadprog")
    with pytest.raises(ValueError, match="quadprog"):
        bad.validate()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--json", "/nonexistent/folder/r.json"], "folder /nonexistent/folder does not exist"),
        (["--rate", "5000"], "faster than the simulation step"),
        (["--rate", "0"], "control_rate_hz=0.0"),
        (["--duration", "-1"], "duration=-1.0"),
        ([str(REPO / "diagrams" / "standing.yaml")], "either one scenario file"),
    ],
)
def test_cli_refuses_bad_options_before_running(args, message, capsys):
    assert main([str(TASKSETS / "standing.xml"), *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_cli_names_the_scenario_file_on_a_bad_field(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("durration: 3\n")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "durration" in err and "duration" in err


def test_bad_solver_options_are_refused_at_construction():
    from ocra_drake.controllers.solvers import DrakeProgramBackend
    from ocra_drake.exceptions import InvalidInputError

    with pytest.raises(InvalidInputError, match="eps_abss"):
        DrakeProgramBackend("osqp", {"eps_abss": 1e-3})


def test_a_contact_in_the_air_is_reported_at_the_start(tmp_path, capsys):
    xml = tmp_path / "thigh.xml"
    text = (
        (TASKSETS / "standing.xml")
        .read_text()
        .replace(
            "</taskSet>",
            '<task name="ThighContact" type="PointContact"><segment>l_upper_leg</segment>'
            '<params mu="1" margin="0"/></task>\n</taskSet>',
        )
    )
    xml.write_text(text)
    out = tmp_path / "r.json"
    main([str(xml), "--duration", "0.05", "--no-progress", "--json", str(out)])
    err = capsys.readouterr().err
    assert "task 'ThighContact'" in err and "above the ground" in err
    assert f"{xml}:" in err
    warnings = json.loads(out.read_text())["warnings"]
    # Reported once, first (the verdict's messages, if any, come after it).
    assert "ThighContact" in warnings[0]
    assert sum("ThighContact" in w for w in warnings) == 1


def test_scenario_yaml_syntax_errors_and_a_scalar_taskset(tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text(": : :\n")
    assert main([str(broken)]) == 2
    err = capsys.readouterr().err
    assert str(broken) in err and "Traceback" not in err
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text(f"taskset: {TASKSETS / 'standing.xml'}\nduration: 0.1\n")
    assert load_scenario(scalar).taskset == [str(TASKSETS / "standing.xml")]
    no_taskset = tmp_path / "default.yaml"
    no_taskset.write_text("duration: 0.1\n")
    assert load_scenario(no_taskset).taskset == [str(TASKSETS / "standing.xml")]


def test_plot_needs_a_png_name(capsys):
    assert main([str(TASKSETS / "standing.xml"), "--plot", "/tmp/x.svg", "--no-progress"]) == 2
    assert "expected a .png file name" in capsys.readouterr().err


def test_bench_refuses_a_bad_json_path_before_running(capsys):
    from ocra_drake.bench import main as bench_main

    assert bench_main(["--json", "/nonexistent/folder/b.json"]) == 2
    assert "folder /nonexistent/folder does not exist" in capsys.readouterr().err


# ----- the verdict's rules -------------------------------------------------------------------
def _report(**changes):
    from ocra_drake.sim import SimReport

    fields = dict(
        taskset=["x.xml"],
        duration_s=1.0,
        simulated_s=1.0,
        control_rate_hz=1000.0,
        solver="osqp",
        completed=True,
        fell=False,
        fall_reason=None,
        qp_failures=0,
        max_torque_ratio=0.5,
        min_normal_force_n=100.0,
        max_foot_slip_m=1e-4,
        max_joint_limit_violation_rad=-0.1,
        max_joint_velocity_ratio=0.1,
        min_cop_margin_m=0.01,
        base_height_start_m=0.6,
        base_height_min_m=0.6,
        controller_time_ms={"median": 1.0, "p99": 2.0, "max": 3.0},
        real_time_factor=1.0,
        wall_time_s=1.0,
        settle_time_s=0.5,
        ticks=1000,
        tasks={"ComTask": {"min_error": 0.0}},
    )
    fields.update(changes)
    return SimReport(**fields)


def test_the_verdict_passes_a_clean_run():
    from ocra_drake.sim.report import judge

    assert judge(_report()) == ([], [])


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        # 1 %: 10 of 1000 ticks are allowed (a warning), 11 are not.
        ({"qp_failures": 11, "qp_failures_unplanned": 11}, "the QP failed on 11 of 1000 ticks"),
        ({"nan_ticks": 1}, "non-finite torques"),
        ({"max_torque_ratio": 1.01}, "exceeded its limit"),
        (
            {"lost_support": [{"frame": "l_sole", "start_s": 1.2, "duration_s": 0.05}]},
            "support 'l_sole' lost its contact at t=1.200 s for 50 ms",
        ),
        ({"max_foot_slip_m": 5.1e-3}, "slid 5.1 mm (more than 5 mm)"),
    ],
)
def test_each_rule_of_the_verdict_fails_a_run(changes, fragment):
    from ocra_drake.sim.report import judge

    report = _report(**changes)
    problems, _ = judge(report)
    assert len(problems) == 1 and fragment in problems[0], problems
    report.problems = problems
    assert not report.ok
    assert json.loads(report.to_json())["ok"] is False


def test_the_verdict_excludes_deliberate_outages_and_tolerates_few_failures():
    from ocra_drake.sim.report import judge

    # 400 outage ticks all fail on purpose, and 6 of the other 600 fail: 1 %, allowed.
    report = _report(qp_failures=406, qp_failures_unplanned=6, outage_ticks=400)
    problems, warnings = judge(report)
    assert problems == []
    assert len(warnings) == 1 and "6 of 600 ticks outside the deliberate outage" in warnings[0]
    # 7 of 600 are too many.
    problems, _ = judge(_report(qp_failures=407, qp_failures_unplanned=7, outage_ticks=400))
    assert "7 of 600 ticks" in problems[0]
    # A slip of exactly the bound is allowed.
    assert judge(_report(max_foot_slip_m=5e-3)) == ([], [])


def test_a_task_above_its_tolerance_most_of_the_settled_time_fails_the_run():
    """More than half of the samples after the settle time above the tolerance: a broken
    rule; fewer, but ending above it: a warning; the smallest error of the run (0 at the
    start for a held target) does not matter."""
    from ocra_drake.sim.report import judge

    task = {
        "min_error": 0.0,
        "final_error": 0.04,
        "tolerance": 0.02,
        "unit": "m",
        "settle_time_s": 1.0,
        "min_error_after_settle": 0.039,
        "max_error_after_settle": 0.04,
        "share_above_tolerance": 1.0,
    }
    problems, _ = judge(_report(tasks={"ComTask": task}))
    assert len(problems) == 1 and "task 'ComTask' did not hold its target" in problems[0]
    assert "above its tolerance on 100% of the time after its settle time" in problems[0]
    problems, warnings = judge(_report(tasks={"ComTask": {**task, "share_above_tolerance": 0.3}}))
    assert problems == [] and "task 'ComTask' ended above its tolerance" in warnings[0]
    assert judge(_report(tasks={"ComTask": {**task, "share_above_tolerance": None}})) == ([], [])


def test_a_support_in_the_air_is_a_lost_support_and_the_run_exits_1(tmp_path, capsys):
    # The thigh contact is active in the controller but never touches the ground.
    xml = tmp_path / "thigh.xml"
    xml.write_text(
        (TASKSETS / "standing.xml")
        .read_text()
        .replace(
            "</taskSet>",
            '<task name="ThighContact" type="PointContact"><segment>l_upper_leg</segment>'
            '<params mu="1" margin="0"/></task>\n</taskSet>',
        )
    )
    out = tmp_path / "r.json"
    code = main([str(xml), "--duration", "0.1", "--no-progress", "--json", str(out)])
    report = json.loads(out.read_text())
    assert code == 1 and report["fell"] is False and report["ok"] is False
    (loss,) = report["lost_support"]
    assert loss["frame"] == "l_upper_leg" and loss["start_s"] == pytest.approx(0.05, abs=2e-3)
    assert any("lost its contact" in p for p in report["problems"])
    assert any("lost its contact" in w for w in report["warnings"])
    assert "lost its contact" in capsys.readouterr().err
    for key in ("fallback_ticks", "nan_ticks", "tick_p999_ms", "max_solve_ms", "ticks"):
        assert key in report
    assert report["ticks"] == 100


# ----- disturbances and the filter -----------------------------------------------------------
@pytest.fixture(scope="module")
def sim_plant():
    from pydrake.systems.framework import DiagramBuilder

    from ocra_drake.robots.icub import add_icub_simulation

    return add_icub_simulation(DiagramBuilder())


def test_state_noise_is_gaussian_on_the_joints_only_and_repeats_with_its_seed(sim_plant):
    import numpy as np

    from ocra_drake.sim.disturbances import StateNoise

    plant, instance = sim_plant.plant, sim_plant.model_instance
    nq, nv = plant.num_positions(instance), plant.num_velocities(instance)

    def samples(seed, ticks=range(400)):
        noise = StateNoise(
            plant=plant, model_instance=instance, sigma_q=1e-3, sigma_v=1e-2, seed=seed, period=1e-3
        )
        context = noise.CreateDefaultContext()
        x = np.arange(nq + nv, dtype=float)
        noise.state_input.FixValue(context, x)
        out = []
        for k in ticks:
            context.SetTime(k * 1e-3)
            out.append(noise.noisy_state_output.Eval(context) - x)
        return np.array(out)

    a, b, c = samples(0), samples(0), samples(1)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    # The floating base (quaternion, position; angular, linear velocity) is exact.
    assert np.all(a[:, :7] == 0) and np.all(a[:, nq : nq + 6] == 0)
    assert np.std(a[:, 7:nq]) == pytest.approx(1e-3, rel=0.1)
    assert np.std(a[:, nq + 6 :]) == pytest.approx(1e-2, rel=0.1)
    # One sample per tick: constant within a period.
    np.testing.assert_array_equal(samples(0, [0.0005 / 1e-3])[0], a[0])


def test_the_velocity_filter_is_a_first_order_low_pass():
    import math

    import numpy as np
    from pydrake.systems.analysis import Simulator

    from ocra_drake.filters import VelocityFilter

    f = VelocityFilter(num_positions=2, num_velocities=2, cutoff_hz=20.0, period=1e-3)
    context = f.CreateDefaultContext()
    f.state_input.FixValue(context, np.array([0.3, -0.2, 0.0, 0.0]))
    simulator = Simulator(f, context)
    simulator.AdvanceTo(0.0105)  # starts from the first velocity seen: 0
    f.state_input.FixValue(context, np.array([0.3, -0.2, 1.0, -2.0]))
    alpha = 1.0 - math.exp(-2 * math.pi * 20.0 * 1e-3)
    y = 0.0
    for k in range(11, 60):
        simulator.AdvanceTo(k * 1e-3)
        y = y + alpha * (1.0 - y)
        out = f.filtered_state_output.Eval(context)
        # At a sample time the output already includes that sample.
        assert out[2] == pytest.approx(y, rel=1e-9) and out[3] == pytest.approx(-2 * y, rel=1e-9)
        np.testing.assert_array_equal(out[:2], [0.3, -0.2])
    # After 49 samples (about 6 time constants of 8 ms), nearly the input.
    assert 0.99 < y < 1.0
    from ocra_drake.exceptions import InvalidInputError

    with pytest.raises(InvalidInputError, match="cutoff_hz=600"):
        VelocityFilter(num_positions=2, num_velocities=2, cutoff_hz=600.0, period=1e-3)


def test_joint_friction_opposes_the_joint_velocities(sim_plant):
    import numpy as np

    from ocra_drake.sim.disturbances import JointFriction

    plant = sim_plant.plant
    friction = JointFriction(plant=plant, friction=2.0)
    context = friction.CreateDefaultContext()
    v = np.linspace(-0.05, 0.05, plant.num_velocities())
    friction.state_input.FixValue(context, np.concatenate([np.zeros(plant.num_positions()), v]))
    tau = friction.generalized_force_output.Eval(context)
    np.testing.assert_array_equal(tau[:6], 0.0)  # the floating base
    np.testing.assert_allclose(tau[6:], -2.0 * np.tanh(v[6:] / 0.01))


def test_mass_scale_scales_the_simulated_robot_only():
    from pydrake.systems.framework import DiagramBuilder

    from ocra_drake.robots.icub import add_icub_simulation

    heavy = add_icub_simulation(DiagramBuilder(), mass_scale=1.2)
    nominal = 33.0616727
    total = sum(
        heavy.plant.get_body(b).default_mass()
        for b in heavy.plant.GetBodyIndices(heavy.model_instance)
    )
    assert total == pytest.approx(1.2 * nominal, rel=1e-6)
    with pytest.raises(ValueError, match="mass_scale"):
        add_icub_simulation(DiagramBuilder(), mass_scale=0.0)


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("mass_scale", -1.0, "mass_scale=-1.0"),
        ("state_noise", [1e-3, 1e-2], "state_noise=[0.001, 0.01]"),
        ("state_noise", [1e-3, -1.0, 0], "sigma_v=-1.0"),
        ("state_noise", [1e-3, 1e-2, 0.5], "seed=0.5"),
        ("actuator_delay_ticks", 3, "actuator_delay_ticks=3"),
        ("joint_friction", float("nan"), "joint_friction=nan"),
        ("velocity_filter_hz", 500.0, "velocity_filter_hz=500.0"),
        ("position_filter_hz", 50.0, "needs velocity_filter_hz"),
    ],
)
def test_bad_disturbance_fields_are_refused(field, value, fragment):
    scenario = SimScenario(**{field: value})
    with pytest.raises(ValueError, match=re.escape(fragment)):
        scenario.validate()


def test_the_disturbance_systems_are_wired():
    from ocra_drake.sim.run import build_simulation

    diagram, *_ = build_simulation(
        SimScenario(
            state_noise=[1e-3, 1e-2, 0],
            velocity_filter_hz=20.0,
            actuator_delay_ticks=2,
            joint_friction=1.0,
        )
    )
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"state_noise", "velocity_filter", "actuator_delay", "joint_friction"} <= names
    delay = next(s for s in diagram.GetSystems() if s.get_name() == "actuator_delay")
    assert type(delay).__name__ == "DiscreteTimeDelay"


def test_the_cli_takes_every_disturbance_and_reports_gains_near_the_edge(tmp_path, capsys):
    xml = tmp_path / "stiff.xml"
    xml.write_text((TASKSETS / "standing.xml").read_text().replace('kp="60"', 'kp="1e5"'))
    out = tmp_path / "r.json"
    args = [str(xml), "--duration", "0.05", "--no-progress", "--json", str(out)]
    args += ["--mass-scale", "1.2", "--state-noise", "1e-3", "1e-2", "3", "--actuator-delay", "1"]
    args += ["--joint-friction", "0.5", "--velocity-filter", "20", "--position-filter", "50"]
    # (0 or 1: on a busy machine a solve may run out of its time budget.)
    assert main(args) in (0, 1)
    err = capsys.readouterr().err
    assert "task 'ComTask': kp=100000" in err and "close to the stability edge" in err
    report = json.loads(out.read_text())
    assert report["completed"] and report["ticks"] == 50
    assert any("close to the stability edge" in w for w in report["warnings"])
    assert main([str(xml), "--actuator-delay", "3", "--no-progress"]) == 2
    assert "actuator_delay_ticks=3" in capsys.readouterr().err


def test_the_monitor_books_each_tick(sim_plant):
    import numpy as np

    from ocra_drake.controllers.controller import ControllerStatus
    from ocra_drake.controllers.fallback import ControlMode
    from ocra_drake.sim import RunMonitor
    from ocra_drake.sim.run import build_simulation

    diagram, plant, controller, instance = build_simulation(SimScenario())
    monitor = RunMonitor(diagram, plant, controller, instance, 1.0, outage=[0.002, 0.002])
    na = controller.model.na
    ticks = [
        (ControlMode.QP, True, 0.001, np.zeros(na)),  # t = 0
        (ControlMode.HOLD, False, 0.0095, np.zeros(na)),  # t = 1 ms: a failure
        (ControlMode.BALANCE, False, 0.0, np.zeros(na)),  # t = 2 ms: the outage
        (ControlMode.BALANCE, False, 0.0, np.full(na, np.nan)),  # t = 3 ms: the outage, NaN
        (ControlMode.HOLD, False, 0.002, np.zeros(na)),  # t = 4 ms: a failure
    ]
    for i, (mode, success, solve, tau) in enumerate(ticks, start=1):
        monitor._tick(ControllerStatus(mode, success, 0, 0, solve, 0.001, i), tau)
    assert monitor.outage_ticks == 2 and monitor.planned_failures == 2
    assert monitor.fallback_ticks == 4 and monitor.nan_ticks == 1
    assert sum(monitor.solver_results.values()) == 3


def test_a_pose_and_a_partial_posture_reach_their_targets():
    """hand_pose.xml: the left hand's Pose task (3 cm forward and up, turned 0.2 rad
    about the vertical) and the neck's PartialPosture (yaw 0.3, pitch -0.15 rad) are
    within 5 mm / 0.02 rad of their targets after 3 s, iCub standing."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import build_simulation

    scenario = SimScenario(taskset=[str(TASKSETS / "hand_pose.xml")], duration=3.0)
    diagram, plant, controller, instance = build_simulation(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    simulator.Initialize()
    ctrl = controller.GetMyContextFromRoot(root)
    pose_error = controller.GetOutputPort("error_LeftHandPose")
    start = pose_error.Eval(ctrl).copy()
    simulator.AdvanceTo(3.0)
    error = pose_error.Eval(ctrl)
    # The targets were away at the start: 4.2 cm and 0.2 rad.
    assert np.linalg.norm(start[:3]) > 0.04 and np.linalg.norm(start[3:]) > 0.19
    assert np.linalg.norm(error[:3]) < 5e-3  # m
    assert np.linalg.norm(error[3:]) < 0.02  # rad
    neck = controller.GetOutputPort("error_Neck").Eval(ctrl)
    assert np.abs(neck).max() < 0.02  # rad
    status = controller.GetOutputPort("status").Eval(ctrl)
    assert status.success and status.total_failures == 0
    com = controller.GetOutputPort("error_ComTask").Eval(ctrl)
    assert np.linalg.norm(com) < 5e-3

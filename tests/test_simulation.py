"""Behaviour in a Drake simulation: the robot stands, the CoM shifts, the hand reaches."""

from __future__ import annotations

import json

import pytest
from conftest import TASKSETS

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


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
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
    assert len(warnings) == 1 and "ThighContact" in warnings[0]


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

"""Studies of many simulations (``python -m ocra_drake.sweep``) and their executors.

The sweeps simulate the fixed-base arm of ``models/arm/`` for 0.3 s (a run
takes well under a second), so the tests exercise the whole path (plan,
run folders, workers, reports, table) in seconds. What they check is what
the issue promises: the same table whatever executes the runs, a study
started again runs only the runs without a result, a run that raises is a
row with its error, and errors name the bad parameter and the valid choices.
"""

from __future__ import annotations

import json

import pytest
from utils import REPO, TASKSETS

from ocra_drake import executors
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.sim import load_scenario
from ocra_drake.sweep import cli
from ocra_drake.sweep import study as study_module
from ocra_drake.sweep.params import apply_taskset, parse_parameter
from ocra_drake.sweep.spec import parse_sweep
from ocra_drake.sweep.study import load_study, run_study
from ocra_drake.sweep.table import WALL_CLOCK_FIGURES
from ocra_drake.taskset import read_taskset

ARM_BASE = f"""\
taskset: [{TASKSETS / "arm_reach.xml"}]
robot: {REPO / "models" / "arm" / "arm.urdf"}
fixed_base: true
initial_positions: [0.0, 0.5, 1.2, 0.0, 0.8, 0.0]
duration: 0.3
settle_time: 0.2
solver: daqp
"""
#: 8 runs: 4 gains on a grid, 2 random posture weights for each.
EIGHT_RUNS = """\
sweep:
  grid:
    task.ToolReach.kp: [20, 40, 80, 160]
  random:
    task.FullPosture.weight: {loguniform: [1.0e-4, 1.0e-2]}
  samples: 2
  seed: 3
  plot: {figure: tasks.ToolReach.rms_error}
"""


def write_sweep(folder, sweep: str, base: str = ARM_BASE):
    path = folder / "sweep.yaml"
    path.write_text(base + sweep)
    return path


@pytest.fixture(scope="module")
def eight(tmp_path_factory):
    """The 8-run study, and its table run in process (computed once)."""
    folder = tmp_path_factory.mktemp("eight")
    study = load_study(write_sweep(folder, EIGHT_RUNS))
    with executors.InProcess() as executor:
        result = run_study(study, folder / "in_process", executor=executor, progress=False)
    return study, result, result.table.read_text()


# ----- the same table whatever executes the runs ----------------------------------------------
def test_the_eight_run_sweep_in_process_has_a_row_per_run_with_its_figures(eight):
    study, result, table = eight
    assert len(study.runs) == 8 and len(result.executed) == 8
    # At kp=20 (ω = √20 ≈ 4.5 rad/s, critically damped) the reach is still outside its 3 cm
    # tolerance 0.2 s after the start: those runs are "not ok", the stiffer ones hold it.
    assert [r["status"] for r in result.rows] == ["not ok"] * 2 + ["ok"] * 6
    # The grid's first parameter varies slowest; two draws of the weight per gain.
    assert [r["task.ToolReach.kp"] for r in result.rows] == [20, 20, 40, 40, 80, 80, 160, 160]
    weights = [r["task.FullPosture.weight"] for r in result.rows]
    assert len(set(weights)) == 8 and all(1e-4 <= w <= 1e-2 for w in weights)
    # A stiffer reach tracks better: the figure follows the parameter.
    errors = [r["tasks.ToolReach.rms_error"] for r in result.rows]
    assert errors[0] > errors[-1] > 0
    assert table.splitlines()[0].startswith("run,task.ToolReach.kp,task.FullPosture.weight,status")
    # No wall-clock figure in the table: it is the same on any machine.
    for figure in WALL_CLOCK_FIGURES:
        assert figure not in table
    assert result.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Each run's folder reproduces it with the ordinary command's input.
    run_dir = result.folder / "runs" / result.rows[0]["run"]
    assert 'kp="20"' in (run_dir / "arm_reach.xml").read_text()
    report = json.loads((run_dir / "report.json").read_text())
    assert report["ok"] is False and report["taskset"] == ["arm_reach.xml"]
    assert "task 'ToolReach' did not hold its target" in report["problems"][0]


def test_the_local_pool_gives_the_same_table_from_worker_processes(eight, tmp_path):
    study, _, table = eight
    with executors.LocalPool(workers=2) as executor:
        result = run_study(study, tmp_path, executor=executor, progress=False)
    assert result.table.read_text() == table
    assert len(result.executed) == 8


@pytest.mark.slow
def test_ray_in_local_mode_gives_the_same_table(eight, tmp_path):
    """Ray's start takes most of this test's 15 s."""
    pytest.importorskip(
        "ray", reason="Ray is not installed: pip install 'ocra_drake[ray]' (CI installs it)"
    )
    study, _, table = eight
    with executors.RayExecutor(workers=2) as executor:
        result = run_study(study, tmp_path, executor=executor, progress=False)
    assert result.table.read_text() == table
    assert len(result.executed) == 8


# ----- resuming -------------------------------------------------------------------------------
def test_a_study_killed_halfway_runs_only_the_missing_runs_when_started_again(
    tmp_path, monkeypatch
):
    study = load_study(
        write_sweep(tmp_path, "sweep:\n  grid:\n    task.ToolReach.kp: [20, 40, 80, 160]\n")
    )
    real = study_module.execute_run
    calls = []

    def killed_after_two(job):
        if len(calls) == 2:
            raise KeyboardInterrupt  # the study is killed during its third run
        calls.append(job.key)
        return real(job)

    monkeypatch.setattr(study_module, "execute_run", killed_after_two)
    with pytest.raises(KeyboardInterrupt):
        run_study(study, tmp_path / "out", executor=executors.InProcess(), progress=False)
    done = {p.parent.name for p in (tmp_path / "out" / "runs").glob("*/report.json")}
    assert done == set(calls) and len(done) == 2
    # No half-written result of the killed run.
    assert not list((tmp_path / "out" / "runs").glob("*/*.tmp"))

    calls.clear()
    monkeypatch.setattr(study_module, "execute_run", lambda job: calls.append(job.key) or real(job))
    result = run_study(study, tmp_path / "out", executor=executors.InProcess(), progress=False)
    missing = [r.key for r in study.runs if r.key not in done]
    assert calls == missing and len(calls) == 2
    assert sorted(result.reused) == sorted(done) and result.executed == missing
    assert [r["status"] for r in result.rows] == ["not ok", "ok", "ok", "ok"]  # kp=20: see above
    # Planned again (a new process would), the study has the same keys: nothing runs.
    calls.clear()
    again = load_study(tmp_path / "sweep.yaml")
    run_study(again, tmp_path / "out", executor=executors.InProcess(), progress=False)
    assert calls == []


@pytest.mark.slow
def test_a_sweep_command_killed_with_sigkill_resumes_with_the_missing_runs(tmp_path, capsys):
    """The command itself, killed (SIGKILL: no clean-up) once two runs are done."""
    import signal
    import subprocess
    import sys
    import time

    sweep = write_sweep(
        tmp_path,
        "sweep:\n  grid:\n    task.ToolReach.kp: [10, 20, 40, 80, 160, 320]\n",
        ARM_BASE.replace("duration: 0.3", "duration: 0.5"),
    )
    out = tmp_path / "out"
    command = [sys.executable, "-m", "ocra_drake.sweep", str(sweep), "--out", str(out)]
    process = subprocess.Popen([*command, "--workers", "1", "--no-progress"])
    try:
        while len(list(out.glob("runs/*/report.json"))) < 2 and process.poll() is None:
            time.sleep(0.01)  # polling only: what is checked is counted from the files
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    done = len(list(out.glob("runs/*/report.json")))
    assert 2 <= done < 6
    assert cli.main([str(sweep), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert f"6 runs: {6 - done} run now, {done} reused" in capsys.readouterr().out
    assert len(list(out.glob("runs/*/report.json"))) == 6


def test_run_keys_follow_what_the_run_is_not_where_it_is_listed(tmp_path):
    grid = "sweep:\n  grid:\n    task.ToolReach.kp: [20, 40]\n"
    two = load_study(write_sweep(tmp_path, grid))
    three = load_study(write_sweep(tmp_path, grid.replace("[20, 40]", "[10, 20, 40]")))
    assert [r.key for r in three.runs][1:] == [r.key for r in two.runs]
    longer = load_study(write_sweep(tmp_path, grid, ARM_BASE.replace("0.3", "0.4", 1)))
    assert not {r.key for r in longer.runs} & {r.key for r in two.runs}
    # A task set of other content (same path) is another run.
    copy = tmp_path / "arm_reach.xml"
    copy.write_text((TASKSETS / "arm_reach.xml").read_text())
    base = ARM_BASE.replace(str(TASKSETS / "arm_reach.xml"), str(copy))
    same = load_study(write_sweep(tmp_path, grid, base))
    assert [r.key for r in same.runs] == [r.key for r in two.runs]
    copy.write_text(copy.read_text().replace('weight="1.0"', 'weight="2.0"', 1))
    edited = load_study(write_sweep(tmp_path, grid, base))
    assert not {r.key for r in edited.runs} & {r.key for r in two.runs}


# ----- a run that raises ----------------------------------------------------------------------
def test_a_run_that_raises_is_a_row_with_its_error_and_fails_only_on_request(tmp_path, capsys):
    # mass_scale is only for iCub: the arm's run raises when its Diagram is built.
    sweep = write_sweep(tmp_path, "sweep:\n  grid:\n    mass_scale: [1.0, 1.2]\n")
    out = str(tmp_path / "out")
    assert cli.main([str(sweep), "--out", out, "--workers", "1", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    rows = list(csv_rows(tmp_path / "out" / "table.csv"))
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "InvalidInputError: mass_scale=1.2" in rows[1]["error"] and rows[1]["ok"] == ""
    assert "1 with an error" in printed
    # Started again, the failed run is a result too (not run again) unless asked.
    code = cli.main(
        [str(sweep), "--out", out, "--workers", "1", "--no-progress", "--fail-on-error"]
    )
    assert code == 1
    assert "0 run now, 2 reused" in capsys.readouterr().out
    cli.main([str(sweep), "--out", out, "--workers", "1", "--no-progress", "--retry-failed"])
    assert "1 run now, 1 reused" in capsys.readouterr().out


def csv_rows(path):
    import csv

    with open(path, newline="") as f:
        yield from csv.DictReader(f)


# ----- parameters and their errors ------------------------------------------------------------
@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ("grid: {solvr: [osqp]}", "'solvr'; valid fields: taskset, duration"),
        ("grid: {plant_config.time_stp: [0.001]}", "plant_config has no field 'time_stp'"),
        ("grid: {'pushes[0].force': [[1, 0, 0]]}", "pushes is empty in the scenario"),
        ("grid: {solver: [osqp, qpoases]}", "solver='qpoases': valid choices are"),
        (
            "grid: {task.Reach.kp: [1]}",
            "no task called 'Reach' in arm_reach.xml; tasks: FullPosture",
        ),
        ("grid: {task.ToolReach.mu: [1]}", "'ToolReach' (Cartesian) has no parameter 'mu'"),
        ("grid: {task.ToolReach.kp: [-1]}", "task.ToolReach.kp=-1"),
        ("grid: {task.ToolReach.kp: [1]}\n  figures: [max_torque]", "no field 'max_torque'"),
        ("grid: {task.ToolReach.kp: [1]}\n  figures: [tasks.Tool.rms_error]", "no task 'Tool'"),
        ("grid: {solver: [osqp]}\n  sample: 3", "unknown key 'sample'; valid keys: grid"),
        ("random: {mass_scale: {normal: [1, 2]}}\n  samples: 2", "unknown distribution 'normal'"),
        ("grid: {'pushes[0]force': [1]}", "expected field names and list indices"),
    ],
)
def test_a_bad_sweep_is_refused_before_any_run_naming_the_parameter(tmp_path, sweep, message):
    path = write_sweep(tmp_path, "sweep:\n  " + sweep + "\n")
    with pytest.raises(InvalidInputError) as error:
        load_study(path)
    assert message in str(error.value)
    assert str(path) in str(error.value)


def test_the_cli_refuses_bad_input_with_status_2(tmp_path, capsys):
    assert cli.main([str(tmp_path / "none.yaml")]) == 2
    no_sweep = tmp_path / "plain.yaml"
    no_sweep.write_text(ARM_BASE)
    assert cli.main([str(no_sweep)]) == 2
    sweep = write_sweep(tmp_path, "sweep:\n  grid:\n    task.ToolReach.kp: [20]\n")
    assert cli.main([str(sweep), "--workers", "0"]) == 2
    assert cli.main([str(sweep), "--figure", "tasks.ToolReach.rms"]) == 2
    err = capsys.readouterr().err
    assert "sweep file not found" in err and "no 'sweep:' section" in err
    assert "workers=0: expected a whole number >= 1" in err and "STAT one of rms_error" in err
    assert "Traceback" not in err


def test_task_set_parameters_are_written_into_the_runs_copies_and_read_by_the_reader(tmp_path):
    text = (TASKSETS / "standing.xml").read_text()
    mu, kp = parse_parameter("task.*Sole*.mu"), parse_parameter("task.ComTask.kp")
    files = apply_taskset({"standing.xml": text}, [(mu, 0.4), (kp, 100)])
    path = tmp_path / "standing.xml"
    path.write_text(files["standing.xml"])
    taskset = read_taskset(path)
    contacts = [s.name for s in taskset.contacts]
    assert len(contacts) == 8 and {taskset.config(c).mu for c in contacts} == {0.4}
    com = taskset.config("ComTask")
    # The file gives no kd for the CoM: the reader's default (2√kp) follows the new kp.
    assert com.kp == 100 and com.kd is None
    # Everything else is as the original says.
    original = read_taskset(TASKSETS / "standing.xml")
    assert taskset.config("FullPosture") == original.config("FullPosture")


def test_scenario_paths_reach_nested_fields_and_list_items(tmp_path):
    base = ARM_BASE + "pushes:\n  - {force: [0, 0, 0], start: 0.1, duration: 0.1, body: tool}\n"
    sweep = "sweep:\n  grid:\n    pushes[0].force[1]: [5.0]\n    plant_config.time_step: [0.0005]\n"
    (run,) = load_study(write_sweep(tmp_path, sweep, base)).runs
    assert run.scenario["pushes"][0]["force"] == [0, 5.0, 0]
    assert run.scenario["plant_config"]["time_step"] == 0.0005


def test_random_draws_follow_the_seed():
    spec = {"random": {"mass_scale": {"uniform": [0.8, 1.2]}, "solver": ["osqp", "daqp"]}}
    points = parse_sweep({**spec, "samples": 5, "seed": 1}).points()
    assert points == parse_sweep({**spec, "samples": 5, "seed": 1}).points()
    assert points != parse_sweep({**spec, "samples": 5, "seed": 2}).points()
    assert all(0.8 <= p["mass_scale"] <= 1.2 and p["solver"] in ("osqp", "daqp") for p in points)


def test_each_run_seeds_the_global_generators_from_its_key(tmp_path, monkeypatch):
    """A run that draws from numpy's or Python's global generator draws the same
    numbers whichever worker runs it, after whichever other run."""
    import random

    import numpy as np

    import ocra_drake.sim

    class Drawn:
        def to_json(self):
            return json.dumps({"numpy": float(np.random.random()), "python": random.random()})

    monkeypatch.setattr(ocra_drake.sim, "run_simulation", lambda scenario, progress: Drawn())
    (run,) = load_study(write_sweep(tmp_path, "sweep:\n  grid:\n    solver: [osqp]\n")).runs
    job = study_module.RunJob(run.key, run.scenario_yaml(), run.files, run.seed)
    first = study_module.execute_run(job)
    np.random.random(), random.random()  # another run's draws in between
    assert study_module.execute_run(job) == first
    other = study_module.execute_run(study_module.RunJob(run.key, job.scenario_yaml, job.files, 7))
    assert other["numpy"] != first["numpy"] and other["python"] != first["python"]


def test_the_shipped_sweep_plans_five_gains_and_is_a_scenario_for_the_sim_command():
    path = REPO / "diagrams" / "sweep_com_kp.yaml"
    study = load_study(path)
    assert [r.params["task.ComTask.kp"] for r in study.runs] == [15, 30, 60, 120, 240]
    assert study.spec.plot.figure == "com_offset_xy_max_m"
    # ocra_drake.sim reads the same file without its sweep: section.
    scenario = load_scenario(path)
    assert scenario.pushes[0].force == [100.0, 0.0, 0.0] and scenario.duration == 2.5

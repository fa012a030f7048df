"""The simulation's verdict against what happened to the robot, and bounded work.

Each case of the issue gives the verdict its description calls for, judged by
the simulated plant (the robot's base, centre of mass and contacts), never by
the controller's own figures:

- a run that ends mid-fall fails, and the robot does fall when the run goes on;
- a 30 % heavier robot than the controller's model fails on its CoM error;
- gains the validator refuses as unstable are refused by ``ocra_drake.sim``;
- a task set with contacts on one sole does not report a fall at t ≈ 0 (the
  other foot standing on the ground is a warning);
- gains the validator accepts but that make the torques chatter fail the run.

The recovered side push (OK with a warning) is in ``test_robustness.py``, which
simulates it already. Bounded work: durations, rates, file sizes and task
counts within documented ranges, refused with clear messages; the monitor's
memory constant in the run's length.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from utils import TASKSETS

from ocra_drake.sim import SimScenario, main, run_simulation
from ocra_drake.sim import run as run_module
from ocra_drake.sim.monitor import (
    CHATTER_WINDOW,
    SAMPLE_PERIOD,
    TORQUE_CHANGE_START,
    DecimatedSeries,
    ErrorStats,
    LogHistogram,
    RunMonitor,
    support_margin,
)
from ocra_drake.sim.report import CHATTER_LIMIT_NM, falling_reason
from ocra_drake.taskset.__main__ import main as validate

STANDING = TASKSETS / "standing.xml"


def variant(tmp_path, name, old, new, count=1):
    """standing.xml with ``old`` replaced by ``new`` (``count`` times; 0: all)."""
    text = STANDING.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new) if count == 0 else text.replace(old, new, count))
    return path


# ----- the cases of the issue ----------------------------------------------------------------
@pytest.mark.slow
def test_a_run_that_ends_mid_fall_fails_and_the_robot_does_fall():
    """130 N from behind at 1 s for 0.1 s: at 2 s the verdict says the robot is falling
    (its base tilted beyond 30° and tilting further, its capture point outside the feet
    and moving away), and the same simulation carried on shows it right: the base goes
    below 70 % of its start height within 0.4 s (the fall rule then stops the run).

    Broken by: the falling-at-the-end rule removed (the 2 s run would be OK), or the
    base-height fall rule removed."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import Push, build_simulation

    scenario = SimScenario(
        taskset=[str(STANDING)],
        duration=2.0,
        pushes=[Push(force=[130.0, 0.0, 0.0], start=1.0, duration=0.1)],
    )
    diagram, plant, controller, instance = build_simulation(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    monitor = RunMonitor(diagram, plant, controller, instance, 3.0, end_time=2.0)
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(2.0)
    assert not monitor.fell  # the base is still high: only the falling rule can tell
    report = run_module._report(scenario, monitor, 2.0, 1.0, None, True, [])
    run_module._judge(report, {})
    assert not report.ok and report.fell
    assert report.fall_reason.startswith("falling at the end of the run")
    falling = report.falling
    assert falling["tilt_end_deg"] > 45 and falling["tilt_end_deg"] > falling["tilt_start_deg"]
    assert falling["capture_point_margin_end_m"] < -0.1
    assert any("the robot is falling at the end" in p for p in report.problems)
    assert falling_reason(falling) is not None
    # The physical outcome: the robot goes down.
    start_height = monitor.base_start
    while root.get_time() < 2.4 and not monitor.fell:
        simulator.AdvanceTo(root.get_time() + 0.01)
    base = plant.GetFloatingBaseBodies().pop()
    height = plant.get_body(base).EvalPoseInWorld(plant_context).translation()[2]
    assert height < 0.7 * start_height + 0.01
    assert monitor.fell and "base height" in monitor.fall_reason


def test_a_robot_30_percent_heavier_than_its_model_fails_on_its_com_error():
    """The simulated iCub 30 % heavier than the controller's model sags: its CoM, measured
    on the plant, drops more than the CoM task's 2 cm tolerance and stays there; the run
    fails on the CoM task's error (and the posture's), though the robot stands.

    Broken by: the task-error rule removed (the run is OK), or the tolerance judged on
    the smallest error of the run (which is 0 at the start)."""
    report = run_simulation(
        SimScenario(taskset=[str(STANDING)], duration=0.8, settle_time=0.4, mass_scale=1.3),
        progress=False,
    )
    assert report.completed and not report.fell, report.fall_reason
    assert report.com_sag_m > 0.02  # the plant's CoM: beyond the tolerance
    com = report.tasks["ComTask"]
    assert com["tolerance"] == pytest.approx(0.02) and com["unit"] == "m"
    assert com["min_error"] < 0.01  # at the start the error is small...
    assert com["min_error_after_settle"] > 0.02  # ...then it stays above the tolerance
    assert com["share_above_tolerance"] > 0.9
    assert not report.ok
    assert any(p.startswith("task 'ComTask' did not hold its target") for p in report.problems)


def test_gains_the_validator_refuses_are_refused_by_the_simulation(tmp_path, capsys):
    """Posture kp = 2e5 (kd = 2√kp) is unstable at 1 kHz with a period of delay: the
    validator refuses it (exit 1), and so does ``ocra_drake.sim`` (exit 2, nothing
    simulated), with the same message at the same line."""
    path = variant(tmp_path, "unstable.xml", 'kp="5.0" kd="4.5"', 'kp="2e5"')
    assert validate([str(path)]) == 1
    refused = capsys.readouterr().err.strip()
    assert "unstable at the control period 0.001 s" in refused
    assert refused.startswith(f"{path}:16: task 'FullPosture':")
    assert main([str(path), "--duration", "0.1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert refused in err and "Traceback" not in err


def test_a_one_sole_task_set_does_not_fall_at_the_start(tmp_path):
    """Contacts on the left sole only: the right foot stands on the ground from the first
    step. That is a warning naming the foot's body, not a fall.

    Broken by: a body that is not a support touching the ground counted as a fall."""
    text = re.sub(
        r'  <task name="RightSole[^>]*>.*?</task>\n', "", STANDING.read_text(), flags=re.S
    )
    assert text.count("PointContact") == 4
    path = tmp_path / "one_sole.xml"
    path.write_text(text)
    report = run_simulation(SimScenario(taskset=[str(path)], duration=0.1), progress=False)
    assert report.completed and not report.fell, report.fall_reason
    (touch,) = report.ground_touches
    assert touch["body"] == "r_ankle_2" and touch["time_s"] <= 0.005
    assert any(
        w.startswith("r_ankle_2 touched the ground") and "not a declared support" in w
        for w in report.warnings
    )
    assert not any("touched the ground" in p for p in report.problems)


class TorqueRecorder(RunMonitor):
    """The run's monitor, which also keeps every tick's torques (for the test's own
    figures)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.torques = []

    def _tick(self, status, tau):
        super()._tick(status, tau)
        self.torques.append(((status.ticks - 1) * self.period, tau.copy()))


def test_gains_near_their_stability_edge_make_the_torques_chatter_and_the_run_fail(
    tmp_path, monkeypatch
):
    """Posture kp = 1e5 at 1 kHz: the validator accepts it with a warning (within a factor
    1.42 of its stability edge). Simulated, nothing falls and every task holds, but the
    torques vibrate: a sustained oscillation far faster than any task's motion, whose
    tick-to-tick change (its RMS computed here from the torques sent) is far above the
    standing robot's. The run fails on the chatter rule alone.

    Broken by: the chatter rule removed (the run is OK)."""
    path = variant(tmp_path, "stiff.xml", 'kp="5.0" kd="4.5"', 'kp="1e5"')
    assert validate([str(path)]) == 0
    recorders = []

    def recorder(*args, **kwargs):
        recorders.append(TorqueRecorder(*args, **kwargs))
        return recorders[-1]

    monkeypatch.setattr(run_module, "RunMonitor", recorder)
    report = run_simulation(
        SimScenario(taskset=[str(path)], duration=0.8, settle_time=0.4), progress=False
    )
    assert report.completed and not report.fell, report.fall_reason
    assert all(t["share_above_tolerance"] == 0.0 for t in report.tasks.values())
    (recorded,) = recorders
    times = np.array([t for t, _ in recorded.torques])
    tau = np.array([x for _, x in recorded.torques])
    settled = tau[times >= TORQUE_CHANGE_START - 1e-9]
    changes = np.diff(settled, axis=0)
    # A vibration: the joint whose torque changes most oscillates at a frequency far
    # above any task's motion (measured: 73 Hz, ±7 N·m), and does not die out.
    joint = int(np.argmax(np.mean(changes**2, axis=0)))
    swing = settled[:, joint] - settled[:, joint].mean()
    spectrum = np.abs(np.fft.rfft(swing))
    frequency = np.fft.rfftfreq(swing.size, recorded.period)[np.argmax(spectrum)]
    assert frequency > 20.0
    half = changes.shape[0] // 2
    assert np.mean(changes[half:] ** 2) > 0.5 * np.mean(changes[:half] ** 2)
    per_window = round(CHATTER_WINDOW / recorded.period)
    windows = [
        np.sqrt(np.mean(changes[k : k + per_window] ** 2))
        for k in range(0, len(changes) - per_window + 1, per_window)
    ]
    median = report.chatter["median_rms_nm"]
    assert median == pytest.approx(np.median(windows), rel=0.03)
    assert median > CHATTER_LIMIT_NM
    assert report.torque_change_rms_nm > 1e3 * 1e-5  # standing iCub: 1e-5 N·m
    (problem,) = report.problems
    assert problem.startswith("the torques chatter")
    assert not report.ok


# ----- the validator and the simulation refuse the same input --------------------------------
def test_a_first_qp_made_infeasible_by_the_margins_is_refused_naming_them(tmp_path, capsys):
    """1000 N of friction-cone margin on each of the eight sole corners asks for 8000 N of
    normal force from a 324 N robot: the first QP is infeasible. The validator refuses
    the task set (it solved the first tick), naming the margins, their lines and the
    robot's weight, and ``ocra_drake.sim`` refuses it before simulating.

    Broken by: the validator checking only that the first tick's torques are finite
    (the fallback's are)."""
    path = variant(tmp_path, "margins.xml", 'margin="0.05"', 'margin="1000"', count=0)
    assert validate([str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}: the controller's first QP, at the start state, failed" in err
    assert "kInfeasibleConstraints" in err
    assert "every contact's friction-cone margin at 0" in err and "324.3 N" in err
    assert "'LeftSole_Heel_Inner' 1000 N at line 31" in err
    assert main([str(path), "--duration", "0.1", "--no-progress"]) == 2
    assert "every contact's friction-cone margin at 0" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("old", "new", "line", "fragment"),
    [
        # A contact point 1e308 m from its sole: refused by the reader with its line.
        ('x="-0.02" y="-0.02" z="0" qw="0" qx="0.707107"', 'x="-0.02" y="-0.02" z="1e308" qw="0" '
         'qx="0.707107"', 32, "<offset> z='1e308' is outside its range [-10, 10] m"),
        # 2 m from its sole: within the reader's range, beyond iCub's reach.
        ('x="-0.02" y="-0.02" z="0" qw="0" qx="0.707107"', 'x="-0.02" y="-0.02" z="2" qw="0" '
         'qx="0.707107"', 32, "beyond the robot's reach of"),
    ],
)  # fmt: skip
def test_an_offset_beyond_reach_is_refused_at_its_line_by_both(
    tmp_path, capsys, old, new, line, fragment
):
    path = variant(tmp_path, "far.xml", old, new)
    assert validate([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:{line}: task 'LeftSole_Heel_Inner':") and fragment in err
    assert main([str(path), "--duration", "0.1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}:" in err and fragment in err and "Traceback" not in err


@pytest.mark.parametrize("rate", ["9.99", "20000", "1e-9", "nan", "inf"])
def test_the_validator_and_the_simulation_refuse_the_same_rates(rate, capsys):
    """One range, [10, 10000] Hz, for both (the simulation also needs a rate no faster
    than its plant's step)."""
    assert validate([str(STANDING), "--rate", rate]) == 2
    assert "expected a control rate in [10, 10000] Hz" in capsys.readouterr().err
    assert main([str(STANDING), "--rate", rate, "--no-progress"]) == 2
    assert "expected a control rate in [10, 10000] Hz" in capsys.readouterr().err


def test_the_rate_range_ends_are_accepted_by_the_validator(capsys):
    assert validate([str(STANDING), "--rate", "10000"]) == 0
    # At 10 Hz standing.xml's CoM gains are unstable: refused for its gains, not its rate.
    assert validate([str(STANDING), "--rate", "10"]) == 1
    err = capsys.readouterr().err
    assert "unstable at the control period 0.1 s" in err and "control rate in" not in err
    assert main([str(STANDING), "--rate", "10", "--no-progress"]) == 2  # the same refusal
    err = capsys.readouterr().err
    assert "unstable at the control period 0.1 s" in err and "control rate in" not in err


# ----- bounded work --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--duration", "1e308"], "duration=1e+308: expected a simulated time in (0, 86400] s"),
        (["--duration", "1e300"], "duration=1e+300"),
        (["--duration", "86400.5"], "duration=86400.5"),
        (["--push", "1e300", "0", "0", "1", "0.1"], "of norm at most 10000 N"),
        (["--push", "10", "0", "0", "1e300", "0.1"], "start in [0, 86400]"),
        (["--solver-outage", "1", "1e300"], "solver_outage=[1.0, 1e+300]"),
    ],
)
def test_durations_and_forces_out_of_range_are_refused_before_running(args, fragment, capsys):
    assert main([str(STANDING), *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_a_50000_task_file_is_refused_at_its_1001st_entry(tmp_path, capsys):
    """The reader stops at the first entry past the limit (it does not read the rest);
    the message names the file, that entry's line and the limit."""
    path = tmp_path / "many.xml"
    path.write_text(
        "<taskSet>\n"
        + "".join(f'<task name="c{i}" type="CoM"/>\n' for i in range(50_000))
        + "</taskSet>\n"
    )
    assert path.stat().st_size < 2 * 1024 * 1024  # under the size limit: the count refuses it
    assert validate([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:1002: too many entries") and "at most 1000" in err
    assert main([str(path), "--no-progress"]) == 2
    assert "too many entries" in capsys.readouterr().err


def test_a_file_over_2_mib_is_refused_before_it_is_parsed(tmp_path, capsys):
    path = tmp_path / "huge.xml"
    path.write_bytes(b"<taskSet>" + b" " * (2 * 1024 * 1024) + b"</taskSet>")
    assert validate([str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}: the file is {path.stat().st_size} bytes, more than the 2097152" in err


def test_entries_are_counted_across_files_and_contact_sets(tmp_path):
    """1000 entries in all: a contact set counts one per point, the files add up."""
    from ocra_drake.exceptions import TaskSetError
    from ocra_drake.taskset import read_taskset

    offsets = "".join("<offset>0 0 0</offset>" for _ in range(600))
    a = tmp_path / "a.xml"
    a.write_text(f'<task name="set" type="ContactSetTaskManager"><segment>l_sole</segment>'
                 f'<params mu="1"/>{offsets}</task>')  # fmt: skip
    b = tmp_path / "b.xml"
    b.write_text(
        "<tasks>"
        + "".join(
            f'<task name="p{i}" type="FullPosture"><params kp="1"/></task>' for i in range(400)
        )
        + "</tasks>"
    )
    assert len(read_taskset(a, b)) == 1000
    b.write_text(b.read_text().replace("</tasks>", '<task name="x" type="CoM"/></tasks>'))
    with pytest.raises(TaskSetError, match="this is entry 1001"):
        read_taskset(a, b)


def test_every_number_of_a_task_set_has_a_range(tmp_path):
    """A sample of each kind of number, each refused beyond its range with its line."""
    from ocra_drake.exceptions import TaskSetError
    from ocra_drake.taskset import parse_taskset_string

    cases = {
        '<params kp="1e9"/>': "kp='1e9' is outside its range [0, 1e+08] 1/s²",
        '<params kp="1" kd="1e6"/>': "kd='1e6' is outside its range [0, 100000] 1/s",
        '<params kp="1" transitionTime="1e6"/>': "transitionTime='1e6' is outside its range",
        '<params kp="1" hierarchyLevel="2000000"/>': "hierarchyLevel='2000000' is outside",
        '<params kp="1"/><desired x="1e3"/>': "<desired> x='1e3' is outside its range [-100, 100]",
        '<params kp="1"/><trajectory type="minimumJerk"><waypoint x="0.1" duration="1e6"/>'
        "</trajectory>": "duration='1e6' is outside its range [0, 86400] s",
    }
    for body, fragment in cases.items():
        with pytest.raises(TaskSetError, match=re.escape(fragment)) as info:
            parse_taskset_string(f'<task name="t" type="CoM">{body}</task>', file="r.xml")
        assert info.value.line == 1


def test_tolerances_and_strict_contact_are_read_and_checked():
    from ocra_drake.exceptions import TaskSetError
    from ocra_drake.sim.report import task_tolerances
    from ocra_drake.taskset import parse_taskset_string

    text = (
        '<tasks><task name="com" type="CoM"><params kp="1"/></task>'
        '<task name="hand" type="Cartesian"><segment>l_hand</segment><params kp="1"/></task>'
        '<tolerance task="hand" error="0.2" settleTime="1.5"/>'
        '<verdict strictContact="true"/></tasks>'
    )
    taskset = parse_taskset_string(text)
    assert taskset.tolerances == {"hand": (0.2, 1.5)} and taskset.strict_contact
    tolerances = task_tolerances(taskset)
    assert tolerances["hand"] == (0.2, 1.5, "m")
    assert tolerances["com"] == (0.02, None, "m")  # the CoM type's default
    for bad, fragment in (
        ('<tolerance task="nope" error="1"/>', "no task 'nope'"),
        ('<tolerance task="com" error="-1"/>', "(0, 1e+06]"),
        ('<tolerance task="com"/>', "needs the attribute(s) error"),
        ('<tolerance task="com" error="1" settleTime="1e9"/>', "[0, 86400] s"),
        ('<verdict strictContact="maybe"/>', "expected true or false"),
    ):
        with pytest.raises(TaskSetError, match=re.escape(fragment)):
            parse_taskset_string(text.replace("<verdict", bad + "<verdict", 1))


# ----- the verdict's rules, each alone -------------------------------------------------------
def test_a_recovered_loss_of_contact_is_a_warning_unless_strict():
    from test_simulation import _report

    from ocra_drake.sim.report import judge

    loss = {"frame": "r_sole", "start_s": 1.4, "duration_s": 0.06, "recovered": True}
    problems, warnings = judge(_report(lost_support=[loss]))
    assert problems == [] and "it regained it" in warnings[0]
    problems, _ = judge(_report(lost_support=[loss], strict_contact=True))
    assert "asks for strict contact" in problems[0]
    problems, _ = judge(_report(lost_support=[{**loss, "recovered": False}]))
    assert "had not regained it at the end" in problems[0]
    problems, _ = judge(_report(lost_support=[{**loss, "duration_s": 0.3}]))
    assert "longer than the 250 ms" in problems[0]


def test_the_falling_rule_needs_the_fall_to_go_on():
    """Tilted but steady (a heavy robot leaning 21°) or back inside the support is not
    falling; tilting further past 30°, or a capture point outside and moving away, is."""
    steady = {
        "window_start_s": 1.8,
        "window_end_s": 2.0,
        "tilt_start_deg": 21.7,
        "tilt_end_deg": 21.3,
        "tilt_min_deg": 21.3,
        "capture_point_margin_start_m": 0.05,
        "capture_point_margin_end_m": 0.05,
        "capture_point_margin_max_m": 0.05,
        "com_margin_end_m": 0.05,
    }
    assert falling_reason(steady) is None
    tipping = {**steady, "tilt_start_deg": 44.0, "tilt_end_deg": 64.0, "tilt_min_deg": 44.0}
    assert "grew from 44° to 64°" in falling_reason(tipping)
    leaning_back = {**tipping, "tilt_start_deg": 64.0, "tilt_end_deg": 44.0}
    assert falling_reason(leaning_back) is None
    outside = {
        **steady,
        "capture_point_margin_start_m": -0.10,
        "capture_point_margin_end_m": -0.23,
        "capture_point_margin_max_m": -0.10,
    }
    assert "23.0 cm outside the support" in falling_reason(outside)
    coming_back = {**outside, "capture_point_margin_end_m": -0.05}
    assert falling_reason(coming_back) is None
    airborne = {**steady, **dict.fromkeys(("capture_point_margin_start_m",
                "capture_point_margin_end_m", "capture_point_margin_max_m"), None)}  # fmt: skip
    assert "nothing touches the ground" in falling_reason(airborne)


def test_support_margins_are_signed_distances():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert support_margin(square, np.array([0.5, 0.25])) == pytest.approx(0.25)
    assert support_margin(square, np.array([2.0, 0.5])) == pytest.approx(-1.0)
    assert support_margin(square, np.array([2.0, 2.0])) == pytest.approx(-np.sqrt(2))
    segment = np.array([[0, 0], [1, 0]], dtype=float)
    assert support_margin(segment, np.array([0.5, 0.0])) == pytest.approx(0.0)
    assert support_margin(segment, np.array([0.5, 0.3])) == pytest.approx(-0.3)
    assert support_margin(np.zeros((0, 2)), np.zeros(2)) == -np.inf


# ----- constant memory -----------------------------------------------------------------------
def test_the_decimated_series_stays_within_its_capacity_and_spans_the_run():
    series = DecimatedSeries(["a"], capacity=64)
    n = 100_000
    for k in range(n):
        series.add(k * 1e-3, [float(k)])
        assert series.size <= 64
    t = series.time
    assert 32 <= t.size <= 64 and t[0] == 0.0 and t[-1] > 0.95 * (n - 1) * 1e-3
    steps = np.diff(t)
    np.testing.assert_allclose(steps, steps[0])  # evenly spread
    np.testing.assert_allclose(series.channel("a"), t * 1e3, rtol=1e-12)


def test_the_log_histogram_percentiles_are_within_its_resolution():
    rng = np.random.default_rng(5)
    values = rng.lognormal(mean=np.log(2e-3), sigma=0.7, size=20_000)
    histogram = LogHistogram()
    for v in values:
        histogram.add(v)
    assert histogram.max == values.max() and histogram.count == values.size
    for q in (50, 99, 99.9):
        exact = np.percentile(values, q, method="inverted_cdf")
        assert histogram.percentile(q) == pytest.approx(exact, rel=0.012), q
    assert histogram.counts.size == 2000  # constant: 10 decades of 200 bins


def test_the_error_statistics_are_the_exact_ones():
    rng = np.random.default_rng(6)
    t = np.arange(3000) * 1e-3
    e = np.abs(rng.normal(scale=0.03, size=t.size))
    stats = ErrorStats(settle_time=1.0, tolerance=0.02)
    for ti, ei in zip(t, e, strict=True):
        stats.add(ti, ei)
    after = e[t >= 1.0]
    assert stats.sum_sq == pytest.approx(np.sum(e**2))
    assert (stats.max, stats.min, stats.final) == (e.max(), e.min(), e[-1])
    assert (stats.max_after_settle, stats.min_after_settle) == (after.max(), after.min())
    assert stats.share_above_tolerance == pytest.approx(np.mean(after > 0.02))
    # Samples after the settle time spanning less than 0.1 s are not judged.
    short = ErrorStats(settle_time=2.95, tolerance=0.02)
    for ti, ei in zip(t, e, strict=True):
        short.add(ti, ei)
    assert short.count_after_settle == 50 and short.share_above_tolerance is None


def test_the_monitor_keeps_a_bounded_series_over_a_run():
    """100 steps with room for 16 samples: the series holds at most 16, from the start
    to the end of the run, and every per-step figure is a running one."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import build_simulation

    diagram, plant, controller, instance = build_simulation(SimScenario(duration=0.1))
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    monitor = RunMonitor(
        diagram, plant, controller, instance, 0.05, series_capacity=16, sample_period=0.0
    )
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(0.1)
    assert monitor.samples == 101  # every 1 ms step, t = 0 included
    assert monitor.series.size <= 16
    assert monitor.series.time[0] == 0.0 and monitor.series.time[-1] >= 0.09
    assert monitor.tick_times.count == monitor.ticks == 100
    assert all(s.count == 101 for s in monitor.error_stats.values())


def test_the_monitor_samples_the_robot_every_period_and_every_tick_of_the_controller():
    """The default monitor samples the robot at 200 Hz, and books every controller tick."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import build_simulation

    diagram, plant, controller, instance = build_simulation(SimScenario(duration=0.1))
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    monitor = RunMonitor(diagram, plant, controller, instance, 0.05, end_time=0.098)
    assert monitor.sample_period == SAMPLE_PERIOD == 0.005
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(0.098)
    # t = 0, 0.005, ..., 0.095 (20 samples), and the end time.
    assert monitor.samples == 21
    assert list(monitor.series.time[-3:]) == pytest.approx([0.09, 0.095, 0.098])
    assert monitor.tick_times.count == monitor.ticks == 98
    with pytest.raises(ValueError, match="sample_period=-1"):
        RunMonitor(diagram, plant, controller, instance, 0.05, sample_period=-1)


def test_the_json_holds_the_verdicts_figures(tmp_path):
    out = tmp_path / "r.json"
    assert main([str(STANDING), "--duration", "0.1", "--no-progress", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    for key in ("falling", "chatter", "ground_touches", "max_base_tilt_deg", "strict_contact"):
        assert key in report
    assert report["falling"]["capture_point_margin_end_m"] > 0.03  # inside the feet
    for task in report["tasks"].values():
        assert {"tolerance", "settle_time_s", "share_above_tolerance", "unit"} <= set(task)

"""The robustness suite (``python -m ocra_drake.robustness``), short version.

What the issue promises, checked where it holds: a 100 N push from behind
and a 130 N side push survived with no failed QP, a 400 ms solver outage
survived, ±20 % mass stands with the centre of mass within 1 cm
horizontally, sensor noise tamed by the filter, and in every case no torque
above its limit and no NaN torque. Each case is simulated once (2 s) and
shared by the tests; the slower ones are marked ``slow``. The solves have no
wall-clock budget (the default), so the outcome does not depend on how busy
the machine is.

What the controller does not do yet is an ``xfail(strict=True)`` with the
figure measured.
"""

from __future__ import annotations

import json

import pytest
from lxml import etree
from utils import TASKSETS

from ocra_drake import robustness
from ocra_drake.taskset import read_taskset

STANDING = TASKSETS / "standing.xml"
_RESULTS: dict = {}


def case(name: str) -> dict:
    """The summary of one case of the short suite (simulated once per test session)."""
    if name not in _RESULTS:
        results = robustness.run_suite(STANDING, short=True, names=[name])
        _RESULTS[name] = results["cases"][name]
    return _RESULTS[name]


def _sane(row: dict) -> None:
    assert row["error"] is None, row["error"]
    assert row["nan_ticks"] == 0
    assert row["max_torque_ratio"] <= 1.0 + 1e-9


# ----- fast: the suite's pieces --------------------------------------------------------------
def test_the_short_suite_has_every_case_and_the_promised_pushes():
    names = [c.name for c in robustness.cases(short=True)]
    for expected in (
        "push +x 100 N",
        "push +y 130 N",
        "mass -20%",
        "mass +20%",
        "noise",
        "noise + filter",
        "delay 1",
        "delay 2",
        "outage 400 ms",
        "impossible CoM",
    ):
        assert expected in names
    full = [c.name for c in robustness.cases()]
    assert len(full) > len(names)
    # A push of 0.1 s on the floating base at t = 1 s.
    (push,) = robustness.push_case("+y", 130.0).fields["pushes"]
    assert push.force == [0.0, 130.0, 0.0] and push.start == 1.0 and push.duration == 0.1
    assert push.body == ""


def test_the_impossible_com_variant_aims_outside_the_feet(tmp_path):
    path = robustness.impossible_com_taskset(STANDING, tmp_path)
    taskset = read_taskset(path)
    desired = taskset.by_name("ComTask").desired
    assert desired.relative and desired.values[1] == pytest.approx(robustness.IMPOSSIBLE_COM_Y)
    # The left sole's outer edge is at y = 0.11 m: 20 cm beyond it.
    assert abs(robustness.IMPOSSIBLE_COM_Y - 0.11 - 0.2) < 0.01
    no_com = tmp_path / "no_com.xml"
    root = etree.fromstring(STANDING.read_bytes())
    for task in root.findall("task"):
        if task.get("type") == "CoM":
            root.remove(task)
    no_com.write_bytes(etree.tostring(root))
    with pytest.raises(ValueError, match="no CoM task"):
        robustness.impossible_com_taskset(no_com, tmp_path)


def test_the_cli_refuses_bad_input(capsys):
    assert robustness.main(["/nonexistent.xml"]) == 2
    assert robustness.main([str(STANDING), "--cases", "walk on the moon"]) == 2
    err = capsys.readouterr().err
    assert (
        "No such file, nor a shipped task set" in err
        and "'/nonexistent.xml'" in err
        and "unknown case 'walk on the moon'" in err
    )
    assert "Traceback" not in err


def test_the_cli_prints_the_table_and_writes_every_figure(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = robustness.main(
        [str(STANDING), "--cases", "mass +20%", "--duration", "0.3", "--json", str(out)]
    )
    assert code == 0
    table = capsys.readouterr().out
    assert "mass +20%" in table and "p99.9ms" in table
    results = json.loads(out.read_text())
    row = results["cases"]["mass +20%"]
    for key in (
        "fell",
        "qp_failures",
        "fallback_ticks",
        "max_torque_ratio",
        "nan_ticks",
        "tick_p999_ms",
        "max_solve_ms",
        "com_offset_xy_max_m",
        "com_sag_m",
        "report",
    ):
        assert key in row
    # The mass case's robot is heavier than the controller thinks: it sags.
    assert row["com_sag_m"] > 1e-3


# ----- simulations ---------------------------------------------------------------------------
def test_a_100_n_push_from_behind_is_survived_without_a_failed_qp():
    row = case("push +x 100 N")
    _sane(row)
    assert not row["fell"]
    assert row["qp_failures"] == 0


def test_a_400_ms_solver_outage_is_survived():
    row = case("outage 400 ms")
    _sane(row)
    assert not row["fell"]
    report = row["report"]
    assert report["outage_ticks"] == 400
    # The outage's own failures are not held against the run.
    assert report["qp_failures"] >= 400 and row["qp_failures"] == 0
    assert report["fallback_ticks"] >= 400


@pytest.mark.slow
def test_a_130_n_side_push_is_survived_without_a_failed_qp():
    """The push tips iCub onto its left sole's outer edge and lifts the right sole;
    standing.xml's contact kd brings that sole to rest (zero acceleration alone kept
    it rising in the controller's model: a fall at t=1.92 s, 9 failed QPs and 448
    ticks without the joint-limit rows)."""
    row = case("push +y 130 N")
    _sane(row)
    assert not row["fell"]
    assert row["qp_failures"] == 0
    report = row["report"]
    # The verdict: OK, the right sole's short loss of contact (the robot tips onto the
    # left sole's edge and comes back) a warning, as its recovery is.
    assert row["ok"], row["problems"]
    assert report["lost_support"] and all(loss["recovered"] for loss in report["lost_support"])
    assert max(loss["duration_s"] for loss in report["lost_support"]) < 0.25
    assert any("it regained it" in w for w in report["warnings"])
    assert report["falling"]["capture_point_margin_end_m"] > 0.0  # back over the feet
    # Measured: every QP solves with the joint-limit rows, no joint past its limit.
    assert report["limit_relaxations"] == 0
    assert report["max_joint_limit_violation_rad"] < 1e-3
    assert report["max_foot_slip_m"] < 0.005


@pytest.mark.parametrize("name", [pytest.param("mass -20%", marks=pytest.mark.slow), "mass +20%"])
def test_a_20_percent_mass_error_stands_with_the_com_within_1_cm(name):
    row = case(name)
    _sane(row)
    assert not row["fell"]
    assert row["com_offset_xy_max_m"] < 0.01


@pytest.mark.slow
def test_the_filter_tames_sensor_noise_and_standing_stays_ok():
    noisy, filtered = case("noise"), case("noise + filter")
    for row in (noisy, filtered):
        _sane(row)
        assert not row["fell"]
    assert filtered["ok"], filtered["problems"]
    # Measured: 0.094 N·m RMS without the filter, 0.011 with it.
    assert filtered["torque_change_rms_nm"] < noisy["torque_change_rms_nm"] / 4


@pytest.mark.slow
@pytest.mark.parametrize("name", ["delay 1", "delay 2", "friction 1 N·m"])
def test_the_other_cases_send_sane_torques_and_stand(name):
    """Sane torques, and the robot stands at the end: it did not fall, is not falling
    (its capture point over the feet, from the simulated plant), and breaks no rule.

    Broken by: anything that makes the robot fall in these cases (sane torques alone
    would not notice)."""
    row = case(name)
    _sane(row)
    assert not row["fell"], row["fall_reason"]
    assert row["report"]["falling"]["capture_point_margin_end_m"] > 0.0
    assert row["ok"], row["problems"]


@pytest.mark.slow
def test_the_impossible_com_case_sends_sane_torques():
    _sane(case("impossible CoM"))


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="not yet: measured here (1 s budgets): with the CoM asked 22 cm outside the feet "
    "every QP solves (118 ticks without the joint-limit rows), but the weighted compromise "
    "follows the CoM task and iCub tips over (l_hand touched the ground at t=0.707 s); the "
    "validator and ocra_drake.sim warn about the target (tests/test_support.py)",
)
def test_an_impossible_com_target_does_not_drop_the_robot():
    row = case("impossible CoM")
    assert not row["fell"], row["fall_reason"]
    # The run must say the target was never reached (a warning, not a failure).
    assert any("never reached its target" in w for w in row["report"]["warnings"])

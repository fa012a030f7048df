"""The benchmark command runs and reports the problem's shape (no speed assertion:
speed targets belong to the benchmark, not to timed unit tests)."""

from __future__ import annotations

import json

from ocra_drake.bench import DEFAULT_TASKSET, main, run_benchmark


def test_benchmark_reports_ticks_split_and_problem_size():
    result = run_benchmark([DEFAULT_TASKSET], ticks=30, warmup=5)
    assert result["qp_failures"] == 0
    # iCub: nv = 38, na = 32, 8 point contacts x 3 forces.
    assert result["variables"] == 38 + 32 + 8 * 3
    # Equation of motion (38) + no-motion rows (8 x 3).
    assert result["equalities"] == 38 + 8 * 3
    # Torque limits (32) + 6 friction facets per contact.
    assert result["inequalities"] == 32 + 8 * 6
    t = result["tick_us"]
    assert 0 < t["median"] <= t["p90"] <= t["p99"]
    assert set(result["split_us"]) == {"model", "tasks", "qp_update", "solve"}
    assert sum(result["split_us"].values()) <= t["p99"] * 1.5


def test_benchmark_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["--ticks", "20", "--warmup", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {"tick_us", "split_us", "variables", "equalities", "inequalities"} <= set(data)
    assert "median" in capsys.readouterr().out

"""The benchmark command runs every configuration and reports the problem's shape (no
speed assertion: speed targets belong to the benchmark, not to timed unit tests)."""

from __future__ import annotations

import json

from ocra_drake.bench import DEFAULT_TASKSET, main, run_benchmark
from ocra_drake.controllers.formulations import FORMULATIONS
from ocra_drake.controllers.solvers import SOLVERS


def test_benchmark_times_every_configuration_and_reports_the_sizes():
    result = run_benchmark([DEFAULT_TASKSET], ticks=20, warmup=3)
    configurations = {(c["solver"], c["formulation"]): c for c in result["configurations"]}
    assert set(configurations) == {(s, f) for s in SOLVERS for f in FORMULATIONS}
    nv, na, forces = 38, 32, 8 * 3
    sizes = {"full": nv + na + forces, "acc-force": nv + forces, "reduced": na + forces}
    for (solver, formulation), c in configurations.items():
        assert c["qp_failures"] == 0, (solver, formulation)
        assert c["variables"] == sizes[formulation]
        t = c["tick_us"]
        assert 0 < t["median"] <= t["p90"] <= t["p99"] <= t["max"]
        assert set(c["split_us"]) == {"model", "tasks", "qp_update", "solve"}
    # Equalities: the dynamics rows each formulation keeps plus 8 x 3 no-motion rows.
    assert configurations[("osqp", "full")]["equalities"] == nv + 24
    assert configurations[("osqp", "acc-force")]["equalities"] == 6 + 24
    assert configurations[("osqp", "reduced")]["equalities"] == 24
    default = configurations[(result["default"]["solver"], result["default"]["formulation"])]
    assert result["tick_us"] == default["tick_us"] and result["variables"] == default["variables"]


def test_benchmark_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    argv = ["--ticks", "10", "--warmup", "2", "--solver", "daqp", "--json", str(out)]
    assert main([*argv, "--formulation", "acc-force"]) == 0
    data = json.loads(out.read_text())
    assert {"tick_us", "split_us", "variables", "equalities", "inequalities"} <= set(data)
    assert [(c["solver"], c["formulation"]) for c in data["configurations"]] == [
        ("daqp", "acc-force")
    ]
    assert "median" in capsys.readouterr().out

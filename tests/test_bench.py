"""The benchmark command runs every configuration and reports the problem's shape (no
speed assertion: speed targets belong to the benchmark, not to timed unit tests)."""

from __future__ import annotations

import json

import pytest

from ocra_drake.bench import DEFAULT_TASKSET, SPLIT_KEYS, main, run_benchmark
from ocra_drake.controllers.formulations import FORMULATIONS
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError


def test_benchmark_times_every_configuration_and_reports_the_sizes():
    result = run_benchmark([DEFAULT_TASKSET], ticks=20, warmup=3, rounds=1, processes=False)
    configurations = {(c["solver"], c["formulation"]): c for c in result["configurations"]}
    assert set(configurations) == {(s, f) for s in SOLVERS for f in FORMULATIONS}
    nv, na, forces = 38, 32, 8 * 3
    sizes = {"full": nv + na + forces, "acc-force": nv + forces, "reduced": na + forces}
    for (solver, formulation), c in configurations.items():
        assert c["qp_failures"] == 0, (solver, formulation)
        assert c["variables"] == sizes[formulation]
        t = c["tick_us"]
        assert 0 < t["median"] <= t["p90"] <= t["p99"] <= t["max"]
        assert set(c["split_us"]) == set(SPLIT_KEYS)
        # The phases are parts of the step: their medians cannot exceed its maximum.
        assert sum(v for k, v in c["split_us"].items() if k != "other") < t["max"]
        assert c["kernel"] == "compiled"
        assert set(c["assembly"].values()) == {"compiled"}
    # Equalities: the dynamics rows each formulation keeps plus 8 x 3 no-motion rows.
    assert configurations[("osqp", "full")]["equalities"] == nv + 24
    assert configurations[("osqp", "acc-force")]["equalities"] == 6 + 24
    assert configurations[("osqp", "reduced")]["equalities"] == 24
    default = configurations[(result["default"]["solver"], result["default"]["formulation"])]
    assert result["tick_us"] == default["tick_us"] and result["variables"] == default["variables"]


def test_benchmark_cli_runs_each_configuration_in_its_own_process(tmp_path, capsys):
    out = tmp_path / "b.json"
    argv = ["--ticks", "10", "--warmup", "2", "--rounds", "2", "--solver", "daqp"]
    argv += ["--formulation", "acc-force", "--kernel", "python", "--kernel", "compiled"]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {"tick_us", "split_us", "variables", "equalities", "inequalities"} <= set(data)
    assert [(c["solver"], c["formulation"], c["kernel"]) for c in data["configurations"]] == [
        ("daqp", "acc-force", "python"),
        ("daqp", "acc-force", "compiled"),
    ]
    python, compiled = data["configurations"]
    assert len(python["round_medians_us"]) == 2
    assert set(python["assembly"].values()) == {"python"}
    assert python["assembly"].keys() == compiled["assembly"].keys()
    assert python["variables"] == compiled["variables"]
    text = capsys.readouterr().out
    assert "kernel python: python rows for" in text and "kernel compiled: compiled" in text


def test_benchmark_refuses_bad_choices_and_reports_a_failing_worker():
    with pytest.raises(InvalidInputError, match="valid choices"):
        run_benchmark([DEFAULT_TASKSET], kernels=["fortran"])
    with pytest.raises(InvalidInputError, match="rounds=0"):
        run_benchmark([DEFAULT_TASKSET], rounds=0)
    with pytest.raises(InvalidInputError, match="no such file"):
        run_benchmark(["nowhere.xml"])
    # A negative seed fails inside the worker process (numpy refuses it): the error
    # names the configuration and carries the worker's message.
    failure = r"benchmark of wocra/daqp/full/compiled failed: ValueError"
    with pytest.raises(OcraDrakeError, match=failure):
        run_benchmark(
            [DEFAULT_TASKSET], ticks=1, warmup=0, solvers=["daqp"], formulations=["full"], seed=-1
        )

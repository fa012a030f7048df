"""The executors behind the sweep and the robustness suite (``ocra_drake.executors``).

The sweep's tests (``tests/test_sweep.py``) compare whole tables across the
executors; these check the executors themselves, and that the robustness
suite gives the same figures in the pool as in process.
"""

from __future__ import annotations

import os
import sys

import pytest
from utils import TASKSETS

from ocra_drake import executors, robustness
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.sweep.table import WALL_CLOCK_FIGURES

STANDING = TASKSETS / "standing.xml"


def _pid_or_raise(x):
    if x == 2:
        raise ValueError("job 2 fails")
    return x, os.getpid()


def test_the_local_pool_runs_jobs_in_worker_processes_and_a_raising_job_is_an_outcome():
    with executors.LocalPool(workers=2) as pool:
        outcomes = dict(pool.run(_pid_or_raise, [0, 1, 2, 3]))
    assert sorted(outcomes) == [0, 1, 2, 3]
    assert outcomes[2].error == "ValueError: job 2 fails" and "Traceback" in outcomes[2].traceback
    assert not outcomes[2].lost
    values = [outcomes[i].value for i in (0, 1, 3)]
    assert [v[0] for v in values] == [0, 1, 3]
    assert os.getpid() not in {v[1] for v in values}


def test_in_process_runs_in_this_process_in_order():
    outcomes = list(executors.InProcess().run(_pid_or_raise, [0, 1, 2]))
    assert [i for i, _ in outcomes] == [0, 1, 2]
    assert outcomes[1][1].value == (1, os.getpid()) and outcomes[2][1].error


def test_make_executor_chooses_and_refuses(monkeypatch):
    assert isinstance(executors.make_executor(workers=1), executors.InProcess)
    assert isinstance(executors.make_executor(), executors.LocalPool)
    assert executors.make_executor().workers == executors.default_workers()
    with pytest.raises(InvalidInputError, match="workers=0"):
        executors.make_executor(workers=0)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(InvalidInputError, match=r"pip install 'ocra_drake\[ray\]'"):
        executors.make_executor(ray="")


def test_the_robustness_cli_refuses_bad_executor_options(capsys):
    assert robustness.main([str(STANDING), "--workers", "0"]) == 2
    assert "workers=0: expected a whole number >= 1" in capsys.readouterr().err


def test_a_robustness_case_that_raises_stops_the_suite_naming_it(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(
        STANDING.read_text().replace("<segment>torso</segment>", "<segment>trso</segment>")
    )
    with pytest.raises(OcraDrakeError, match=r"case 'delay 1': TaskSetError: .*'trso'"):
        robustness.run_suite(bad, names=["delay 1", "mass +20%"], executor=executors.InProcess())


def _deterministic(value):
    """A row without the figures measured on the wall clock."""
    if isinstance(value, dict):
        return {
            k: _deterministic(v)
            for k, v in value.items()
            if k not in WALL_CLOCK_FIGURES and k not in ("tick_p999_ms", "max_solve_ms")
        }
    return value


@pytest.mark.slow
def test_the_robustness_suite_gives_the_same_figures_in_the_pool_as_in_process():
    names = ["push +y 130 N", "mass +20%"]
    with executors.LocalPool(workers=2) as pool:
        pooled = robustness.run_suite(STANDING, names=names, duration=0.3, executor=pool)
    alone = robustness.run_suite(
        STANDING, names=names, duration=0.3, executor=executors.InProcess()
    )
    assert list(pooled["cases"]) == names
    assert _deterministic(pooled) == _deterministic(alone)
    # The runs measured something: the heavier robot sags.
    assert pooled["cases"]["mass +20%"]["com_sag_m"] > 1e-3


def _die_on_one(x):
    if x == 1:
        os._exit(3)  # the worker process dies (a crash, an out-of-memory kill)
    return x


def test_a_dead_worker_makes_lost_outcomes_and_the_pool_starts_anew():
    with executors.LocalPool(workers=2) as pool:
        outcomes = dict(pool.run(_die_on_one, [0, 1, 2, 3]))
        assert sorted(outcomes) == [0, 1, 2, 3]
        assert outcomes[1].lost and "worker process died" in outcomes[1].error
        for i in (0, 2, 3):  # finished before the crash, or lost with it
            assert outcomes[i].value == i or outcomes[i].lost
        # The broken pool was dropped: the next jobs get fresh workers.
        assert [o.value for _, o in sorted(pool.run(_die_on_one, [0, 2]))] == [0, 2]

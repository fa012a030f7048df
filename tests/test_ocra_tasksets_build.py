"""OCRA's own task sets (read from ../shared/ocra-tasksets when present) build into
controllers, or are refused with a message naming the file and line."""

from __future__ import annotations

from pathlib import Path

import pytest

from ocra_drake.exceptions import TaskSetError
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset

OCRA = Path(__file__).resolve().parents[1].parent / "shared" / "ocra-tasksets"
FILES = sorted(OCRA.glob("*.xml")) if OCRA.is_dir() else []


@pytest.mark.skipif(not FILES, reason="../shared/ocra-tasksets is not present")
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_ocra_taskset_builds_or_is_refused_clearly(path, icub_plant):
    try:
        taskset = read_taskset(path)
        WholeBodyController(plant=icub_plant, taskset=taskset)
    except TaskSetError as e:
        assert str(e).startswith(f"{path}:"), str(e)
        assert e.line is not None
        return
    assert len(taskset) > 0

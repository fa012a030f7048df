"""OCRA's own task sets (read from ../shared/ocra-tasksets when present) build into
controllers for iCub; the two that cannot are refused for the expected reason,
with a message naming the file and line."""

from __future__ import annotations

from pathlib import Path

import pytest

from ocra_drake.exceptions import TaskSetError
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset, robot_names

OCRA = Path(__file__).resolve().parents[1].parent / "shared" / "ocra-tasksets"
FILES = sorted(OCRA.glob("*.xml")) if OCRA.is_dir() else []

#: File → (line, words of the reason). Both are FullPosture <desired> vectors
#: written for other robots (OCRA's 25-joint iCub, a 14-joint example).
EXPECTED_REFUSALS = {
    "exampleTaskSyntax.xml": (4, "<desired> has 14 numbers"),
    "testTasks.xml": (4, "<desired> has 25 numbers"),
}


@pytest.mark.skipif(not FILES, reason="../shared/ocra-tasksets is not present")
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_ocra_taskset_builds_or_is_refused_for_the_expected_reason(path, icub_plant):
    frames, joints = robot_names(icub_plant)
    expected = EXPECTED_REFUSALS.get(path.name)
    if expected is None:
        taskset = read_taskset(path, frames=frames, joints=joints)
        wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
        assert len(wbc.tasks) + len(wbc.contacts) == len(taskset) > 0
        return
    line, reason = expected
    with pytest.raises(TaskSetError) as info:
        read_taskset(path, frames=frames, joints=joints)
    assert str(info.value).startswith(f"{path}:{line}: ")
    assert reason in str(info.value)

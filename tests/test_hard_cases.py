"""The QP solver's hard cases, run with the default solver: every QP solves.

Before the formulation and backend work, Drake's OSQP stopped at its
iteration limit exactly when the problem got hard: a left hand asked 45 cm
forward beside the standing tasks failed on every tick, and a 5 cm hand
circle failed 12 ticks in a row. These runs use the default configuration
(weighted controller, OSQP, acc-force formulation) with a 1 s solve budget,
so that the outcome does not depend on how busy the machine is.
"""

from __future__ import annotations

import pytest
from utils import TASKSETS

from ocra_drake.sim import SimScenario, run_simulation


def _run(taskset: str, duration: float):
    return run_simulation(
        SimScenario(taskset=[str(TASKSETS / taskset)], duration=duration),
        progress=False,
    )


@pytest.mark.slow
def test_a_hand_circle_beside_balance_solves_every_qp_and_tracks():
    r = _run("hand_circle.xml", 2.0)  # one turn of the circle, 5 cm radius, in 2 s
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    assert r.limit_relaxations == 0
    # Measured: hand RMS 0.7 mm, CoM RMS 0.5 mm.
    assert r.tasks["LeftHandCircle"]["rms_error"] < 5e-3
    assert r.tasks["ComTask"]["max_error"] < 5e-3


@pytest.mark.slow
def test_a_hand_asked_45_cm_forward_solves_every_qp():
    # The weighted compromise gives balance away (the strict hierarchy keeps it:
    # test_strategies.py), but while it does every QP solves.
    r = _run("reach_far.xml", 1.0)
    assert r.completed, r.error
    assert r.qp_failures == 0
    assert r.fallback_ticks == 0
    # The hand moves toward the target: its error falls from 45 cm.
    assert r.tasks["LeftHandFarReach"]["min_error"] < 0.35

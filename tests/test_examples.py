"""The examples run (shortened) and do what they say."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_com_sway_tracks_the_trajectory():
    rms = load("com_sway").run(duration=1.0, amplitude=0.015, period=1.0)
    # The reference moves ±1.5 cm; the CoM follows it within a few mm.
    assert rms < 3e-3


def test_readme_library_snippet_runs_and_the_robot_stands(monkeypatch):
    readme = (EXAMPLES.parent / "README.md").read_text()
    section = readme.split("## Using it as a library", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert "simulator.AdvanceTo(2.0)" in code
    monkeypatch.chdir(EXAMPLES.parent)
    namespace = {}
    exec(compile(code.replace("AdvanceTo(2.0)", "AdvanceTo(0.3)"), "README.md", "exec"), namespace)
    sim, context = namespace["sim"], namespace["plant_context"]
    base_z = sim.plant.GetPositions(context, sim.model_instance)[6]  # [quaternion; p_WB]
    assert base_z > 0.6


def test_time_optimal_reach_tracks_a_reference_within_its_limits():
    result = load("time_optimal_reach").run(max_velocity=0.1, max_acceleration=0.5, settle=0.05)
    # 6 cm along x at 0.1 m/s, 0.5 m/s² (0.8 s), then 3 cm back (0.5 s): x is the tightest axis.
    assert abs(result.duration - 1.3) < 1e-3
    assert max(result.velocity_ratio) <= 1 + 1e-9 and max(result.acceleration_ratio) <= 1 + 1e-9
    assert result.velocity_ratio[0] > 0.999 and result.acceleration_ratio[0] > 0.999
    assert result.rms_error < 2e-3 and result.max_error < 5e-3


def test_task_switch_jumps_the_torques_at_once_and_not_with_a_ramp():
    instant, ramped = load("task_switch").run(off_time=0.5, on_time=0.7, duration=0.8)
    assert (instant.transition_time, ramped.transition_time) == (0.0, 0.1)
    assert instant.off_step >= 10 * instant.steady_step
    assert instant.on_step >= 10 * instant.steady_step
    assert ramped.off_step <= instant.off_step / 3 and ramped.on_step <= instant.on_step / 3
    # The same run up to the switch (to well under a micrometre: two simulations of the
    # same physics); then the hand is held again within a centimetre or two.
    assert ramped.error_at_off == pytest.approx(instant.error_at_off, abs=1e-7)
    assert max(instant.final_error, ramped.final_error) < 0.02


def test_stepping_example_starts_its_first_step():
    """A short run (1.6 s): the CoM shift over the right sole is under way, no contact
    has switched yet, nothing failed (tests/test_stepping.py runs the four steps)."""
    report = load("stepping").run(steps=1, duration=1.6)
    assert report.ok and report.qp_failures == 0
    assert report.contact_events == []
    assert report.com_offset_xy_max_m > 0.02  # moving toward the right sole (7 cm away)

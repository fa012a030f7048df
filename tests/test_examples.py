"""The examples run (shortened) and do what they say."""

from __future__ import annotations

import importlib.util
from pathlib import Path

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

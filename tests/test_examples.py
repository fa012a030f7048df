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


def test_readme_library_snippet_runs_and_the_robot_stands(monkeypatch):
    readme = (EXAMPLES.parent / "README.md").read_text()
    section = readme.split("## Using it as a library", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert "simulator.AdvanceTo(2.0)" in code
    monkeypatch.chdir(EXAMPLES.parent)
    namespace = {}
    exec(compile(code.replace("AdvanceTo(2.0)", "AdvanceTo(0.3)"), "README.md", "exec"), namespace)
    plant, context = namespace["plant"], namespace["plant_context"]
    base_z = plant.GetPositions(context, namespace["icub"])[6]
    assert base_z > 0.6

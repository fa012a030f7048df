"""The client generator: its files are ruff-clean, their tests pass as generated and fail on a
broken client, and bad input is refused with exit status 2."""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.new_client import ClientSpec, main, render_client, render_test, write_client

REPO = Path(__file__).resolve().parents[1]
#: The subprocesses import the ocra_drake under test (this checkout), whatever is installed.
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}

#: (name, write_client keywords): every kind, a vector that is not a position, iCub.
CLIENTS = (
    ("reach_client", {"task": "Reach"}),
    ("turn_tool", {"kind": "orientation", "period": 0.02}),
    ("place_tool", {"kind": "pose", "task": "PlaceTool"}),
    ("wrist_joints", {"size": 2, "period": 0.005}),
    ("left_hand", {"robot": "icub", "task": "LeftHandReach"}),
)

#: The generated sine example, uncommented: an edited behaviour.
_SINE = """\
        w, e = 2.0 * np.pi * 0.5, np.eye(self.rate_size)[0]
        value = self.initial_value + 0.02 * np.sin(w * t) * e
        rate = 0.02 * w * np.cos(w * t) * e
        acceleration = -0.02 * w * w * np.sin(w * t) * e
        return Command(value, rate, acceleration, last.weight, last.active, last.memory)
"""

#: Appended to a generated client's class: its reference output sends zeros, not its command.
_BROKEN_OUTPUT = """
    def _calc_reference(self, context, output):
        output.SetFromVector(np.zeros(self.reference_size))
"""


def load_client(written):
    """The class a generated client module defines, imported from its file."""
    spec = importlib.util.spec_from_file_location(written.spec.name, written.client_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, written.spec.class_name)


def _run_pytest(*paths: Path) -> dict[str, str]:
    """Runs pytest in a subprocess on ``paths``; returns {"file.py::test": outcome}."""
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider", *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=paths[0].parent,
        env=ENV,
    )
    outcomes = {}
    for line in result.stdout.splitlines():
        match = re.match(r"(PASSED|FAILED|ERROR) (\S+\.py::\S+)", line)
        if match:
            outcomes[
                Path(match.group(2).split("::")[0]).name + "::" + match.group(2).split("::")[1]
            ] = match.group(1)
    assert outcomes, result.stdout + result.stderr
    return outcomes


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Every client of CLIENTS, an edited one and a broken one, and their test outcomes."""
    good = tmp_path_factory.mktemp("clients")
    for name, kwargs in CLIENTS:
        write_client(name, directory=good, **kwargs)
    # Edited: the behaviour replaced by the sine of its example comment.
    edited = write_client("sine_client", directory=good, task="Sine")
    text = edited.client_path.read_text()
    start = text.index("        value = self.initial_value\n")
    end = text.index("        # <<<<< END OF THE BEHAVIOUR <<<<<")
    edited.client_path.write_text(text[:start] + _SINE + text[end:])
    # Broken: the reference output sends zeros instead of the held command.
    bad = tmp_path_factory.mktemp("broken")
    broken = write_client("broken_client", directory=bad)
    broken.client_path.write_text(broken.client_path.read_text() + _BROKEN_OUTPUT)
    return good, bad, _run_pytest(good, bad)


def test_generated_tests_pass_as_generated(generated):
    _, _, outcomes = generated
    for name, _ in (*CLIENTS, ("sine_client", None)):
        mine = {k: v for k, v in outcomes.items() if k.startswith(f"test_{name}.py::")}
        assert len(mine) == 3, (name, outcomes)
        assert set(mine.values()) == {"PASSED"}, (name, mine)


def test_the_generated_test_fails_on_a_broken_client(generated):
    _, _, outcomes = generated
    key = "test_broken_client.py::test_the_client_drives_the_task_and_the_controller_ticks"
    assert outcomes[key] == "FAILED"


def test_generated_files_are_ruff_clean(generated):
    good, _, _ = generated
    if importlib.util.find_spec("ruff") is None:
        pytest.skip("ruff is not installed")
    config = str(REPO / "pyproject.toml")
    files = [str(p) for p in sorted(good.glob("*.py"))]
    for command in (["check"], ["format", "--check"]):
        result = subprocess.run(
            [sys.executable, "-m", "ruff", *command, "--no-cache", "--config", config, *files],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 0, result.stdout + result.stderr


def test_generated_client_layouts_and_behaviour_checks(tmp_path):
    """Reference sizes per kind, and what behavior() returns is checked."""
    sizes = {"vector": 9, "orientation": 10, "pose": 19}
    for kind, size in sizes.items():
        written = write_client(f"probe_{kind}", kind=kind, directory=tmp_path)
        assert written.spec.reference_size == size
        value = np.zeros(written.spec.value_size)
        if kind != "vector":
            value[0 if kind == "orientation" else 3] = 2.0  # normalized to 1
        client = load_client(written)(initial_value=value)
        context = client.CreateDefaultContext()
        assert client.reference_output.Eval(context).shape == (size,)
        if kind != "vector":
            assert np.linalg.norm(client.last_command(context).value) == pytest.approx(1.0)
        context.SetDiscreteState(client.EvalUniquePeriodicDiscreteUpdate(context))
        assert client.updates(context) == 1
        client.behavior = lambda t, error, last: last._replace(rate=[np.nan] * 3)
        with pytest.raises(InvalidInputError, match=r"behavior\(\) at t=0.0 s: rate="):
            client.EvalUniquePeriodicDiscreteUpdate(context)


def test_the_generated_client_holds_only_what_its_author_edits(tmp_path):
    """Under 80 lines: the sizes and behavior(); the machinery is the library's TaskClient."""
    for kind in ("vector", "orientation", "pose"):
        text = render_client(ClientSpec(name="probe", kind=kind))
        assert len(text.splitlines()) < 80, kind
        (cls,) = [n for n in ast.parse(text).body if isinstance(n, ast.ClassDef)]
        assert [ast.unparse(b) for b in cls.bases] == ["TaskClient"]
        methods = [n.name for n in cls.body if isinstance(n, ast.FunctionDef)]
        assert methods == ["behavior"], (kind, methods)


def test_an_edited_client_runs_its_behaviour_in_a_simulator(tmp_path):
    """The sine of the example comment, uncommented: the reference output is the sine at
    the last update before t (Drake runs an update at t when it steps on from t), held in
    between (the periodic update of the base class)."""
    edited = write_client("sine_probe", directory=tmp_path, period=0.02)
    text = edited.client_path.read_text()
    start = text.index("        value = self.initial_value\n")
    end = text.index("        # <<<<< END OF THE BEHAVIOUR <<<<<")
    edited.client_path.write_text(text[:start] + _SINE + text[end:])
    start_value = np.array([0.1, -0.2, 0.3])
    client = load_client(edited)(initial_value=start_value)
    simulator = Simulator(client)
    context = simulator.get_mutable_context()
    w = 2.0 * np.pi * 0.5
    for t in (0.1, 0.37, 0.5):
        simulator.AdvanceTo(t)
        last_update = (np.ceil(t / 0.02 - 1e-9) - 1) * 0.02
        reference = client.reference_output.Eval(context)
        assert reference[0] == pytest.approx(0.1 + 0.02 * np.sin(w * last_update), abs=1e-12)
        assert reference[3] == pytest.approx(0.02 * w * np.cos(w * last_update), abs=1e-12)
        np.testing.assert_array_equal(reference[1:3], start_value[1:])
    assert client.updates(context) == round(0.5 / 0.02)  # at 0, 0.02, ..., 0.48


# ----- refusals --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["2fast"], "not a Python identifier"),
        (["my-client"], "not a Python identifier"),
        (["class"], "not a Python identifier"),
        (["test_reach"], "starts with 'test'"),
        (["json"], "would shadow"),
        (["numpy"], "would shadow"),
        (["reach", "--task", "bad name"], "task name 'bad name'"),
        (["reach", "--kind", "orientation", "--size", "4"], "only vector clients take a size"),
        (["reach", "--size", "0"], "expected an integer >= 1"),
        (["reach", "--size", "7"], "give N <= 6"),
        (["reach", "--period", "0"], "period=0.0"),
        (["reach", "--period", "nan"], "period=nan"),
        (["reach", "--robot", "icub", "--task", "ComTask"], "already a task of"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(tmp_path, capsys, argv, message):
    assert main([*argv, "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m ocra_drake.new_client: error: ")
    assert message in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_existing_files_are_refused_without_force(tmp_path, capsys):
    assert main(["reach", "--dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "test_reach.py" in out
    client = tmp_path / "reach.py"
    client.write_text("# edited by hand\n")
    assert main(["reach", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "already exist" in err and "--force" in err and str(client) in err
    assert client.read_text() == "# edited by hand\n"  # untouched
    assert main(["reach", "--dir", str(tmp_path), "--force"]) == 0
    assert client.read_text() == render_client(ClientSpec(name="reach"))


def test_argparse_errors_exit_2(tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["reach", "--kind", "scalar", "--dir", str(tmp_path)])
    assert info.value.code == 2


def test_command_line_module_runs(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "ocra_drake.new_client", "waver", "--dir", str(tmp_path)],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "waver.py").is_file() and (tmp_path / "test_waver.py").is_file()
    bad = subprocess.run(
        [sys.executable, "-m", "ocra_drake.new_client", "9lives", "--dir", str(tmp_path)],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert bad.returncode == 2 and "not a Python identifier" in bad.stderr


def test_rendering_is_deterministic_and_names_the_task():
    spec = ClientSpec(name="wave_hand")
    assert (spec.class_name, spec.task, spec.reference_size) == ("WaveHandClient", "WaveHand", 9)
    assert ClientSpec(name="my_client").class_name == "MyClient"
    assert render_client(spec) == render_client(ClientSpec(name="wave_hand"))
    text = render_test(spec)
    assert 'TASK = "WaveHand"' in text and "<segment>tool</segment>" in text
    assert "class WaveHandClient(TaskClient):" in render_client(spec)

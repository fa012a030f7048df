"""Scaffolds a new client: a ready-to-edit client system and its test (OCRA's client generator).

Usage::

    python -m ocra_drake.new_client NAME [--task TASK] [--kind vector|orientation|pose]
        [--size N] [--period 0.01] [--robot arm|icub] [--dir DIR] [--force]

writes ``NAME.py``, a subclass of :class:`~ocra_drake.clients.base.TaskClient`
holding only its sizes and the ``behavior`` method to write, and ``test_NAME.py``,
a pytest module that wires it to a controller on the arm (or iCub), simulates
50 ms and passes as generated. Exit status 0 when both files were written, 2 on
bad input (nothing is written then). See docs/clients.md ("A new client").
"""

from __future__ import annotations

import argparse
import importlib.util
import keyword
import math
import os
import re
import string
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

from ocra_drake.clients.base import KIND_SIZES
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError

KINDS = ("vector", "orientation", "pose")
ROBOTS = ("arm", "icub")
DEFAULT_PERIOD = 0.01

#: Actuated joints per robot (a vector client of N ≠ 3 is tested on N of them).
_ROBOT_JOINTS = {"arm": 6, "icub": 32}
#: The frame the generated test's task is on, per robot.
_ROBOT_FRAMES = {"arm": "tool", "icub": "l_hand"}


#: Task names of tasksets/standing.xml, which the iCub test reads beside its own task.
def _type_name(module_name: str) -> str:
    """The registered type name of the task module ``ocra_drake.tasks.<module_name>``."""
    import importlib

    return importlib.import_module(f"ocra_drake.tasks.{module_name}").INFO.name


def _posture_type() -> str:
    return _type_name("full_posture")


def _standing_task_names() -> tuple[str, ...]:
    """The task names of tasksets/standing.xml (which the generated iCub test reads)."""
    from ocra_drake.taskset import TASKSETS_DIR, read_taskset

    taskset = read_taskset(TASKSETS_DIR / "standing.xml", check_values=False)
    return tuple(spec.name for spec in taskset)


#: Names a client module must not take: it would shadow them in its folder.
_RESERVED_MODULES = {"conftest", "ocra_drake", "pydrake", "numpy", "pytest", "lxml", "yaml"}
_TASK_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*\Z")


def _camel(name: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in name.split("_") if part)


@dataclass(frozen=True)
class ClientSpec:
    """What to generate (checked when made).

    Attributes:
        name: Module name of the client (a Python identifier, not a keyword, not
            starting with ``test``, not the name of an importable module).
        task: Name of the task it drives (``reference_<task>``); None for
            ``NAME`` in CamelCase.
        kind: "vector", "orientation" or "pose".
        size: N, the size of a vector's value (and rate); None for 3. Only for
            vectors.
        period: Update period of the client, s, > 0.
        robot: Robot of the generated test: "arm" or "icub".
    """

    name: str
    task: str | None = None
    kind: str = "vector"
    size: int | None = None
    period: float = DEFAULT_PERIOD
    robot: str = "arm"

    def __post_init__(self):
        name = self.name
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
            raise InvalidInputError(
                f"client name {name!r} is not a Python identifier (letters, digits and _, "
                "not starting with a digit, not a keyword): it names the module NAME.py"
            )
        if name.lower().startswith("test"):
            raise InvalidInputError(
                f"client name {name!r} starts with 'test': pytest would collect {name}.py "
                "as a test module; choose another name"
            )
        if name in _RESERVED_MODULES or name in sys.stdlib_module_names:
            raise InvalidInputError(
                f"client name {name!r} is the name of a module that {name}.py would shadow "
                "in its folder; choose another name"
            )
        task = (_camel(name) or "ClientTask") if self.task is None else self.task
        if not isinstance(task, str) or not _TASK_NAME.match(task):
            raise InvalidInputError(
                f"task name {task!r}: expected letters, digits, '_', '.' or '-', not "
                "starting with a digit"
            )
        object.__setattr__(self, "task", task)
        if self.kind not in KINDS:
            raise InvalidInputError(f"kind={self.kind!r}: valid kinds are {KINDS}")
        if self.robot not in ROBOTS:
            raise InvalidInputError(f"robot={self.robot!r}: valid robots are {ROBOTS}")
        if self.kind == "vector":
            size = 3 if self.size is None else self.size
            joints = _ROBOT_JOINTS[self.robot]
            if isinstance(size, bool) or not isinstance(size, int) or size < 1:
                raise InvalidInputError(f"size={self.size!r}: expected an integer >= 1")
            if size != 3 and size > joints:
                raise InvalidInputError(
                    f"size={size!r}: the generated test puts a vector of N != 3 on N joints "
                    f"of the {self.robot} ({joints} actuated joints); give N <= {joints}, or "
                    "3 (a Cartesian position)"
                )
            object.__setattr__(self, "size", size)
        elif self.size is not None:
            raise InvalidInputError(
                f"size={self.size!r}: only vector clients take a size (an {self.kind} has "
                f"{KIND_SIZES[self.kind][0]} values and {KIND_SIZES[self.kind][1]} rates)"
            )
        period = self.period
        if isinstance(period, bool) or not isinstance(period, (int, float)):
            raise InvalidInputError(f"period={period!r}: expected a number of seconds > 0")
        if not (math.isfinite(period) and 0 < period <= 10.0):
            raise InvalidInputError(f"period={period!r}: expected seconds in (0, 10]")
        object.__setattr__(self, "period", float(period))
        standing = _standing_task_names() if self.robot == "icub" else ()
        if task in standing:
            raise InvalidInputError(
                f"task name {task!r} is already a task of tasksets/standing.xml, which the "
                f"iCub test reads too; choose another (not one of {standing})"
            )

    @property
    def class_name(self) -> str:
        """The client class: ``NAME`` in CamelCase, ending in ``Client``."""
        camel = _camel(self.name)
        return camel if camel.endswith("Client") else f"{camel}Client"

    @property
    def value_size(self) -> int:
        return self.size if self.kind == "vector" else KIND_SIZES[self.kind][0]

    @property
    def rate_size(self) -> int:
        return self.size if self.kind == "vector" else KIND_SIZES[self.kind][1]

    @property
    def reference_size(self) -> int:
        return self.value_size + 2 * self.rate_size

    def command(self) -> str:
        """The command line that generates this client (for the files' docstrings)."""
        parts = ["python -m ocra_drake.new_client", self.name, "--task", self.task]
        parts += ["--kind", self.kind]
        if self.kind == "vector":
            parts += ["--size", str(self.size)]
        parts += ["--period", f"{self.period:g}", "--robot", self.robot]
        return " ".join(parts)


@dataclass(frozen=True)
class GeneratedClient:
    """What :func:`write_client` wrote.

    Attributes:
        spec: The checked specification.
        client_path: The client module ``NAME.py``.
        test_path: Its test ``test_NAME.py``.
    """

    spec: ClientSpec
    client_path: Path
    test_path: Path


# ----- the client template ---------------------------------------------------------------------
_LAYOUTS = {
    "vector": (
        "[x ($value_size); ẋ ($rate_size); ẍ ($rate_size)] in the task's units (e.g. m, m/s, "
        "m/s² for a position; rad, rad/s, rad/s² for joints)"
    ),
    "orientation": (
        "[q (w, x, y, z) (4); ω (3) rad/s; ω̇ (3) rad/s²]: the desired orientation in the "
        "world, its angular velocity and acceleration in world axes"
    ),
    "pose": (
        "[p (3) m; q (w, x, y, z) (4); v (3) m/s; ω (3) rad/s; a (3) m/s²; ω̇ (3) rad/s²]: "
        "position and orientation in the world, rates in world axes"
    ),
}

_EXAMPLES = {
    "vector": """\
        # For instance, a 2 cm sine of 0.5 Hz on the first coordinate:
        #     w, e = 2.0 * np.pi * 0.5, np.eye(self.rate_size)[0]
        #     value = self.initial_value + 0.02 * np.sin(w * t) * e
        #     rate = 0.02 * w * np.cos(w * t) * e
        #     acceleration = -0.02 * w * w * np.sin(w * t) * e""",
    "orientation": """\
        # For instance, a turn about the world z axis at 0.2 rad/s:
        #     from ocra_drake.trajectories.spaces import quat_multiply
        #     turn = np.array([np.cos(0.1 * t), 0.0, 0.0, np.sin(0.1 * t)])
        #     value = quat_multiply(turn, self.initial_value)
        #     rate = np.array([0.0, 0.0, 0.2])""",
    "pose": """\
        # For instance, the position rising at 1 cm/s, the orientation held:
        #     value = self.initial_value.copy()
        #     value[2] += 0.01 * t
        #     rate = np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0])""",
}

_CLIENT_TEMPLATE = '''\
"""$class_name: a client system of the task ``$task`` ($kind reference).

Generated by::

$command_block

Write its behaviour in :meth:`$class_name.behavior`; the ports (``error`` in;
``reference``, ``weight``, ``active`` out), the state, the periodic update and
the checks are :class:`~ocra_drake.clients.base.TaskClient`'s. In a Diagram::

    client = builder.AddSystem($class_name(initial_value=value_at_start))
    builder.Connect(client.reference_output, wbc.GetInputPort("reference_$task"))
    builder.Connect(wbc.GetOutputPort("error_$task"), client.error_input)  # optional

``test_$name.py`` does this.

$layout
"""

from __future__ import annotations

import numpy as np

from ocra_drake.clients.base import Command, TaskClient


class $class_name(TaskClient):
    """Sends the task ``$task`` its $kind reference every ``period`` s."""

    kind = "$kind"$size_line
    default_period = $period
    #: Size of the client's memory, kept from one update to the next (a phase, a
    #: waypoint index...): raise it when the behaviour needs one.
    memory_size = 0

    def behavior(self, t: float, error: np.ndarray | None, last: Command) -> Command:
        """What to send from time ``t`` (s) until the next update, every ``period`` s.

        ``error`` is the task's error (None when not wired); ``last`` what was sent
        until now and the memory. Keep state in ``memory``, not in attributes.
        """
        # >>>>> WRITE THE BEHAVIOUR HERE >>>>>
        # As generated, the client holds its initial value at rest, with the initial
        # weight, the task active.
$example
        # To react to the task, read ``error`` (None when not wired), e.g. deactivate
        # the task once its error is small (norm below 1e-3, in the task's units):
        #     active = error is None or np.linalg.norm(error) >= 1e-3
        value = self.initial_value
        rate = np.zeros(self.rate_size)
        acceleration = np.zeros(self.rate_size)
        return Command(
            value, rate, acceleration, self.initial_weight, self.initial_active, last.memory
        )
        # <<<<< END OF THE BEHAVIOUR <<<<<
'''


# ----- the test template -----------------------------------------------------------------------
#: Per robot: its module, (add simulation, start positions, control plant) functions, what
#: the simulated robot is, and what the test's docstring says of it.
_ROBOTS = {
    "arm": (
        "arm",
        ("add_arm_simulation", "arm_home_positions", "make_arm_control_plant"),
        "arm (base welded)",
        "the 6-DoF arm of models/arm/ (base welded to the world)",
    ),
    "icub": (
        "icub",
        ("add_icub_simulation", "icub_standing_positions", "make_icub_control_plant"),
        "iCub on the ground",
        "iCub standing on the ground (tasksets/standing.xml: posture, CoM, torso, feet)",
    ),
}

_MAKE_ROBOT = '''def make_robot(builder):
    """The simulated $what in ``builder``, its control plant, and its start q."""
    sim = $add(builder, time_step=1e-3)
    control_plant = $make()
    return sim.plant, sim.model_instance, control_plant, $start(control_plant)'''


def _robot_code(robot: str) -> tuple[str, str, str]:
    """(the import line, make_robot's code, the robot's description) of a generated test."""
    module, (add, start, make), what, doc = _ROBOTS[robot]
    names = ", ".join(sorted((add, start, make)))
    line = f"from ocra_drake.robots.{module} import {names}"
    if len(line) > 100:
        line = (
            f"from ocra_drake.robots.{module} import (\n"
            + "".join(f"    {n},\n" for n in sorted((add, start, make)))
            + ")"
        )
    code = string.Template(_MAKE_ROBOT).substitute(what=what, add=add, make=make, start=start)
    return line, code, doc


def _taskset_xml(spec: ClientSpec) -> str:
    frame = _ROBOT_FRAMES[spec.robot]
    params = '<params kp="20.0" weight="1.0"/>'
    if spec.kind == "vector" and spec.size == 3:
        task = (
            f'<task name="{spec.task}" type="{_type_name("cartesian")}">\n'
            f"  <segment>{frame}</segment>\n  {params}\n</task>"
        )
    elif spec.kind == "vector":
        indexes = " ".join(str(i) for i in range(spec.size))
        task = (
            f'<task name="{spec.task}" type="{_type_name("partial_posture")}">\n'
            f"  <jointIndexes>{indexes}</jointIndexes>\n  {params}\n</task>"
        )
    else:
        kind = _type_name("orientation" if spec.kind == "orientation" else "pose")
        task = (
            f'<task name="{spec.task}" type="{kind}">\n'
            f"  <segment>{frame}</segment>\n  {params}\n</task>"
        )
    if spec.robot == "arm":
        posture = "HoldPosture" if spec.task != "HoldPosture" else "HoldPosture2"
        task += (
            f'\n<task name="{posture}" type="{_posture_type()}">\n'
            '  <params kp="10.0" weight="0.001"/>\n</task>'
        )
    return f"<taskSet>\n{task}\n</taskSet>\n"


_TEST_TEMPLATE = '''\
"""Tests of the client ``$name`` ($class_name), generated by ocra_drake.new_client.

Generated by::

$command_block

Run with ``python -m pytest test_$name.py``.

$diagram_doc
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import calc_robot_state
$robot_import
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import $taskset_imports

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the client module beside this file
from $name import $class_name

TASK = "$task"
#: The task set of the test, read after BASE_TASKSETS; the task TASK must be in it.
TASKSET_XML = """\\
$taskset_xml"""
BASE_TASKSETS = $base_tasksets
#: The controller's QP solver.
SOLVER = "$solver"
#: Simulated time, s.
DURATION = 0.05


$robot_code


def start_value(wbc, q0: np.ndarray) -> np.ndarray:
    """The task's value with the robot at rest at q0: the client's initial value."""
    term = wbc.tasks[TASK].term
    x = np.concatenate([q0, np.zeros(wbc.model.nv)])
    state = calc_robot_state(wbc.model, term.requirements, x)
    return term.hold_value(term.kinematics(state))


def build(tmp_path):
    """The Diagram; returns (diagram, plant, instance, controller, client, q0)."""
    builder = DiagramBuilder()
    plant, instance, control_plant, q0 = make_robot(builder)
    path = tmp_path / "test_$name.xml"
    path.write_text(TASKSET_XML)
    frames, joints = robot_names(control_plant)
    taskset = read_taskset(*BASE_TASKSETS, path, frames=frames, joints=joints)
    wbc = builder.AddSystem(
        WholeBodyController(plant=control_plant, taskset=taskset, solver=SOLVER)
    )
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))
    task = wbc.tasks[TASK]
    client = builder.AddSystem(
        $class_name(initial_value=start_value(wbc, q0), weight_size=task.num_rows)
    )
    builder.Connect(client.reference_output, wbc.GetInputPort(f"reference_{TASK}"))
    builder.Connect(wbc.GetOutputPort(f"error_{TASK}"), client.error_input)
    for port in ("weight", "active"):  # wired when the controller exports the task's ports
        if wbc.HasInputPort(f"{port}_{TASK}"):
            builder.Connect(client.GetOutputPort(port), wbc.GetInputPort(f"{port}_{TASK}"))
    return builder.Build(), plant, instance, wbc, client, q0


def test_the_client_drives_the_task_and_the_controller_ticks(tmp_path):
    diagram, plant, instance, wbc, client, q0 = build(tmp_path)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), instance, q0)
    simulator.AdvanceTo(DURATION)

    task = wbc.tasks[TASK]
    sent = client.reference_output.Eval(client.GetMyContextFromRoot(root))
    received = task.reference_input.Eval(task.GetMyContextFromRoot(root))
    assert task.reference_input.HasValue(task.GetMyContextFromRoot(root))  # wired
    assert sent.shape == (task.reference_size,)
    np.testing.assert_array_equal(received, sent)
    # The reference is the client's last command, from its periodic updates.
    client_context = client.GetMyContextFromRoot(root)
    last = client.last_command(client_context)
    np.testing.assert_array_equal(sent, np.concatenate(last[:3]))
    assert client.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == client.period
    assert client.updates(client_context) >= 1 + int((DURATION - 1e-9) / client.period)

    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(root))
    assert status.ticks >= round(DURATION / 1e-3)
    assert status.success and status.total_failures == 0
    error = wbc.GetOutputPort(f"error_{TASK}").Eval(wbc.GetMyContextFromRoot(root))
    assert np.all(np.isfinite(error))


def test_weight_and_active_drive_the_task_ports(tmp_path):
    """The client's weight and active outputs wired to the task's input ports of those
    names, in a Diagram with a copy of the task system (WholeBodyController keeps its
    tasks inside; the copy has the same configuration and robot model)."""
    _, _, _, wbc, _, q0 = build(tmp_path)
    task = wbc.tasks[TASK]
    builder = DiagramBuilder()
    copy = builder.AddSystem(type(task)(model=wbc.model, config=task.config))
    client = builder.AddSystem(
        $class_name(
            initial_value=start_value(wbc, q0),
            weight=0.25,
            weight_size=task.num_rows,
            active=False,
        )
    )
    builder.Connect(client.weight_output, copy.GetInputPort("weight"))
    builder.Connect(client.active_output, copy.GetInputPort("active"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    copy_context = copy.GetMyContextFromRoot(context)
    # What reached the task's ports (the task may ramp its parameters toward them).
    weight = copy.GetInputPort("weight").Eval(copy_context)
    np.testing.assert_array_equal(weight, np.full(task.num_rows, 0.25))
    np.testing.assert_array_equal(copy.GetInputPort("active").Eval(copy_context), [0.0])


def test_bad_values_are_refused(tmp_path):
    _, _, _, wbc, _, q0 = build(tmp_path)
    value = start_value(wbc, q0)
    with pytest.raises(InvalidInputError, match="initial_value"):
        $class_name(initial_value=np.append(value, 0.0))
    with pytest.raises(InvalidInputError, match="period"):
        $class_name(initial_value=value, period=0.0)
    with pytest.raises(InvalidInputError, match="weight"):
        $class_name(initial_value=value, weight=-1.0)
'''


def render_client(spec: ClientSpec) -> str:
    """The text of the client module ``NAME.py``."""
    fields = _fields(spec)
    layout = string.Template(_LAYOUTS[spec.kind]).substitute(fields)
    fields["layout"] = textwrap.fill(
        f"Reference layout ({spec.kind}, {spec.reference_size} values): {layout}.", width=88
    )
    fields["example"] = _EXAMPLES[spec.kind]
    fields["size_line"] = f"\n    size = {spec.size}" if spec.kind == "vector" else ""
    return string.Template(_CLIENT_TEMPLATE).substitute(fields)


def render_test(spec: ClientSpec) -> str:
    """The text of the test module ``test_NAME.py``."""
    fields = _fields(spec)
    robot_import, robot_code, robot_doc = _robot_code(spec.robot)
    fields.update(
        robot_import=robot_import,
        robot_code=robot_code,
        robot_doc=robot_doc,
        taskset_xml=_taskset_xml(spec),
        base_tasksets='(TASKSETS_DIR / "standing.xml",)' if spec.robot == "icub" else "()",
        diagram_doc=textwrap.fill(
            f"The Diagram: {robot_doc}, simulated in Drake (discrete plant, 1 ms); a "
            "WholeBodyController on its control plant with the task set TASKSET_XML"
            f"{' (after tasksets/standing.xml)' if spec.robot == 'icub' else ''}, whose task "
            f"``{spec.task}`` takes the client's reference; the controller's "
            f"``error_{spec.task}`` output wired back to the client's ``error`` input. For "
            "your own task set, edit TASKSET_XML (and BASE_TASKSETS).",
            width=88,
        ),
        taskset_imports=(
            "TASKSETS_DIR, read_taskset, robot_names"
            if spec.robot == "icub"
            else "read_taskset, robot_names"
        ),
        # DAQP on the contact-free arm (OSQP prints a notice at every tick of a problem
        # without active constraints); the library's default on iCub.
        solver="daqp" if spec.robot == "arm" else "osqp",
    )
    return string.Template(_TEST_TEMPLATE).substitute(fields)


def _command_block(command: str, width: int = 88) -> str:
    """The command as an indented literal block, broken only before its options."""
    head, *options = command.split(" --")
    lines = ["    " + head]
    for option in options:
        if len(lines[-1]) + 3 + len(option) > width:
            lines.append("        --" + option)
        else:
            lines[-1] += " --" + option
    return "\n".join(lines)


def _fields(spec: ClientSpec) -> dict:
    return {
        "name": spec.name,
        "class_name": spec.class_name,
        "task": spec.task,
        "kind": spec.kind,
        "value_size": spec.value_size,
        "rate_size": spec.rate_size,
        "reference_size": spec.reference_size,
        "period": repr(spec.period),
        "command": spec.command(),
        "command_block": _command_block(spec.command()),
    }


def _check_not_shadowing(name: str, directory: Path) -> None:
    """Refuses a module name that an installed module has (NAME.py would shadow it)."""
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return
    if found is None or found.origin is None:
        return
    origin = Path(found.origin).resolve()
    if origin == (directory / f"{name}.py").resolve():
        return  # our own file (regenerating it with --force)
    raise InvalidInputError(
        f"client name {name!r} is the name of an importable module ({str(origin)!r}) that "
        f"{name}.py would shadow; choose another name"
    )


def write_client(
    name: str,
    *,
    task: str | None = None,
    kind: str = "vector",
    size: int | None = None,
    period: float = DEFAULT_PERIOD,
    robot: str = "arm",
    directory: str | os.PathLike = ".",
    force: bool = False,
) -> GeneratedClient:
    """Writes the client module ``NAME.py`` and its test ``test_NAME.py`` into ``directory``.

    Args:
        name, task, kind, size, period, robot: As the fields of :class:`ClientSpec`.
        directory: Where to write (created if missing).
        force: Overwrite existing files.

    Returns:
        The specification and the two paths.

    Raises:
        InvalidInputError: For a bad specification (see :class:`ClientSpec`), or
            when a file exists and ``force`` is False (nothing is written then).
    """
    spec = ClientSpec(name=name, task=task, kind=kind, size=size, period=period, robot=robot)
    folder = Path(os.fspath(directory))
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"directory={str(folder)!r} exists and is not a folder")
    _check_not_shadowing(spec.name, folder)
    client_path = folder / f"{spec.name}.py"
    test_path = folder / f"test_{spec.name}.py"
    existing = [str(p) for p in (client_path, test_path) if p.exists()]
    if existing and not force:
        raise InvalidInputError(
            f"{' and '.join(repr(p) for p in existing)} already exist"
            f"{'s' if len(existing) == 1 else ''}; pass --force (force=True) to overwrite"
        )
    client_text, test_text = render_client(spec), render_test(spec)
    folder.mkdir(parents=True, exist_ok=True)
    client_path.write_text(client_text, encoding="utf-8")
    test_path.write_text(test_text, encoding="utf-8")
    return GeneratedClient(spec=spec, client_path=client_path, test_path=test_path)


def main(argv=None) -> int:
    """The command line (see the module docstring); returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.new_client",
        description="Writes a ready-to-edit client system NAME.py and its test test_NAME.py.",
    )
    parser.add_argument("name", metavar="NAME", help="module name of the client (an identifier)")
    parser.add_argument("--task", help="the task it drives (default: NAME in CamelCase)")
    parser.add_argument("--kind", choices=KINDS, default="vector", help="reference kind")
    parser.add_argument("--size", type=int, help="N, size of a vector's value (default 3)")
    parser.add_argument(
        "--period", type=float, default=DEFAULT_PERIOD, help="update period, s (default 0.01)"
    )
    parser.add_argument(
        "--robot", choices=ROBOTS, default="arm", help="robot of the generated test"
    )
    parser.add_argument("--dir", default=".", help="output folder (default: the current one)")
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    args = parser.parse_args(argv)
    try:
        written = write_client(
            args.name,
            task=args.task,
            kind=args.kind,
            size=args.size,
            period=args.period,
            robot=args.robot,
            directory=args.dir,
            force=args.force,
        )
    except OcraDrakeError as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
        return 2
    spec = written.spec
    print(
        f"wrote {written.client_path} ({spec.class_name}: {spec.kind} reference of "
        f"{spec.reference_size} values for task {spec.task!r}, every {spec.period:g} s) and "
        f"{written.test_path}\nnext: write {spec.class_name}.behavior() in "
        f"{written.client_path}, then run: python -m pytest {written.test_path}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

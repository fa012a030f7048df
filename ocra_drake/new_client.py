"""Scaffolds a new client: a ready-to-edit client system and its test (OCRA's client generator).

OCRA's ``icub-client-generator NAME`` (seed §4.1.5) wrote the minimum code of
a new controller client, leaving its author only the control logic to
write. Here a client is a Drake ``LeafSystem`` that feeds a task's
``reference`` input port (as :mod:`ocra_drake.trajectories` do), and::

    python -m ocra_drake.new_client NAME [--task TASK] [--kind vector|orientation|pose]
        [--size N] [--period 0.01] [--robot arm|icub] [--dir DIR] [--force]

writes two files into DIR (default: the current folder):

- ``NAME.py``: the client class (``NAME`` in CamelCase + ``Client``), with a
  ``reference`` output in the task's layout [value; rate; acceleration]
  (3·N values for a vector of N; 4 + 3 + 3 for an orientation, value a
  (w, x, y, z) quaternion; 7 + 6 + 6 for a pose), ``weight`` and ``active``
  outputs for the task's input ports of those names, an optional ``error``
  input for the controller's ``error_<TASK>`` output, a periodic update
  every ``period`` seconds that keeps everything in discrete state, and
  one marked method, ``behavior``, to write (the generated one holds its
  initial value);
- ``test_NAME.py``: a pytest module that builds a Diagram with the client
  wired to a :class:`~ocra_drake.server.WholeBodyController` on the arm of
  :mod:`ocra_drake.robots.arm` (or iCub, standing), runs a Simulator for
  50 ms and checks that the client's reference reaches the task, that its
  weight and active outputs drive a task's ports, and that the controller
  ticks. It passes as generated. Its task set (``TASKSET_XML``) puts the
  task ``TASK`` on the arm's ``tool`` frame (iCub: ``l_hand``): a
  ``Cartesian`` task for a vector of 3, a ``PartialPosture`` of the first N
  joints for another N, an ``Orientation`` or a ``Pose`` task.

Exit status: 0 when both files were written, 2 on bad input (a name that is
not a Python identifier or would shadow a module, existing files without
``--force``, a bad size or period) with the reason on stderr; nothing is
written then.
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

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError

KINDS = ("vector", "orientation", "pose")
ROBOTS = ("arm", "icub")
DEFAULT_PERIOD = 0.01

#: (value size, rate size) of the fixed-size kinds.
_KIND_SIZES = {"orientation": (4, 3), "pose": (7, 6)}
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
                f"{_KIND_SIZES[self.kind][0]} values and {_KIND_SIZES[self.kind][1]} rates)"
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
        return self.size if self.kind == "vector" else _KIND_SIZES[self.kind][0]

    @property
    def rate_size(self) -> int:
        return self.size if self.kind == "vector" else _KIND_SIZES[self.kind][1]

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

_INITIAL_DOC = {
    "vector": "($value_size,), in the task's units",
    "orientation": "a (w, x, y, z) quaternion (4,), normalized here",
    "pose": "[p (3) m; q (w, x, y, z) (4)], q normalized here",
}

_EXAMPLES = {
    "vector": """\
        # For instance, a 2 cm sine of 0.5 Hz on the first coordinate:
        #     w, e = 2.0 * np.pi * 0.5, np.eye(RATE_SIZE)[0]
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

_VALUE_HELPERS = {
    "vector": '''

def _value(owner: str, what: str, values) -> np.ndarray:
    """A reference value: VALUE_SIZE finite floats."""
    return _vector(owner, what, values, VALUE_SIZE)
''',
    "orientation": '''

#: Where the (w, x, y, z) quaternion starts in the value.
QUATERNION_START = 0


def _value(owner: str, what: str, values) -> np.ndarray:
    """A reference value: VALUE_SIZE finite floats, its quaternion normalized."""
    value = _vector(owner, what, values, VALUE_SIZE)
    quaternion = value[QUATERNION_START : QUATERNION_START + 4]
    norm = float(np.linalg.norm(quaternion))
    if not norm > 1e-9:
        raise InvalidInputError(f"{owner}: {what}={values!r}: the quaternion has zero norm")
    value[QUATERNION_START : QUATERNION_START + 4] = quaternion / norm
    return value
''',
}
_VALUE_HELPERS["pose"] = _VALUE_HELPERS["orientation"].replace(
    "QUATERNION_START = 0", "QUATERNION_START = 3"
)

_CLIENT_TEMPLATE = '''\
"""$class_name: a client system of the task ``$task`` ($kind reference).

Generated by::

$command_block

A client, in OCRA's words, is a program that sends a task its desired
state; here it is a Drake ``LeafSystem`` whose ``reference`` output feeds
the task's reference input. Write its behaviour in
:meth:`$class_name.behavior` (the marked place); the rest is ready as it is.

Use it in a Diagram with a :class:`~ocra_drake.server.WholeBodyController`::

    client = builder.AddSystem($class_name(initial_value=value_at_start))
    builder.Connect(client.reference_output, wbc.GetInputPort("reference_$task"))
    builder.Connect(wbc.GetOutputPort("error_$task"), client.error_input)  # optional

``client.weight_output`` and ``client.active_output`` drive the task's own
``weight`` and ``active`` input ports wherever the Diagram reaches them (a
task system added to the same builder, or a controller that exports them).
``test_$name.py`` does all of this.

$layout
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from ocra_drake.exceptions import InvalidInputError

#: Sizes of the reference's value and of its rate (and of its acceleration).
VALUE_SIZE = $value_size
RATE_SIZE = $rate_size
#: Size of the ``reference`` output: [value; rate; acceleration].
REFERENCE_SIZE = VALUE_SIZE + 2 * RATE_SIZE
#: Default update period, s.
DEFAULT_PERIOD = $period
#: Size of the client's own memory, kept in its discrete state from one update to
#: the next (a phase, a waypoint index...): raise it when the behaviour needs one.
MEMORY_SIZE = 0


class Command(NamedTuple):
    """What the client sends (and remembers) until its next update.

    Attributes:
        value: The reference value (VALUE_SIZE,).
        rate: Its rate (RATE_SIZE,).
        acceleration: Its acceleration (RATE_SIZE,).
        weight: The task weight: a scalar or one per task row, ≥ 0.
        active: Whether the task is active.
        memory: The client's memory (MEMORY_SIZE,).
    """

    value: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    weight: np.ndarray
    active: bool
    memory: np.ndarray


class $class_name(LeafSystem):
    """Sends the task ``$task`` its $kind reference every ``period`` s.

    .. pydrake_system::

        name: $class_name
        input_ports:
        - error (optional)
        output_ports:
        - reference
        - weight
        - active

    - ``error``: the task's error ε (the controller's ``error_$task``), one
      value per task row; unconnected, :meth:`behavior` gets None.
    - ``reference``: [value; rate; acceleration], REFERENCE_SIZE values.
    - ``weight``: the task weight, one per task row (``weight_size``), ≥ 0.
    - ``active``: 1 (task on) or 0 (task off).

    Everything the client holds is discrete state: the last :class:`Command`
    (what the outputs send) and the number of updates done. The periodic
    update (the first at t = 0) replaces it with what :meth:`behavior`
    returns. The outputs do not depend on the ``error`` input directly, so
    wiring the controller's error back makes no algebraic loop.

    Args:
        initial_value: The reference value at the start, e.g. the task's value
            then, so that nothing jumps: $initial_doc.
        period: Update period, s, > 0.
        weight: The task weight at the start: a scalar (every row) or
            ``weight_size`` values, ≥ 0.
        weight_size: Rows of the task (of its weight and error); RATE_SIZE by
            default (a task on fewer axes has fewer rows).
        active: Whether the task is active at the start.

    Raises:
        InvalidInputError: For a value of the wrong size, NaN or infinite, or out
            of range (here, and in what :meth:`behavior` returns).
    """

    def __init__(
        self,
        *,
        initial_value,
        period: float = DEFAULT_PERIOD,
        weight=1.0,
        weight_size: int = RATE_SIZE,
        active: bool = True,
    ):
        super().__init__()
        owner = type(self).__name__
        if isinstance(weight_size, bool) or not isinstance(weight_size, int) or weight_size < 1:
            raise InvalidInputError(f"{owner}: weight_size={weight_size!r}: expected an int >= 1")
        if isinstance(period, bool) or not isinstance(period, (int, float)):
            raise InvalidInputError(f"{owner}: period={period!r}: expected seconds > 0")
        if not (math.isfinite(period) and period > 0):
            raise InvalidInputError(f"{owner}: period={period!r}: expected seconds > 0")
        self.period = float(period)
        self.weight_size = weight_size
        self.initial_value = _value(owner, "initial_value", initial_value)
        self.initial_weight = _weights(owner, "weight", weight, weight_size)
        self.initial_active = bool(active)
        self.initial_memory = np.zeros(MEMORY_SIZE)
        # Discrete state: [value; rate; acceleration; weight; active; memory; updates].
        R, W = REFERENCE_SIZE, weight_size
        self._reference = slice(0, R)
        self._weight = slice(R, R + W)
        self._active = R + W
        self._memory = slice(R + W + 1, R + W + 1 + MEMORY_SIZE)
        self._updates = R + W + 1 + MEMORY_SIZE
        start = Command(
            self.initial_value,
            np.zeros(RATE_SIZE),
            np.zeros(RATE_SIZE),
            self.initial_weight,
            self.initial_active,
            self.initial_memory,
        )
        self._state_index = self.DeclareDiscreteState(np.append(self._pack(start, "start"), 0.0))
        held = {self.discrete_state_ticket(self._state_index)}
        self.error_input = self.DeclareVectorInputPort("error", weight_size)
        self.reference_output = self.DeclareVectorOutputPort(
            "reference", REFERENCE_SIZE, self._calc_reference, prerequisites_of_calc=held
        )
        self.weight_output = self.DeclareVectorOutputPort(
            "weight", weight_size, self._calc_weight, prerequisites_of_calc=held
        )
        self.active_output = self.DeclareVectorOutputPort(
            "active", 1, self._calc_active, prerequisites_of_calc=held
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

    # ===== THE BEHAVIOUR: write the client here =================================================
    def behavior(self, t: float, error: np.ndarray | None, last: Command) -> Command:
        """What to send from time ``t`` until the next update.

        Called every ``period`` s, first at t = 0. Keep what it needs from one
        call to the next in ``memory`` (raise MEMORY_SIZE), not in attributes or
        globals, so that Contexts stay independent and a simulation can be
        replayed.

        Args:
            t: The simulation time, s.
            error: The task's error ε (``weight_size``,) at the controller's last
                output, or None when the ``error`` input is not connected.
            last: What was sent until now, and the memory (copies).

        Returns:
            The new command (``last._replace(...)`` keeps what does not change).
        """
        # >>>>> WRITE THE BEHAVIOUR HERE >>>>>
        # As generated, the client holds its initial value at rest, with the initial
        # weight, the task active.
$example
        # To react to the task, read ``error`` (None when not wired), e.g. deactivate
        # the task once its error is small (norm below 1e-3, in the task's units):
        #     active = error is None or np.linalg.norm(error) >= 1e-3
        value = self.initial_value
        rate = np.zeros(RATE_SIZE)
        acceleration = np.zeros(RATE_SIZE)
        return Command(
            value, rate, acceleration, self.initial_weight, self.initial_active, last.memory
        )
        # <<<<< END OF THE BEHAVIOUR <<<<<

    # ----- the machinery (no need to edit) -----------------------------------------------------
    def last_command(self, context) -> Command:
        """The command being sent in ``context`` (copies)."""
        x = context.get_discrete_state(self._state_index).get_value()
        reference = x[self._reference]
        return Command(
            reference[:VALUE_SIZE].copy(),
            reference[VALUE_SIZE : VALUE_SIZE + RATE_SIZE].copy(),
            reference[VALUE_SIZE + RATE_SIZE :].copy(),
            x[self._weight].copy(),
            bool(x[self._active] > 0.5),
            x[self._memory].copy(),
        )

    def updates(self, context) -> int:
        """How many periodic updates the client has done in ``context``."""
        return int(context.get_discrete_state(self._state_index).get_value()[self._updates])

    def _update(self, context, discrete_state) -> EventStatus:
        error = None
        if self.error_input.HasValue(context):
            error = np.array(self.error_input.Eval(context))
        t = context.get_time()
        command = self.behavior(t, error, self.last_command(context))
        x = self._pack(command, f"{type(self).__name__}.behavior() at t={t!r} s")
        state = discrete_state.get_mutable_vector(self._state_index)
        state.SetFromVector(np.append(x, self.updates(context) + 1))
        return EventStatus.Succeeded()

    def _pack(self, command, owner: str) -> np.ndarray:
        """The state vector of a command (without the update count), checked."""
        if not isinstance(command, Command):
            raise InvalidInputError(f"{owner}: returned {command!r}; expected a Command")
        return np.concatenate(
            [
                _value(owner, "value", command.value),
                _vector(owner, "rate", command.rate, RATE_SIZE),
                _vector(owner, "acceleration", command.acceleration, RATE_SIZE),
                _weights(owner, "weight", command.weight, self.weight_size),
                [1.0 if command.active else 0.0],
                _vector(owner, "memory", command.memory, MEMORY_SIZE),
            ]
        )

    def _calc_reference(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._reference])

    def _calc_weight(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._weight])

    def _calc_active(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector([x[self._active]])


def _vector(owner: str, what: str, values, size: int) -> np.ndarray:
    """``values`` as ``size`` finite floats, or InvalidInputError naming ``what``."""
    try:
        array = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {what}={values!r}: expected {size} numbers") from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{owner}: {what}={values!r}: expected {size} finite values")
    return array
$value_helper

def _weights(owner: str, what: str, weight, size: int) -> np.ndarray:
    """A scalar or ``size`` weights ≥ 0, as ``size`` floats."""
    try:
        array = np.array(weight, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {what}={weight!r}: expected numbers >= 0") from None
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise InvalidInputError(
            f"{owner}: {what}={weight!r}: expected a scalar or {size} finite values >= 0"
        )
    return array
'''


# ----- the test template -----------------------------------------------------------------------
_ROBOT_CODE = {
    "arm": (
        "from ocra_drake.robots.arm import add_arm_simulation, arm_home_positions, "
        "make_arm_control_plant",
        '''def make_robot(builder):
    """The simulated arm (base welded) in ``builder``, its control plant, and its start q."""
    sim = add_arm_simulation(builder, time_step=1e-3)
    control_plant = make_arm_control_plant()
    return sim.plant, sim.model_instance, control_plant, arm_home_positions(control_plant)''',
        "the 6-DoF arm of models/arm/ (base welded to the world)",
    ),
    "icub": (
        "from ocra_drake.robots.icub import (\n    add_icub_simulation,\n"
        "    icub_standing_positions,\n    make_icub_control_plant,\n)",
        '''def make_robot(builder):
    """The simulated iCub on the ground in ``builder``, its control plant, and its start q."""
    sim = add_icub_simulation(builder, time_step=1e-3)
    control_plant = make_icub_control_plant()
    return sim.plant, sim.model_instance, control_plant, icub_standing_positions(control_plant)''',
        "iCub standing on the ground (tasksets/standing.xml: posture, CoM, torso, feet)",
    ),
}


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
    fields["initial_doc"] = string.Template(_INITIAL_DOC[spec.kind]).substitute(fields)
    fields["example"] = _EXAMPLES[spec.kind]
    fields["value_helper"] = _VALUE_HELPERS[spec.kind]
    return string.Template(_CLIENT_TEMPLATE).substitute(fields)


def render_test(spec: ClientSpec) -> str:
    """The text of the test module ``test_NAME.py``."""
    fields = _fields(spec)
    robot_import, robot_code, robot_doc = _ROBOT_CODE[spec.robot]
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

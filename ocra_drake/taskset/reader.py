"""Reads task sets in OCRA's XML format into :mod:`ocra_drake.taskset.spec`.

A task-set file is a list of ``<task name="..." type="...">`` elements, either
as several top-level siblings with no root element (as OCRA's own files are
written) or inside one root element of any name (``<taskSet>``, ``<tasks>``).
The reader accepts both; line numbers in messages are those of the file.

What a task may contain (``TYPE``: for these elements, the position task of
a frame's point)::

    <task name="LeftHand" type="TYPE">
        <params kp="40" kd="12.6" weight="0.01" axes="XYZ" hierarchyLevel="0"/>
        <segment>l_hand</segment>
        <offset x="0.05" y="0" z="0"/>            <!-- or text: 0.05 0 0 -->
        <desired x="0.2" y="-0.2" z="0.9"/>       <!-- or text: 0.2 -0.2 0.9 -->
    </task>

* ``type`` (case-insensitive; ``TYPE`` above): a type registered in :mod:`ocra_drake.registry`
  (the README's table lists them), or one of OCRA's legacy names
  (:func:`ocra_drake.registry.legacy_names`; ``TaskSpec.legacy_type`` keeps
  the spelling). A contact-set alias (OCRA's ``ContactSetTaskManager``)
  becomes one contact per ``<offset>``/``<contactOffset>`` child, named
  ``NAME_0``, ``NAME_1``, ..., each with the line of its offset element.
  ``<task>`` elements hold tasks and contacts; ``<constraint>`` elements
  (an ocra_drake extension) configure whole-robot constraints such as the
  torque or joint limits (``name`` optional, default the type name).
* ``<params>``: the attributes the type declares (e.g. ``kp``, ``kd``,
  ``weight`` finite and ≥ 0, ``hierarchyLevel`` an integer ≥ 0, ``axes`` a
  subset of X, Y, Z in any case and order, stored in "XYZ" order; ``mu`` > 0
  and ``margin`` ≥ 0 for contacts). Numbers are ASCII decimal numbers. An
  absent parameter takes the configuration's default (``kd`` absent means
  2·sqrt(kp)). An unknown attribute (here or on any element) or axis letter
  is refused, naming the closest valid name and every valid one
  (``weigth="2" (did you mean 'weight'?)``); OCRA's ``usesYarp`` and the R of
  its ``axes="XYZR"`` are ignored with a warning.
* ``<offset>`` (also spelled ``<contactPoint>`` or ``<contactOffset>``): text
  of 3 numbers (x y z) or 7 numbers (x y z qw qx qy qz: OCRA's lgsm
  Displacement order, quaternion scalar first), or attributes ``x y z``
  (missing → 0) and optionally ``qw qx qy qz`` (missing qw → 1, other missing
  → 0). A non-unit quaternion is normalized with a warning; one whose norm is
  outside [0.5, 2] (a typo or an overflow, which normalized would be another
  frame) is refused.
* ``<desired>``: text or attributes, in the form the type declares
  (:class:`~ocra_drake.registry.DesiredForm`). Positions: ``x y z`` (a
  missing attribute is NaN: that axis is not prescribed). Orientations: text
  ``w x y z`` or attributes ``qw qx qy qz``. Poses: 7 numbers as for
  ``<offset>``, or attributes (missing position → NaN; quaternion NaN when no
  ``q*`` is given). Joint values: text, one value per selected joint; for a
  task on every joint, one per robot joint in the robot's joint order.
* Posture joints: ``<joints><joint name="l_knee" weight="0.1" des="0.5"/>
  </joints>`` (or ``index="3"`` instead of ``name``), or ``<jointIndexes>0 1
  2</jointIndexes>``; an optional ``<weights>`` text gives one weight per
  listed joint (``TaskSpec.joint_weights``; for a FullPosture without a list,
  one per robot joint). ``TaskSpec.joints`` holds the ``<joint>`` attributes
  as written, ``TaskSpec.desired`` only what ``<desired>`` says: a file gives
  a joint's desired value either by ``des=`` or by ``<desired>``, never both.
  For a task on every joint the listed joints only override the task's
  weight/desired for those joints; the others keep the task's ``weight``.

ocra_drake extension: ``<desired relative="true" .../>`` gives an offset from
the task's value at the start of the run instead of an absolute value, e.g.
``<desired relative="true" y="0.02"/>`` on a point task means "move 2 cm
along world y, keep x and z" and is stored as ``Desired([nan, 0.02, nan],
relative=True)``. It applies to positions and joint positions, not to
orientations.

ocra_drake extension: a task may hold one ``<trajectory>``, a client that
feeds the task's reference (its ``reference_<task>`` port) from the task's
value at the start of the run through waypoints; it is stored in
``TaskSpec.trajectory`` (:class:`~ocra_drake.taskset.spec.TrajectorySpec`),
not in the configuration, and
:func:`ocra_drake.trajectories.add_taskset_trajectories` builds and wires
it (``TYPE`` as above)::

    <task name="LeftHand" type="TYPE">
        <segment>l_hand</segment>
        <params kp="60"/>
        <trajectory type="minimumJerk" termination="stop" relative="true">
            <waypoint x="0.04" z="0.03" duration="1.0"/>
            <waypoint x="0.03" y="-0.03" z="0.05" duration="1.0"/>
            <waypoint duration="1.0"/>             <!-- back to the start -->
        </trajectory>
    </task>

* ``type``: ``minimumJerk``, ``linear``, ``timeOptimal`` or
  ``gaussianProcess`` (case does not matter); ``termination``: one of
  :class:`~ocra_drake.trajectories.base.Termination`'s values (``stop``,
  the default, ``stop_and_deactivate``, ``wait``, ``wait_and_deactivate``,
  ``reverse``, ``reverse_and_stop``, ``reverse_and_deactivate``,
  ``back_and_forth``, ``cycle``); the ``*_and_deactivate`` ones also drive
  the task's ``active`` port (1, then 0 at the end).
* It only fits a task with a [value; rate; acceleration] reference: a
  position (CoM, Cartesian), an orientation, a pose or joint positions
  (posture tasks); a contact, a torque or a force task refuses it. A task
  with a ``<trajectory>`` takes no ``<desired>`` (nor a joint's ``des=``):
  the last waypoint is the goal.
* ``<waypoint>``: the value as the type's ``<desired>`` gives it (x y z;
  qw qx qy qz; x y z qw qx qy qz; text with one number per joint), plus
  optionally ``duration`` (s, the time from the previous waypoint, the
  first from the start value) and ``relative``. With ``relative="true"``
  (on the waypoint or, for all, on ``<trajectory>``) the values are offsets
  from the task's value at the start of the run, in world axes, as
  ``<desired relative="true">`` (every waypoint from the start, not from
  the previous one); a relative orientation ``qw qx qy qz`` is a rotation
  applied in world axes to the start orientation. A value a waypoint does
  not give keeps the start value's (absolute) or adds nothing (relative):
  an empty ``<waypoint/>`` is the start value.
* Timing: a ``duration`` on every waypoint (``duration`` on ``<trajectory>``
  is the default of those that give none, and the closing segment of a
  ``cycle``), or limits ``maxVelocity`` and/or ``maxAcceleration`` on
  ``<trajectory>`` (one number, or one per coordinate of the task's rate:
  3 for a position or an orientation, 6 for a pose, m/s then rad/s, one per
  joint), not both. ``timeOptimal`` takes both limits and no duration;
  ``linear`` takes no ``maxAcceleration``.
* Optional: ``startTime`` (s, absolute; default the start of the run, the
  trajectory holds the start value until then), ``throughVelocities``
  (``minimumJerk``, positions and joints), ``path="linear|spline"``
  (``timeOptimal``; spline for positions and joints), ``lengthScale`` (s,
  ``gaussianProcess``). Other attributes and elements are ignored with a
  warning.

ocra_drake extension: settings for the simulation's verdict
(:class:`ocra_drake.sim.SimReport`), top-level elements beside the tasks::

    <tolerance task="LeftHandReach" error="0.05" settleTime="2.0"/>
    <verdict strictContact="true"/>

* ``<tolerance>``: the error (the norm of the task's error vector, in its unit:
  m, rad, N, N·m; in (0, 1e6]) the task may keep after its settle time (s, in
  [0, 86400]; optional, default the simulation's ``settle_time``), instead of
  its type's default; one per task.
* ``<verdict strictContact="true"/>``: a support that loses its contact, even
  briefly, fails the run (by default a short loss the robot recovers from is a
  warning).

Every number has a physical range, refused beyond it with the element's line
and the range (:mod:`ocra_drake.taskset.values`): offsets within ±10 m per
coordinate, world positions within ±100 m, joint values within ±100, durations
and times within a day (86400 s), gains by their unit (kp ≤ 1e8 1/s², kd ≤ 1e5
1/s), weights ≤ 1e6, integers ≤ 1e6, anything else within ±1e9 (quaternion
components only finite: they are normalized). The validator checks offsets and
targets against the robot's own reach.

Limits that keep the work bounded: a file of at most
:data:`~ocra_drake.taskset.document.MAX_FILE_BYTES` (2 MiB, refused before it is
parsed) and a task set of at most
:data:`~ocra_drake.taskset.document.MAX_ENTRIES` (1000) entries over all its
files, a contact set counting one per point (refused at the first entry
beyond, with its line). Reading is linear in the number of entries.

Sizes that depend on the robot (a task on every joint) are checked when the
reader is given the robot's joint names, and again when the trajectory is
built.

After reading, each entry's configuration is made (its type's
``Config.from_spec``), so that every check the controller's build does on
the values runs here too, with the file and line.

Errors raise :class:`~ocra_drake.exceptions.TaskSetError` naming the file,
the line of the offending element, the task and the valid choices. Warnings
are kept in ``TaskSpec.warnings`` as complete messages
``FILE:LINE: warning: task 'NAME': ...`` so that they can be printed as is.

Element and attribute names are case-sensitive, as in OCRA; type names are
not.

This module holds the entry points; the work is done by
:mod:`~ocra_drake.taskset.document` (bytes and XML down to the ``<task>``
elements), :mod:`~ocra_drake.taskset.task_element` (one ``<task>``),
:mod:`~ocra_drake.taskset.values` (numbers, ``<params>``, ``<offset>``,
``<desired>``), :mod:`~ocra_drake.taskset.posture` (posture joints and
weights), :mod:`~ocra_drake.taskset.trajectory_element` (``<trajectory>``),
:mod:`~ocra_drake.taskset.robot_check` (frame and joint names) and
:mod:`~ocra_drake.taskset.task_types` (type lookups in the registry).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Collection, Sequence

from ocra_drake import registry
from ocra_drake.exceptions import InvalidInputError, TaskSetError, TaskSetErrors
from ocra_drake.taskset.document import (
    MAX_ENTRIES,
    MAX_FILE_BYTES,
    _document_elements,
    check_size,
)
from ocra_drake.taskset.robot_check import _Lines, _Robot
from ocra_drake.taskset.shipped import resolve_taskset_path
from ocra_drake.taskset.spec import MAX_DURATION_S, SourceLocation, TaskSet, TaskSpec
from ocra_drake.taskset.task_element import _TaskReader
from ocra_drake.taskset.values import _NUMBER_RE

__all__ = [
    "parse_taskset_string",
    "read_taskset",
    "robot_names",
    "validate_taskset",
]


def read_taskset(
    *paths: str | os.PathLike,
    frames: Collection[str] | None = None,
    joints: Sequence[str] | None = None,
    check_values: bool = True,
) -> TaskSet:
    """Reads one or more task-set files into one :class:`TaskSet`.

    Args:
        *paths: Task-set files, read in order; their tasks follow each other
            in that order and task names must be unique across all of them. A
            relative ``NAME.xml`` or ``tasksets/NAME.xml`` that does not exist is
            the shipped task set of that name (:func:`resolve_taskset_path`).
            ``.yaml`` / ``.yml`` files are YAML task sets
            (:func:`ocra_drake.config_yaml.load_taskset`; all files of one call in
            one format).
        frames: Valid frame names for ``<segment>``, or None to skip the check.
        joints: The robot's actuated joint names in OCRA's joint order (OCRA's
            joint index i is ``joints[i]``), or None to skip the checks.
        check_values: Make each entry's configuration, which checks every
            value as the controller would (missing gains, ranges). False
            only reads what the files say (``TaskSet.configs`` is then
            empty and the task set cannot build a controller), for tools.

    Raises:
        TaskSetError: A file is malformed, names a frame/joint the robot
            lacks, or (with ``check_values``) has a value out of range. The
            reading goes on past a refused entry: several errors are raised
            together as a :class:`~ocra_drake.exceptions.TaskSetErrors` (one line
            each, in file order; at most :data:`MAX_ERRORS`).
        OSError: A file cannot be read (FileNotFoundError: nor is it shipped).
    """
    if not paths:
        raise InvalidInputError("read_taskset() needs at least one file")
    yaml_files = [p for p in paths if os.fspath(p).endswith((".yaml", ".yml"))]
    if yaml_files:
        return _read_yaml(paths, yaml_files)
    state = _SetState(frames, joints, check_values)
    files = []
    for path in paths:
        name = os.fspath(resolve_taskset_path(path))
        with open(name, "rb") as f:
            check_size(os.fstat(f.fileno()).st_size, name)
            data = f.read(MAX_FILE_BYTES + 1)  # a file that grew since: refused below
        _read_document(data, name, state)
        files.append(name)
    return _taskset(state, files)


#: The errors one reading reports at most (then it stops).
MAX_ERRORS = 100


def _read_yaml(paths, yaml_files) -> TaskSet:
    """A task set of YAML files (:func:`ocra_drake.config_yaml.load_taskset`: the same
    configurations as the XML's, tagged by class; the values are checked, the frames and
    joints when the controller is built)."""
    from ocra_drake.config_yaml import load_taskset

    if len(yaml_files) != len(paths):
        raise InvalidInputError(
            f"read_taskset{tuple(os.fspath(p) for p in paths)!r}: XML and YAML files cannot "
            "be mixed in one task set"
        )
    configs, files = [], []
    for path in paths:
        name = os.fspath(path)
        check_size(os.stat(name).st_size, name)
        configs.extend(load_taskset(filename=name))
        files.append(name)
    return dataclasses.replace(TaskSet.from_configs(configs), files=tuple(files))


def _taskset(state: _SetState, files) -> TaskSet:
    state.raise_errors()
    return TaskSet(
        tuple(state.tasks),
        tuple(state.configs),
        files=tuple(files),
        priorities=state.finish(),
        strategy=None if state.strategy is None else state.strategy[0],
        tolerances=state.finish_tolerances(),
        strict_contact=state.strict_contact,
        robot=state.robot_model,
    )


def parse_taskset_string(
    text: str | bytes,
    *,
    file: str = "<string>",
    frames: Collection[str] | None = None,
    joints: Sequence[str] | None = None,
    check_values: bool = True,
) -> TaskSet:
    """Parses a task set held in a string (or bytes), as :func:`read_taskset`.

    Args:
        text: The XML text. Bytes are decoded by their BOM or XML declaration.
        file: Name used for the file in messages and ``SourceLocation``.
        frames: As for :func:`read_taskset`.
        joints: As for :func:`read_taskset`.
        check_values: As for :func:`read_taskset`.

    Raises:
        TaskSetError: As for :func:`read_taskset`.
    """
    state = _SetState(frames, joints, check_values)
    _read_document(text, file, state)
    return _taskset(state, [file])


def validate_taskset(
    taskset: TaskSet,
    *,
    frames: Collection[str] | None,
    joints: Sequence[str] | None,
) -> None:
    """Checks that a task set only names frames and joints the robot has.

    Also checks unique task names and, for FullPosture tasks, that
    ``<desired>``/``<weights>`` have one value per robot joint. Messages give
    each task's ``<task>`` line (the reader checks the same things while
    reading, with the line of the offending element).

    Raises:
        TaskSetError: The first problem found.
    """
    state = _SetState(frames, joints, check_values=False)
    for spec in taskset.tasks:
        state.add(spec, _Lines.fallback(spec), spec.name)


def robot_names(plant) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Frame and joint names of a robot model, as the reader wants them.

    Args:
        plant: A finalized pydrake ``MultibodyPlant``.

    Returns:
        ``(frames, joints)``: every frame name of the plant (sorted, without
        repeats), and the joint names in the order OCRA's joint indices
        count: the actuated joints in actuator order (the controller's τ
        order), or, for a plant without actuators, its one-degree-of-freedom
        joints (revolute or prismatic) in joint-index order.
    """
    from pydrake.multibody.tree import ModelInstanceIndex

    frames: set[str] = set()
    for i in range(plant.num_model_instances()):
        for index in plant.GetFrameIndices(ModelInstanceIndex(i)):
            frames.add(plant.get_frame(index).name())
    if plant.num_actuators() > 0:
        actuated = tuple(
            plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()
        )
        return tuple(sorted(frames)), actuated
    joint_names = []
    for index in sorted(plant.GetJointIndices(), key=int):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1:
            joint_names.append(joint.name())
    return tuple(sorted(frames)), tuple(joint_names)


class _SetState:
    """What the reading of one task set has gathered so far."""

    def __init__(self, frames, joints, check_values=True):
        self.robot = _Robot(frames, joints)
        self.check_values = check_values
        self.tasks: list[TaskSpec] = []
        self.configs: list = []
        self.seen: dict[str, SourceLocation] = {}
        self.reserved = registry.reserved_names()
        #: (strategy, where) of a <controller> element, or None.
        self.strategy = None
        #: (task, under, alpha, where) of each <priority> element.
        self.priorities: list = []
        #: task → (tolerance, settle time or None, where) of each <tolerance> element.
        self.tolerances: dict = {}
        #: <verdict strictContact="true"/>.
        self.strict_contact = False
        #: (model file, fixed base) of a <robot> element, or None (iCub).
        self.robot_model = None
        #: The entries and settings refused so far (the reading goes on past them).
        self.errors: list[TaskSetError] = []

    def refused(self, error: TaskSetError) -> None:
        """Keeps an error and goes on; stops the reading once :data:`MAX_ERRORS` are kept."""
        self.errors.append(error)
        if len(self.errors) >= MAX_ERRORS:
            self.raise_errors()

    def raise_errors(self) -> None:
        """Raises the errors kept (one as it is, several as a :class:`TaskSetErrors`)."""
        if len(self.errors) == 1:
            raise self.errors[0]
        if self.errors:
            raise TaskSetErrors(self.errors)

    def setting(self, element, file: str) -> None:
        """Reads a ``<controller strategy="..."/>`` or a ``<priority task under alpha/>``."""
        tag, line = element.tag, element.sourceline
        allowed = _SETTING_ATTRIBUTES[tag]
        unknown = sorted(set(element.attrib) - set(allowed))
        if unknown or len(element):
            what = f"attribute(s) {unknown}" if unknown else "child elements"
            raise TaskSetError(
                f"<{tag}> takes no {what}; its attributes: {', '.join(allowed)}",
                file=file,
                line=line,
            )
        missing = [a for a in allowed if a not in element.attrib and a not in _OPTIONAL[tag]]
        if missing:
            raise TaskSetError(
                f"<{tag}> needs the attribute(s) {', '.join(missing)}", file=file, line=line
            )
        if tag == "controller":
            strategy = element.get("strategy").strip()
            if strategy not in registry.strategy_names():
                raise TaskSetError(
                    f"<controller strategy={strategy!r}>: valid strategies are "
                    f"{', '.join(registry.strategy_names())}",
                    file=file,
                    line=line,
                )
            if self.strategy is not None and self.strategy[0] != strategy:
                raise TaskSetError(
                    f"<controller strategy={strategy!r}> contradicts strategy "
                    f"{self.strategy[0]!r} at {self.strategy[1]}",
                    file=file,
                    line=line,
                )
            self.strategy = (strategy, SourceLocation(file, line))
            return
        if tag == "tolerance":
            self._tolerance(element, file)
            return
        if tag == "robot":
            model = element.get("model").strip()
            word = element.get("fixedBase", "false").strip().lower()
            if not model or word not in ("true", "false", "1", "0"):
                raise TaskSetError(
                    f"<robot model={model!r} fixedBase={word!r}>: expected a model file and "
                    "fixedBase true or false",
                    file=file,
                    line=line,
                )
            robot = (model, word in ("true", "1"))
            if self.robot_model is not None and self.robot_model != robot:
                raise TaskSetError(
                    f"<robot model={model!r}> contradicts the robot {self.robot_model[0]!r} named "
                    "before",
                    file=file,
                    line=line,
                )
            self.robot_model = robot
            return
        if tag == "verdict":
            word = element.get("strictContact", "false").strip().lower()
            if word not in ("true", "false", "1", "0"):
                raise TaskSetError(
                    f"<verdict strictContact={word!r}>: expected true or false",
                    file=file,
                    line=line,
                )
            self.strict_contact = self.strict_contact or word in ("true", "1")
            return
        text = element.get("alpha").strip()
        try:
            if not text.isascii():
                raise ValueError(text)
            alpha = float(text)
        except ValueError:
            alpha = float("nan")
        if not (0.0 <= alpha <= 1.0):
            raise TaskSetError(
                f"<priority alpha={text!r}>: expected a number in [0, 1] (how much "
                "'task' is projected into the null space of 'under')",
                file=file,
                line=line,
            )
        task, under = element.get("task").strip(), element.get("under").strip()
        if task == under:
            raise TaskSetError(
                f"<priority task={task!r} under={under!r}>: two different tasks, please",
                file=file,
                line=line,
            )
        self.priorities.append((task, under, alpha, SourceLocation(file, line)))

    def _tolerance(self, element, file: str) -> None:
        """Reads a ``<tolerance task="NAME" error="E" [settleTime="S"]/>``."""
        line = element.sourceline
        task = element.get("task").strip()
        values = {}
        for key, (low, high, unit, meaning) in _TOLERANCE_RANGES.items():
            text = element.get(key)
            if text is None:
                continue
            value = float("nan")
            stripped = text.strip()
            if _NUMBER_RE.match(stripped):
                value = float(stripped)
            if not (low < value <= high if key == "error" else low <= value <= high):
                bracket = "(" if key == "error" else "["
                raise TaskSetError(
                    f"<tolerance {key}={text!r}>: expected {meaning}, a number in "
                    f"{bracket}{low:g}, {high:g}] {unit}",
                    file=file,
                    line=line,
                    task=task,
                )
            values[key] = value
        if task in self.tolerances:
            raise TaskSetError(
                f"a second <tolerance> for task {task!r} (the first at {self.tolerances[task][2]})",
                file=file,
                line=line,
                task=task,
            )
        self.tolerances[task] = (
            values["error"],
            values.get("settleTime"),
            SourceLocation(file, line),
        )

    def finish_tolerances(self) -> dict:
        """The tolerances, checked against the tasks read (of every file)."""
        tasks = [
            spec.name for spec in self.tasks if registry.get(spec.type).kind is registry.Kind.TASK
        ]
        known = set(tasks)  # linear in the entries and the settings
        out = {}
        for task, (error, settle, source) in self.tolerances.items():
            if task not in known:
                raise TaskSetError(
                    f"<tolerance task={task!r}>: no task {task!r}; tasks: {', '.join(tasks)}",
                    file=source.file,
                    line=source.line,
                )
            out[task] = (error, settle)
        return out

    def finish(self) -> dict:
        """The priorities, checked against the tasks read (of every file)."""
        tasks = [
            spec.name for spec in self.tasks if registry.get(spec.type).kind is registry.Kind.TASK
        ]
        known = set(tasks)  # linear in the entries and the settings
        out = {}
        for task, under, alpha, source in self.priorities:
            for name in (task, under):
                if name not in known:
                    raise TaskSetError(
                        f"<priority task={task!r} under={under!r}>: no task {name!r}; "
                        f"tasks: {', '.join(tasks)}",
                        file=source.file,
                        line=source.line,
                    )
            out[(task, under)] = alpha
        return out

    def add(self, spec: TaskSpec, lines: _Lines, written_name: str) -> None:
        """Checks that ``spec`` has a new name and fits the robot, makes its
        configuration; keeps both."""
        info = registry.get(spec.type)
        if spec.name in self.reserved and not (
            info.kind is registry.Kind.CONSTRAINT and spec.name == info.name
        ):
            raise TaskSetError(
                f"task name {spec.name!r} is reserved for a system of the controller; "
                f"reserved names: {', '.join(self.reserved)}",
                file=spec.source.file,
                line=spec.source.line,
                task=spec.name,
            )
        first = self.seen.get(spec.name)
        if first is not None:
            raise TaskSetError(
                f"duplicate task name {spec.name!r} (first defined at {first})",
                file=spec.source.file,
                line=spec.source.line,
                task=spec.name,
            )
        if len(self.tasks) >= MAX_ENTRIES:
            raise TaskSetError(
                f"too many entries: this is entry {len(self.tasks) + 1}, and a task set holds "
                f"at most {MAX_ENTRIES} (tasks, contacts and constraints of every file, a "
                "contact set counting one per point)",
                file=spec.source.file,
                line=spec.source.line,
                task=spec.name,
            )
        self.robot.check(spec, lines, written_name)
        if self.check_values:
            self.configs.append(info.config.from_spec(spec))
        self.seen[spec.name] = spec.source
        self.tasks.append(spec)


def _read_document(text: str | bytes, file: str, state: _SetState) -> None:
    """Reads one file's entries and settings into ``state``; a refused entry or setting is
    kept in ``state.errors`` and the reading goes on with the next one."""
    entries, settings = _document_elements(text, file)
    for element in entries:
        try:
            for spec, lines, written_name in _TaskReader(element, file).read():
                state.add(spec, lines, written_name)
        except TaskSetError as error:
            state.refused(error)
    for element in settings:
        try:
            state.setting(element, file)
        except TaskSetError as error:
            state.refused(error)


_SETTING_ATTRIBUTES = {
    "controller": ("strategy",),
    "priority": ("task", "under", "alpha"),
    "robot": ("model", "fixedBase"),
    "tolerance": ("task", "error", "settleTime"),
    "verdict": ("strictContact",),
}
#: The attributes of each setting element that may be left out.
_OPTIONAL = {
    "controller": (),
    "priority": (),
    "robot": ("fixedBase",),
    "tolerance": ("settleTime",),
    "verdict": ("strictContact",),
}
#: The numbers of a ``<tolerance>``: (low, high, unit, meaning); ``error`` > low.
_TOLERANCE_RANGES = {
    "error": (
        0.0,
        1e6,
        "(the unit of the task's error: m, rad, N, N·m)",
        "the error the task may keep after its settle time",
    ),
    "settleTime": (
        0.0,
        MAX_DURATION_S,
        "s",
        "the time from the start after which the error counts",
    ),
}

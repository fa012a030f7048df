"""Reads task sets in OCRA's XML format into :mod:`ocra_drake.taskset.spec`.

The format (tasks, contacts, constraints, ``<desired>``, ``<trajectory>``,
the verdict's settings, every value's range and the limits on a file's size)
is described in ``docs/taskset_format.md``. This module holds the entry
points; the work is done by :mod:`~ocra_drake.taskset.document` (bytes and
XML down to the ``<task>`` elements), :mod:`~ocra_drake.taskset.task_element`
(one ``<task>``), :mod:`~ocra_drake.taskset.values` (numbers, ``<params>``,
``<offset>``, ``<desired>``), :mod:`~ocra_drake.taskset.posture` (posture
joints and weights), :mod:`~ocra_drake.taskset.trajectory_element`
(``<trajectory>``), :mod:`~ocra_drake.taskset.robot_check` (frame and joint
names) and :mod:`~ocra_drake.taskset.task_types` (type lookups in the
registry). Errors raise :class:`~ocra_drake.exceptions.TaskSetError` with
the file and line; warnings are kept in ``TaskSpec.warnings``.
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

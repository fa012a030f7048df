"""Reads task sets in OCRA's XML format into :mod:`ocra_drake.taskset.spec`.

A task-set file is a list of ``<task name="..." type="...">`` elements, either
as several top-level siblings with no root element (as OCRA's own files are
written) or inside one root element of any name (``<taskSet>``, ``<tasks>``).
The reader accepts both; line numbers in messages are those of the file.

What a task may contain::

    <task name="LeftHand" type="Cartesian">
        <params kp="40" kd="12.6" weight="0.01" axes="XYZ" hierarchyLevel="0"/>
        <segment>l_hand</segment>
        <offset x="0.05" y="0" z="0"/>            <!-- or text: 0.05 0 0 -->
        <desired x="0.2" y="-0.2" z="0.9"/>       <!-- or text: 0.2 -0.2 0.9 -->
    </task>

* ``type`` (case-insensitive): ``Cartesian``, ``CoM``, ``Orientation``,
  ``Pose``, ``FullPosture``, ``PartialPosture``, ``PointContact``, or one of
  OCRA's legacy names in :data:`LEGACY_TASK_TYPES` (``TaskSpec.legacy_type``
  keeps the spelling). A ``ContactSetTaskManager`` becomes one
  ``PointContact`` per ``<offset>``/``<contactOffset>`` child, named
  ``NAME_0``, ``NAME_1``, ..., each with the line of its offset element.
* ``<params>``: ``kp``, ``kd``, ``weight``, ``mu``, ``margin`` (finite and
  ≥ 0), ``hierarchyLevel`` (integer ≥ 0) and ``axes`` (a subset of X, Y, Z in
  any case and order, stored in "XYZ" order). An absent parameter is None
  (``kd`` None means the server uses 2·sqrt(kp)). Unknown parameters (OCRA's
  ``usesYarp``) and unknown axis letters (the R of OCRA's ``axes="XYZR"``)
  are ignored with a warning.
* ``<offset>`` (also spelled ``<contactPoint>`` or ``<contactOffset>``): text
  of 3 numbers (x y z) or 7 numbers (x y z qw qx qy qz: OCRA's lgsm
  Displacement order, quaternion scalar first), or attributes ``x y z``
  (missing → 0) and optionally ``qw qx qy qz`` (missing qw → 1, other missing
  → 0). A non-unit quaternion is normalized with a warning.
* ``<desired>``: text or attributes. Cartesian/CoM: ``x y z`` (a missing
  attribute is NaN: that axis is not prescribed). Orientation: text ``w x y
  z`` or attributes ``qw qx qy qz``. Pose: 7 numbers as for ``<offset>``, or
  attributes (missing position → NaN; quaternion NaN when no ``q*`` is given).
  Postures: text, one joint position (rad) per selected joint; for a
  FullPosture, one per robot joint in the robot's joint order.
* Posture joints: ``<joints><joint name="l_knee" weight="0.1" des="0.5"/>
  </joints>`` (or ``index="3"`` instead of ``name``), or ``<jointIndexes>0 1
  2</jointIndexes>``; an optional ``<weights>`` text gives one weight per
  listed joint (``TaskSpec.joint_weights``; for a FullPosture without a list,
  one per robot joint). ``TaskSpec.joints`` holds the ``<joint>`` attributes
  as written, ``TaskSpec.desired`` only what ``<desired>`` says: a file gives
  a joint's desired value either by ``des=`` or by ``<desired>``, never both.
  For a FullPosture the listed joints only override the task's weight/desired
  for those joints; the others keep the task's ``weight``.

ocra_drake extension: ``<desired relative="true" .../>`` gives an offset from
the task's value at the start of the run instead of an absolute value, e.g.
``<desired relative="true" y="0.02"/>`` on a Cartesian task means "move 2 cm
along world y, keep x and z" and is stored as ``Desired([nan, 0.02, nan],
relative=True)``. It applies to positions (Cartesian, CoM) and joint
positions (postures), not to orientations.

Errors raise :class:`~ocra_drake.exceptions.TaskSetError` naming the file,
the line of the offending element, the task and the valid choices. Warnings
are kept in ``TaskSpec.warnings`` as complete messages
``FILE:LINE: warning: task 'NAME': ...`` so that they can be printed as is.

Element and attribute names are case-sensitive, as in OCRA; type names are
not.
"""

from __future__ import annotations

import codecs
import difflib
import math
import os
import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np
from lxml import etree

from ocra_drake.exceptions import TaskSetError
from ocra_drake.taskset.spec import (
    TASK_TYPES,
    Desired,
    JointSpec,
    Offset,
    SourceLocation,
    TaskSet,
    TaskSpec,
)

__all__ = [
    "LEGACY_TASK_TYPES",
    "parse_taskset_string",
    "read_taskset",
    "robot_names",
    "validate_taskset",
]

#: OCRA's task type names from before 2016-09, and the current type each means.
LEGACY_TASK_TYPES = {
    "SegCartesianTaskManager": "Cartesian",
    "SegOrientationTaskManager": "Orientation",
    "SegPoseTaskManager": "Pose",
    "CoMTaskManager": "CoM",
    "FullPostureTaskManager": "FullPosture",
    "PartialPostureTaskManager": "PartialPosture",
    "ContactTaskManager": "PointContact",
    "ContactSetTaskManager": "PointContact",
}

_CURRENT_BY_LOWER = {t.lower(): t for t in TASK_TYPES}
_LEGACY_BY_LOWER = {t.lower(): t for t in LEGACY_TASK_TYPES}
_CONTACT_SET = "ContactSetTaskManager"

_POSTURES = ("FullPosture", "PartialPosture")
_FRAME_TASKS = ("Cartesian", "Orientation", "Pose", "PointContact")
_OFFSET_TAGS = ("offset", "contactPoint", "contactOffset")
_SINGLE_TAGS = ("params", "segment", "desired", "joints", "jointIndexes", "weights")
_GAIN_PARAMS = ("kp", "kd", "weight")
_CONTACT_PARAMS = ("mu", "margin")
_KNOWN_PARAMS = (*_GAIN_PARAMS, *_CONTACT_PARAMS, "axes", "hierarchyLevel")
_QUAT_KEYS = ("qw", "qx", "qy", "qz")
_POS_KEYS = ("x", "y", "z")

#: Quaternions whose norm differs from 1 by more than this get a warning.
_QUAT_NORM_TOL = 1e-4

_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INT_RE = re.compile(r"[+-]?\d+\Z")
_DECL_RE = re.compile(r"\A\ufeff?\s*<\?xml\b.*?\?>", re.DOTALL)
_DOCTYPE_RE = re.compile(r"<!DOCTYPE\b[^\[>]*(?:\[.*?\])?\s*>", re.DOTALL)
_ENCODING_RE = re.compile(rb"\A\s*<\?xml\b[^>]*?\bencoding\s*=\s*[\"']([A-Za-z][\w.\-]*)[\"']")
_WRAPPER = "ocra-drake-task-file"


# --------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------


def read_taskset(
    *paths: str | os.PathLike,
    frames: Collection[str] | None = None,
    joints: Sequence[str] | None = None,
) -> TaskSet:
    """Reads one or more task-set files into one :class:`TaskSet`.

    Args:
        *paths: Task-set files, read in order; their tasks follow each other
            in that order and task names must be unique across all of them.
        frames: Valid frame names for ``<segment>``, or None to skip the check.
        joints: The robot's actuated joint names in OCRA's joint order (OCRA's
            joint index i is ``joints[i]``), or None to skip the checks.

    Raises:
        TaskSetError: A file is malformed or names a frame/joint the robot lacks.
        OSError: A file cannot be read.
    """
    if not paths:
        raise TypeError("read_taskset() needs at least one file")
    state = _SetState(frames, joints)
    files = []
    for path in paths:
        name = os.fspath(path)
        with open(name, "rb") as f:
            data = f.read()
        _read_document(data, name, state)
        files.append(name)
    return TaskSet(tuple(state.tasks), files=tuple(files))


def parse_taskset_string(
    text: str | bytes,
    *,
    file: str = "<string>",
    frames: Collection[str] | None = None,
    joints: Sequence[str] | None = None,
) -> TaskSet:
    """Parses a task set held in a string (or bytes), as :func:`read_taskset`.

    Args:
        text: The XML text. Bytes are decoded by their BOM or XML declaration.
        file: Name used for the file in messages and ``SourceLocation``.
        frames: As for :func:`read_taskset`.
        joints: As for :func:`read_taskset`.

    Raises:
        TaskSetError: As for :func:`read_taskset`.
    """
    state = _SetState(frames, joints)
    _read_document(text, file, state)
    return TaskSet(tuple(state.tasks), files=(file,))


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
    robot = _Robot(frames, joints)
    seen: dict[str, SourceLocation] = {}
    for spec in taskset.tasks:
        first = seen.get(spec.name)
        if first is not None:
            raise TaskSetError(
                f"duplicate task name {spec.name!r} (first defined at {first})",
                file=spec.source.file,
                line=spec.source.line,
                task=spec.name,
            )
        seen[spec.name] = spec.source
        robot.check(spec, _Lines.fallback(spec), spec.name)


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


# --------------------------------------------------------------------------
# Documents
# --------------------------------------------------------------------------


class _SetState:
    """What the reading of one task set has gathered so far."""

    def __init__(self, frames, joints):
        self.robot = _Robot(frames, joints)
        self.tasks: list[TaskSpec] = []
        self.seen: dict[str, SourceLocation] = {}

    def add(self, spec: TaskSpec, lines: _Lines, written_name: str) -> None:
        first = self.seen.get(spec.name)
        if first is not None:
            raise TaskSetError(
                f"duplicate task name {spec.name!r} (first defined at {first})",
                file=spec.source.file,
                line=spec.source.line,
                task=spec.name,
            )
        self.robot.check(spec, lines, written_name)
        self.seen[spec.name] = spec.source
        self.tasks.append(spec)


def _decode(data: bytes, file: str) -> str:
    boms = (
        (codecs.BOM_UTF8, "utf-8-sig"),
        (codecs.BOM_UTF32_LE, "utf-32"),
        (codecs.BOM_UTF32_BE, "utf-32"),
        (codecs.BOM_UTF16_LE, "utf-16"),
        (codecs.BOM_UTF16_BE, "utf-16"),
    )
    encoding = next((name for bom, name in boms if data.startswith(bom)), None)
    if encoding is None:
        match = _ENCODING_RE.match(data)
        encoding = match.group(1).decode("ascii") if match else "utf-8"
    try:
        return data.decode(encoding)
    except LookupError:
        raise TaskSetError(
            f"unknown encoding {encoding!r} in the XML declaration", file=file, line=1
        ) from None
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise TaskSetError(
            f"not valid {encoding} text (byte {data[e.start : e.start + 1]!r}); "
            'declare the file\'s encoding in <?xml ... encoding="..."?>',
            file=file,
            line=line,
        ) from None


def _blank(match: re.Match) -> str:
    """Replaces a match by spaces, keeping its newlines (and so line numbers)."""
    return re.sub(r"[^\n]", " ", match.group(0))


def _parse_xml(text: str | bytes, file: str) -> tuple[etree._Element, int]:
    """Parses the text inside a wrapper element; returns it and the last line."""
    if isinstance(text, bytes):
        text = _decode(text, file)
    text = _DECL_RE.sub(_blank, text, count=1)
    text = _DOCTYPE_RE.sub(_blank, text, count=1)
    start = f"<{_WRAPPER}>"
    wrapped = f"{start}{text}</{_WRAPPER}>"
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, remove_blank_text=False
    )
    try:
        root = etree.fromstring(wrapped, parser)
    except etree.XMLSyntaxError as e:
        line = e.lineno
        column = e.position[1] if e.position else None
        if line == 1 and column is not None:
            column = max(1, column - len(start))
        message = re.sub(r", line \d+, column \d+\Z", "", e.msg or str(e))
        message = re.sub(
            rf"Opening and ending tag mismatch: {_WRAPPER} line \d+ and (\S+)",
            r"closing tag </\1> without a matching start tag",
            message,
        )
        message = re.sub(
            rf"Opening and ending tag mismatch: (\S+) line (\d+) and {_WRAPPER}",
            r"<\1> (opened at line \2) is never closed",
            message,
        )
        message = message.replace(_WRAPPER, "document")
        where = f" (column {column})" if column is not None else ""
        raise TaskSetError(f"not well-formed XML: {message}{where}", file=file, line=line) from None
    return root, text.count("\n") + 1


def _read_document(text: str | bytes, file: str, state: _SetState) -> None:
    wrapper, last_line = _parse_xml(text, file)
    elements = [c for c in wrapper if isinstance(c.tag, str)]
    container = wrapper
    if len(elements) == 1 and elements[0].tag != "task":
        container = elements[0]
    _check_no_stray_text(wrapper, last_line, file)
    if container is not wrapper:
        _check_no_stray_text(container, last_line, file)
    tasks = []
    for child in container:
        if not isinstance(child.tag, str):
            continue
        if child.tag != "task":
            raise TaskSetError(
                f"unexpected element <{child.tag}>: a task set holds only <task> elements",
                file=file,
                line=child.sourceline,
            )
        tasks.append(child)
    if not tasks:
        raise TaskSetError(
            "the task set is empty: no <task> element", file=file, line=container.sourceline
        )
    for element in tasks:
        for spec, lines, written_name in _TaskReader(element, file).read():
            state.add(spec, lines, written_name)


def _close_line(element, last_line: int) -> int:
    """Line of the end of ``element`` (its closing tag)."""
    parent = element.getparent()
    if parent is None:
        return last_line
    nxt = element.getnext()
    after = nxt.sourceline if nxt is not None else _close_line(parent, last_line)
    return after - (element.tail or "").count("\n")


def _check_no_stray_text(parent, last_line: int, file: str) -> None:
    """Refuses text between the tasks (XML would refuse it outside a root)."""
    pieces = [(parent.text, parent[0] if len(parent) else None)]
    pieces += [(child.tail, child.getnext()) for child in parent]
    for text, nxt in pieces:
        if not text or not text.strip():
            continue
        start = len(text) - len(text.lstrip())
        after = nxt.sourceline if nxt is not None else _close_line(parent, last_line)
        line = after - text[start:].count("\n")
        raise TaskSetError(
            f"unexpected text {text.strip()[:40]!r} outside any <task>", file=file, line=line
        )


# --------------------------------------------------------------------------
# Tasks
# --------------------------------------------------------------------------


@dataclass
class _Lines:
    """Source lines of the elements of one task that robot checks point at."""

    task: int | None
    segment: int | None = None
    desired: int | None = None
    weights: int | None = None
    joints: list[int | None] = field(default_factory=list)

    @staticmethod
    def fallback(spec: TaskSpec) -> _Lines:
        line = spec.source.line
        return _Lines(line, line, line, line, [line] * len(spec.joints))


def _fmt(values) -> str:
    return "(" + ", ".join(f"{v + 0.0:g}" for v in values) + ")"


def _valid_types() -> str:
    return (
        f"valid types are {', '.join(TASK_TYPES)} "
        f"(legacy: {', '.join(LEGACY_TASK_TYPES)}; case does not matter)"
    )


class _TaskReader:
    """Reads one ``<task>`` element into one or more TaskSpecs."""

    def __init__(self, element, file: str):
        self.element = element
        self.file = file
        self.name: str | None = None
        self.warnings: list[str] = []

    # -- diagnostics -------------------------------------------------------

    def error(self, reason: str, element=None) -> TaskSetError:
        element = self.element if element is None else element
        return TaskSetError(reason, file=self.file, line=element.sourceline, task=self.name)

    def warn(self, message: str, element=None) -> None:
        element = self.element if element is None else element
        who = f" task {self.name!r}:" if self.name is not None else ""
        self.warnings.append(f"{self.file}:{element.sourceline}: warning:{who} {message}")

    # -- scalars -----------------------------------------------------------

    def number(self, text: str, what: str, element) -> float:
        stripped = text.strip()
        if not _NUMBER_RE.match(stripped):
            raise self.error(f"{what}: {text!r} is not a number", element)
        value = float(stripped)
        if not math.isfinite(value):
            raise self.error(f"{what}: {text!r} is not a finite number", element)
        return value

    def numbers(self, text: str, what: str, element) -> list[float]:
        return [self.number(t, what, element) for t in text.split()]

    def integer(self, text: str, what: str, element) -> int:
        stripped = text.strip()
        if not _INT_RE.match(stripped):
            raise self.error(f"{what}: {text!r} is not an integer", element)
        value = int(stripped)
        if value < 0:
            raise self.error(f"{what}: {text!r} must be ≥ 0", element)
        return value

    def text_of(self, element) -> str:
        """Text of a value element (comments skipped; child elements refused)."""
        parts = [element.text or ""]
        for child in element:
            if isinstance(child.tag, str):
                raise self.error(
                    f"<{element.tag}> holds its values as text or attributes, "
                    f"not as a <{child.tag}> element",
                    child,
                )
            parts.append(child.tail or "")
        return " ".join(parts).strip()

    def unit_quaternion(self, q, what: str, element) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        norm = float(np.linalg.norm(q))
        if norm < 1e-12:
            raise self.error(
                f"{what}: the quaternion (w, x, y, z) = {_fmt(q)} is zero; "
                "the identity is (1, 0, 0, 0)",
                element,
            )
        if abs(norm - 1.0) > _QUAT_NORM_TOL:
            self.warn(
                f"{what}: quaternion (w, x, y, z) = {_fmt(q)} has norm {norm:.6g}; normalized",
                element,
            )
        return q / norm

    # -- the task ----------------------------------------------------------

    def read(self) -> list[tuple[TaskSpec, _Lines, str]]:
        el = self.element
        name = (el.get("name") or "").strip()
        if not name:
            raise self.error('<task> without a name: add name="..."')
        self.name = name
        type_text = (el.get("type") or "").strip()
        if not type_text:
            raise self.error(f'<task> without a type: add type="..."; {_valid_types()}')
        if type_text.lower() in _CURRENT_BY_LOWER:
            task_type, legacy = _CURRENT_BY_LOWER[type_text.lower()], None
        elif type_text.lower() in _LEGACY_BY_LOWER:
            legacy = type_text
            task_type = LEGACY_TASK_TYPES[_LEGACY_BY_LOWER[type_text.lower()]]
        else:
            raise self.error(f"unknown task type {type_text!r}; {_valid_types()}")
        is_set = legacy is not None and legacy.lower() == _CONTACT_SET.lower()
        for key, value in el.attrib.items():
            if key not in ("name", "type"):
                self.warn(f'unknown <task> attribute {key}="{value}" ignored')

        singles: dict[str, object] = {}
        offsets = []
        for child in el:
            if not isinstance(child.tag, str):
                continue
            if child.tag in _OFFSET_TAGS:
                offsets.append(child)
            elif child.tag in _SINGLE_TAGS:
                if child.tag in singles:
                    raise self.error(
                        f"a second <{child.tag}> (the first is at line "
                        f"{singles[child.tag].sourceline}); give it once",
                        child,
                    )
                singles[child.tag] = child
            else:
                expected = ", ".join(f"<{t}>" for t in (*_SINGLE_TAGS, *_OFFSET_TAGS))
                self.warn(f"unknown element <{child.tag}> ignored (expected {expected})", child)

        is_contact = task_type == "PointContact"
        params = self.read_params(singles.get("params"), task_type)
        lines = _Lines(el.sourceline)

        # <segment>
        segment = None
        seg_el = singles.get("segment")
        if task_type in _FRAME_TASKS:
            if seg_el is None:
                raise self.error(
                    f"a {task_type} task needs a <segment> naming the robot frame it acts on"
                )
            segment = self.text_of(seg_el)
            if not segment:
                raise self.error("empty <segment>: name the robot frame the task acts on", seg_el)
            lines.segment = seg_el.sourceline
        elif seg_el is not None:
            self.warn(f"<segment> is not used by {task_type} tasks; ignored", seg_el)

        # <offset> and its legacy spellings
        offset = None
        if task_type not in _FRAME_TASKS:
            for child in offsets:
                self.warn(f"<{child.tag}> is not used by {task_type} tasks; ignored", child)
        elif is_set:
            if not offsets:
                raise self.error(
                    "a ContactSetTaskManager needs one <offset> (or <contactOffset>) per "
                    "contact point"
                )
        elif len(offsets) > 1:
            raise self.error(
                f"more than one offset (<{offsets[0].tag}> at line {offsets[0].sourceline}, "
                f"<{offsets[1].tag}> at line {offsets[1].sourceline}); only a "
                "ContactSetTaskManager has several",
                offsets[1],
            )
        elif offsets:
            offset = self.read_offset(offsets[0])

        # <desired>
        desired = None
        des_el = singles.get("desired")
        if des_el is not None:
            if is_contact:
                self.warn("<desired> is not used by PointContact tasks; ignored", des_el)
            else:
                desired = self.read_desired(des_el, task_type)
                lines.desired = des_el.sourceline

        # Posture joints.
        joints: tuple[JointSpec, ...] = ()
        joint_weights = None
        if task_type in _POSTURES:
            joints, lines.joints = self.read_joints(singles, task_type)
            joint_weights, lines.weights = self.read_weights(singles.get("weights"), joints)
            self.check_posture_values(task_type, joints, desired, des_el, joint_weights)
        else:
            for tag in ("joints", "jointIndexes", "weights"):
                if tag in singles:
                    self.warn(f"<{tag}> is not used by {task_type} tasks; ignored", singles[tag])

        common = dict(
            type=task_type,
            legacy_type=legacy,
            segment=segment,
            desired=desired,
            joints=joints,
            joint_weights=joint_weights,
            **params,
        )
        if not is_set:
            spec = TaskSpec(
                name=name,
                source=SourceLocation(self.file, el.sourceline),
                offset=offset,
                warnings=tuple(self.warnings),
                **common,
            )
            return [(spec, lines, name)]
        result = []
        shared = list(self.warnings)
        for i, child in enumerate(offsets):
            self.warnings = list(shared)
            contact_offset = self.read_offset(child)
            spec = TaskSpec(
                name=f"{name}_{i}",
                source=SourceLocation(self.file, child.sourceline),
                offset=contact_offset,
                warnings=tuple(self.warnings),
                **common,
            )
            result.append((spec, lines, name))
        return result

    # -- parts -------------------------------------------------------------

    def read_params(self, params_el, task_type: str) -> dict:
        values: dict = {}
        if params_el is None:
            return values
        for key, text in params_el.attrib.items():
            if key in _GAIN_PARAMS or key in _CONTACT_PARAMS:
                value = self.number(text, f"<params> {key}", params_el)
                if value < 0:
                    raise self.error(f"<params> {key}={text!r} must be ≥ 0", params_el)
                if key in _CONTACT_PARAMS and task_type != "PointContact":
                    self.warn(
                        f"<params> {key} is only used by PointContact tasks; ignored", params_el
                    )
                    continue
                values[key] = value
            elif key == "hierarchyLevel":
                values["hierarchy_level"] = self.integer(text, "<params> hierarchyLevel", params_el)
            elif key == "axes":
                values["axes"] = self.read_axes(text, params_el)
            else:
                self.warn(
                    f'unknown parameter {key}="{text}" ignored (known: {", ".join(_KNOWN_PARAMS)})',
                    params_el,
                )
        return values

    def read_axes(self, text: str, element) -> str:
        chosen = set()
        unknown = []
        for letter in text:
            if letter.isspace():
                continue
            if letter.upper() in "XYZ":
                chosen.add(letter.upper())
            else:
                unknown.append(letter)
        if unknown:
            letters = ", ".join(repr(u) for u in unknown)
            self.warn(
                f"<params> axes={text!r}: {letters} not an axis (X, Y or Z); ignored", element
            )
        if not chosen:
            raise self.error(
                f"<params> axes={text!r} selects no axis; give a subset of X, Y, Z such as "
                "'XYZ' or 'XY'",
                element,
            )
        return "".join(a for a in "XYZ" if a in chosen)

    def read_offset(self, element) -> Offset:
        tag = element.tag
        given = {}
        for key, value in element.attrib.items():
            if key in _POS_KEYS or key in _QUAT_KEYS:
                given[key] = value
            else:
                self.warn(
                    f'unknown <{tag}> attribute {key}="{value}" ignored '
                    "(known: x, y, z, qw, qx, qy, qz)",
                    element,
                )
        text = self.text_of(element)
        if text and given:
            raise self.error(f"<{tag}> gives both text and attributes; use one of them", element)
        if given:
            position = [
                self.number(given[k], f"<{tag}> {k}", element) if k in given else 0.0
                for k in _POS_KEYS
            ]
            quaternion = None
            if any(k in given for k in _QUAT_KEYS):
                quaternion = [
                    self.number(given[k], f"<{tag}> {k}", element)
                    if k in given
                    else (1.0 if k == "qw" else 0.0)
                    for k in _QUAT_KEYS
                ]
        elif text:
            values = self.numbers(text, f"<{tag}>", element)
            if len(values) == 3:
                position, quaternion = values, None
            elif len(values) == 7:
                position, quaternion = values[:3], values[3:]
            else:
                raise self.error(
                    f"<{tag}> has {len(values)} numbers; expected 3 (x y z) or 7 "
                    "(x y z qw qx qy qz)",
                    element,
                )
        else:
            raise self.error(
                f"<{tag}> is empty; expected 3 numbers (x y z), 7 numbers "
                "(x y z qw qx qy qz) or attributes x y z [qw qx qy qz]",
                element,
            )
        if quaternion is not None:
            quaternion = self.unit_quaternion(quaternion, f"<{tag}>", element)
        return Offset(np.asarray(position, dtype=float), quaternion)

    def read_desired(self, element, task_type: str) -> Desired:
        relative = False
        attrs = dict(element.attrib)
        if "relative" in attrs:
            flag = attrs.pop("relative").strip().lower()
            if flag not in ("true", "false", "1", "0"):
                raise self.error(
                    f"<desired> relative={element.get('relative')!r}: expected true or false",
                    element,
                )
            relative = flag in ("true", "1")
        if relative and task_type in ("Orientation", "Pose"):
            raise self.error(
                f'<desired relative="true"> is not supported for {task_type} tasks; it applies '
                "to positions (Cartesian, CoM) and joint positions (postures)",
                element,
            )
        text = self.text_of(element)
        if text and attrs:
            raise self.error("<desired> gives both text and attributes; use one of them", element)

        if task_type in _POSTURES:
            if attrs:
                raise self.error(
                    f"<desired> of a {task_type} task gives joint positions as text "
                    f"(one per joint), not attributes ({', '.join(attrs)})",
                    element,
                )
            values = self.numbers(text, "<desired>", element)
            if not values:
                raise self.error(
                    "<desired> is empty; give one joint position (rad) per joint", element
                )
            return Desired(np.asarray(values, dtype=float), relative)

        keys = {
            "Cartesian": _POS_KEYS,
            "CoM": _POS_KEYS,
            "Orientation": _QUAT_KEYS,
            "Pose": _POS_KEYS + _QUAT_KEYS,
        }[task_type]
        counts = {"Cartesian": "3 (x y z)", "CoM": "3 (x y z)", "Orientation": "4 (w x y z)"}
        expected = counts.get(task_type, "7 (x y z qw qx qy qz)")
        if attrs:
            for key in list(attrs):
                if key not in keys:
                    self.warn(
                        f'unknown <desired> attribute {key}="{attrs.pop(key)}" ignored '
                        f"(known for {task_type}: {', '.join((*keys, 'relative'))})",
                        element,
                    )
            if not attrs:
                raise self.error(
                    f"<desired> gives none of {', '.join(keys)}; expected text of {expected} "
                    "numbers or attributes",
                    element,
                )
            values = []
            for key in keys:
                if key in attrs:
                    values.append(self.number(attrs[key], f"<desired> {key}", element))
                elif key in _QUAT_KEYS and any(k in attrs for k in _QUAT_KEYS):
                    values.append(1.0 if key == "qw" else 0.0)
                else:
                    values.append(math.nan)
        elif text:
            values = self.numbers(text, "<desired>", element)
            if len(values) != len(keys):
                raise self.error(
                    f"<desired> has {len(values)} numbers; a {task_type} task expects {expected}",
                    element,
                )
        else:
            raise self.error(
                f"<desired> is empty; expected {expected} numbers or attributes", element
            )
        values = np.asarray(values, dtype=float)
        if task_type in ("Orientation", "Pose") and not np.isnan(values[-4:]).any():
            values[-4:] = self.unit_quaternion(values[-4:], "<desired>", element)
        return Desired(values, relative)

    def read_joints(self, singles, task_type: str):
        joints_el = singles.get("joints")
        indexes_el = singles.get("jointIndexes")
        if task_type == "FullPosture" and indexes_el is not None:
            raise self.error(
                "<jointIndexes> selects joints, which a FullPosture task cannot; "
                "use type PartialPosture",
                indexes_el,
            )
        if joints_el is not None and indexes_el is not None:
            raise self.error(
                f"both <joints> (line {joints_el.sourceline}) and <jointIndexes>; "
                "give the joints once",
                indexes_el,
            )
        specs: list[JointSpec] = []
        lines: list[int | None] = []
        if joints_el is not None:
            first_seen: dict[object, int] = {}
            for child in joints_el:
                if not isinstance(child.tag, str):
                    continue
                if child.tag != "joint":
                    self.warn(
                        f"unknown element <{child.tag}> in <joints> ignored (expected <joint>)",
                        child,
                    )
                    continue
                spec = self.read_joint(child)
                key = spec.name if spec.name is not None else spec.index
                if key in first_seen:
                    raise self.error(
                        f"joint {key!r} is listed twice (first at line {first_seen[key]})", child
                    )
                first_seen[key] = child.sourceline
                specs.append(spec)
                lines.append(child.sourceline)
            if not specs and task_type == "PartialPosture":
                raise self.error(
                    "<joints> lists no <joint>; a PartialPosture task needs at least one",
                    joints_el,
                )
        elif indexes_el is not None:
            words = self.text_of(indexes_el).split()
            if not words:
                raise self.error(
                    "<jointIndexes> is empty; give the joint indexes, e.g. 0 1 2", indexes_el
                )
            seen: set[int] = set()
            for word in words:
                index = self.integer(word, "<jointIndexes>", indexes_el)
                if index in seen:
                    raise self.error(f"<jointIndexes> lists index {index} twice", indexes_el)
                seen.add(index)
                specs.append(JointSpec(index=index))
                lines.append(indexes_el.sourceline)
        elif task_type == "PartialPosture":
            raise self.error(
                "a PartialPosture task needs <joints> or <jointIndexes> to select its joints"
            )
        return tuple(specs), lines

    def read_joint(self, element) -> JointSpec:
        name = element.get("name")
        index_text = element.get("index")
        if (name is None) == (index_text is None):
            raise self.error('<joint> needs exactly one of name="..." and index="..."', element)
        index = None
        if name is not None:
            name = name.strip()
            if not name:
                raise self.error('<joint name=""> is empty', element)
        else:
            index = self.integer(index_text, "<joint> index", element)
        desired = weight = None
        for key, value in element.attrib.items():
            if key == "des":
                desired = self.number(value, "<joint> des", element)
            elif key == "weight":
                weight = self.number(value, "<joint> weight", element)
                if weight < 0:
                    raise self.error(f"<joint> weight={value!r} must be ≥ 0", element)
            elif key not in ("name", "index"):
                self.warn(
                    f'unknown <joint> attribute {key}="{value}" ignored '
                    "(known: name, index, des, weight)",
                    element,
                )
        return JointSpec(name=name, index=index, desired=desired, weight=weight)

    def read_weights(self, element, joints):
        if element is None:
            return None, None
        values = self.numbers(self.text_of(element), "<weights>", element)
        if not values:
            raise self.error("<weights> is empty; give one weight per joint", element)
        for value in values:
            if value < 0:
                raise self.error(f"<weights>: {value:g} must be ≥ 0", element)
        if joints and len(values) != len(joints):
            raise self.error(
                f"<weights> has {len(values)} numbers; expected one per listed joint "
                f"({len(joints)})",
                element,
            )
        if any(j.weight is not None for j in joints):
            raise self.error(
                "<weights> and <joint weight=...> both give joint weights; use one of them",
                element,
            )
        return np.asarray(values, dtype=float), element.sourceline

    def check_posture_values(self, task_type, joints, desired, des_el, joint_weights):
        if desired is None:
            return
        if any(j.desired is not None for j in joints):
            raise self.error(
                "<desired> and <joint des=...> both give desired joint positions; use one of them",
                des_el,
            )
        if task_type == "PartialPosture" and len(desired.values) != len(joints):
            raise self.error(
                f"<desired> has {len(desired.values)} numbers; expected one per selected "
                f"joint ({len(joints)})",
                des_el,
            )


# --------------------------------------------------------------------------
# Robot checks
# --------------------------------------------------------------------------


class _Robot:
    """Frame and joint names to check task specs against."""

    def __init__(self, frames, joints):
        self.frames = None if frames is None else frozenset(frames)
        self.joints = None if joints is None else list(joints)
        if self.joints is not None:
            self.index_of = {name: i for i, name in enumerate(self.joints)}

    def _joint_list(self) -> str:
        return ", ".join(f"{i}: {name}" for i, name in enumerate(self.joints))

    def check(self, spec: TaskSpec, lines: _Lines, written_name: str) -> None:
        def fail(reason, line):
            return TaskSetError(reason, file=spec.source.file, line=line, task=written_name)

        segment = spec.segment
        if self.frames is not None and segment is not None and segment not in self.frames:
            valid = sorted(self.frames)
            close = difflib.get_close_matches(segment, valid, n=5, cutoff=0.6)
            hint = f"close matches: {', '.join(close)}; " if close else "no close match; "
            raise fail(
                f"unknown segment {segment!r}; {hint}"
                f"valid frames ({len(valid)}): {', '.join(valid)}",
                lines.segment,
            )
        if self.joints is None:
            return
        n = len(self.joints)
        seen: dict[int, JointSpec] = {}
        for joint, line in zip(spec.joints, lines.joints, strict=True):
            if joint.name is not None:
                if joint.name not in self.index_of:
                    close = difflib.get_close_matches(joint.name, self.joints, n=5, cutoff=0.6)
                    hint = f"close matches: {', '.join(close)}; " if close else ""
                    raise fail(
                        f"unknown joint {joint.name!r}; {hint}"
                        f"valid joints (index: name): {self._joint_list()}",
                        line,
                    )
                index = self.index_of[joint.name]
            else:
                index = joint.index
                if index >= n:
                    raise fail(
                        f"joint index {index} is out of range: the robot has {n} joints "
                        f"(index: name): {self._joint_list()}",
                        line,
                    )
            if index in seen:
                raise fail(f"joint {self.joints[index]!r} (index {index}) is listed twice", line)
            seen[index] = joint
        if spec.type == "FullPosture":
            if spec.desired is not None and len(spec.desired.values) != n:
                raise fail(
                    f"<desired> has {len(spec.desired.values)} numbers; a FullPosture task "
                    f"needs one per robot joint ({n}; index: name): {self._joint_list()}",
                    lines.desired,
                )
            weights = spec.joint_weights
            if weights is not None and not spec.joints and len(weights) != n:
                raise fail(
                    f"<weights> has {len(weights)} numbers; a FullPosture task "
                    f"needs one per robot joint ({n}; index: name): {self._joint_list()}",
                    lines.weights,
                )

"""Values written inside one ``<task>``: numbers, ``<params>``, ``<offset>``
and ``<desired>``.

:class:`_ValueReader` is the base of the task reader
(:class:`ocra_drake.taskset.task_element._TaskReader`): it holds the task's
file, name and warnings, makes the error and warning messages, and parses the
values of single elements, each number or attribute checked with the line of
its element.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ocra_drake.exceptions import TaskSetError
from ocra_drake.registry import POSE, POSITION, DesiredForm, ParamKind, XmlRules, did_you_mean
from ocra_drake.taskset.spec import MAX_DURATION_S, Desired, Offset

_QUAT_KEYS = ("qw", "qx", "qy", "qz")
_POS_KEYS = ("x", "y", "z")

#: Quaternions whose norm differs from 1 by more than this get a warning.
_QUAT_NORM_TOL = 1e-4
#: The norms a quaternion may have, normalized (with a warning away from 1). OCRA's own
#: files write unnormalized ones, e.g. (1, 0, 0, 1) for a quarter turn; a norm outside this
#: is a typo or an overflow (a component of -1e308), whose normalization would turn the
#: frame into another one: refused.
QUAT_NORM_RANGE = (0.5, 2.0)
#: OCRA's attributes that mean nothing here and are ignored with a warning (any other
#: unknown attribute is refused, with the closest valid name).
IGNORED_ATTRIBUTES = ("usesYarp",)
#: OCRA's axis letters ignored with a warning (``axes="XYZR"``); other letters are refused.
IGNORED_AXIS_LETTERS = ("R",)

# ----- the physical range of every number ----------------------------------------------------
#: Any number of a task set lies within ±this unless its field has a narrower range below.
MAX_MAGNITUDE = 1e9
#: An offset of a point from its segment's frame: each coordinate within ±this, m (no
#: robot frame needs a point 10 m away; the validator checks the robot's own reach).
MAX_OFFSET_M = 10.0
#: A position in the world (desired positions, waypoints): each coordinate within ±this, m.
MAX_POSITION_M = 100.0
#: A joint value (a posture's desired angle, rad, or a prismatic joint's, m): within ±this.
MAX_JOINT_VALUE = 100.0
#: The most an integer may be (hierarchy levels, facet counts, joint indices).
MAX_INTEGER = 1_000_000

#: No range beyond finiteness (quaternion components: they are normalized).
_ANY = (-math.inf, math.inf, "")
#: The range of a ``<params>`` number by its unit (the type's XmlParam.unit):
#: (low, high); the configuration may check a narrower one.
UNIT_RANGES = {
    "1/s²": (0.0, 1e8),  # a stiffness: the gain check refuses far less at any control rate
    "1/s": (0.0, 1e5),  # a damping or an integral gain
    "s": (0.0, MAX_DURATION_S),
    "N": (0.0, 1e6),
    "m": (0.0, MAX_OFFSET_M),
    "rad": (0.0, 2.0 * math.pi),
    "-": (0.0, 1e6),  # weights and ratios
}
#: The range of other numbers by the attribute (or element) that holds them:
#: (low, high, unit).
NAMED_RANGES = {
    "duration": (0.0, MAX_DURATION_S, "s"),
    "startTime": (0.0, MAX_DURATION_S, "s"),
    "lengthScale": (0.0, MAX_DURATION_S, "s"),
    "maxVelocity": (0.0, 1e3, "m/s or rad/s"),
    "maxAcceleration": (0.0, 1e5, "m/s² or rad/s²"),
    "des": (-MAX_JOINT_VALUE, MAX_JOINT_VALUE, "rad or m"),
    "weight": (0.0, 1e6, ""),
    "<weights>": (0.0, 1e6, ""),
    "x": (-MAX_POSITION_M, MAX_POSITION_M, "m"),
    "y": (-MAX_POSITION_M, MAX_POSITION_M, "m"),
    "z": (-MAX_POSITION_M, MAX_POSITION_M, "m"),
}

# ASCII digits only: Python's \d also matches other scripts' digits ("６０").
_NUMBER_RE = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_INT_RE = re.compile(r"[+-]?[0-9]+\Z")


def _fmt(values) -> str:
    return "(" + ", ".join(f"{v + 0.0:g}" for v in values) + ")"


class _ValueReader:
    """Parses the values of the elements of one ``<task>``."""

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

    def refuse_unknown_attribute(self, element, key: str, value: str, choices) -> None:
        """Refuses attribute ``key`` of ``element``, naming the closest valid one and every
        valid one (``choices``); a legacy OCRA attribute (:data:`IGNORED_ATTRIBUTES`) is
        ignored with a warning instead.

        Raises:
            TaskSetError: for an attribute neither valid nor legacy.
        """
        choices = tuple(choices)
        if key in IGNORED_ATTRIBUTES:
            self.warn(f'OCRA\'s <{element.tag}> attribute {key}="{value}" ignored', element)
            return
        raise self.error(
            f'unknown <{element.tag}> attribute {key}="{value}"{did_you_mean(key, choices)}; '
            f"valid: {', '.join(choices) or 'none'}",
            element,
        )

    def warn_unused(self, element, task_type: str) -> None:
        """Warns that ``element`` means nothing for a ``task_type`` task."""
        self.warn(f"<{element.tag}> is not used by {task_type} tasks; ignored", element)

    # -- scalars -----------------------------------------------------------

    def number(self, text: str, what: str, element, bounds=None) -> float:
        """A finite ASCII decimal number within its physical range.

        Args:
            text: What the file says.
            what: The attribute or element, e.g. ``"<params> kp"`` (for messages;
                its last word also finds the range in :data:`NAMED_RANGES`).
            element: The element (for its line).
            bounds: (low, high, unit) of the range; None: the range of ``what``'s
                last word in :data:`NAMED_RANGES`, else ±:data:`MAX_MAGNITUDE`.
        """
        stripped = text.strip()
        if not _NUMBER_RE.match(stripped):
            raise self.error(f"{what}: {text!r} is not a number", element)
        value = float(stripped)
        if not math.isfinite(value):
            raise self.error(f"{what}: {text!r} is not a finite number", element)
        if bounds is None:
            bounds = NAMED_RANGES.get(what.split()[-1], (-MAX_MAGNITUDE, MAX_MAGNITUDE, ""))
            if bounds[0] == 0.0 and value < 0.0:
                return value  # a named range from 0: its reader refuses the sign itself
        return self.within(value, text, what, element, bounds)

    def within(self, value: float, text: str, what: str, element, bounds) -> float:
        """``value`` when it lies in ``bounds`` = (low, high, unit); else an error naming
        the range."""
        low, high, unit = bounds
        if not low <= value <= high:
            raise self.error(
                f"{what}={text.strip()!r} is outside its range [{low:g}, {high:g}]"
                + (f" {unit}" if unit else ""),
                element,
            )
        return value

    def numbers(self, text: str, what: str, element) -> list[float]:
        return [self.number(t, what, element) for t in text.split()]

    def nonnegative(self, text: str, what: str, element) -> float:
        """A number of attribute ``what`` (e.g. ``"<params> kp"``) that must be ≥ 0
        (and lie in its range: :meth:`number`)."""
        value = self.number(text, what, element)
        if value < 0:
            raise self.error(f"{what}={text!r} must be ≥ 0", element)
        return value

    def integer(self, text: str, what: str, element) -> int:
        stripped = text.strip()
        if not _INT_RE.match(stripped) or len(stripped) > 12:
            if _INT_RE.match(stripped):
                raise self.error(
                    f"{what}={stripped!r} is outside its range [0, {MAX_INTEGER}]", element
                )
            raise self.error(f"{what}: {text!r} is not an integer", element)
        value = int(stripped)
        if value < 0:
            raise self.error(f"{what}: {text!r} must be ≥ 0", element)
        if value > MAX_INTEGER:
            raise self.error(
                f"{what}={stripped!r} is outside its range [0, {MAX_INTEGER}]", element
            )
        return value

    def attribute_numbers(
        self, attrs: dict, keys, element, missing: float, bounds=None
    ) -> list[float]:
        """The numbers of attributes ``keys`` of ``element``, in that order.

        An absent key is ``missing``, except an absent quaternion component
        (``qw qx qy qz``) when another one is given: that is the identity's
        (qw 1, the others 0). ``bounds``: key → (low, high, unit) of those keys
        with a range of their own (the others: :meth:`number`'s).
        """
        any_quat = any(k in attrs for k in _QUAT_KEYS)
        bounds = bounds or {}
        values = []
        for key in keys:
            if key in attrs:
                values.append(
                    self.number(attrs[key], f"<{element.tag}> {key}", element, bounds.get(key))
                )
            elif key in _QUAT_KEYS and any_quat:
                values.append(1.0 if key == "qw" else 0.0)
            else:
                values.append(missing)
        return values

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

    def value_text(self, element, attrs: dict) -> str:
        """Text of an element that gives its values either as text or as the
        attributes ``attrs``, never both."""
        text = self.text_of(element)
        if text and attrs:
            raise self.error(
                f"<{element.tag}> gives both text and attributes; use one of them", element
            )
        return text

    def unit_quaternion(self, q, what: str, element) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        scale = float(np.max(np.abs(q)))
        norm = scale * float(np.linalg.norm(q / scale)) if scale > 0 else 0.0
        if norm < 1e-12:
            raise self.error(
                f"{what}: the quaternion (w, x, y, z) = {_fmt(q)} is zero; "
                "the identity is (1, 0, 0, 0)",
                element,
            )
        low, high = QUAT_NORM_RANGE
        if not low <= norm <= high:
            raise self.error(
                f"{what}: quaternion (w, x, y, z) = {_fmt(q)} has norm {norm:.6g}, far from 1 "
                f"(accepted, and normalized: [{low:g}, {high:g}]); the identity is (1, 0, 0, 0)",
                element,
            )
        if abs(norm - 1.0) > _QUAT_NORM_TOL:
            self.warn(
                f"{what}: quaternion (w, x, y, z) = {_fmt(q)} has norm {norm:.6g}; normalized",
                element,
            )
        return q / norm

    # -- elements ----------------------------------------------------------

    def read_params(self, params_el, rules: XmlRules, type_name: str) -> tuple[dict, dict]:
        """The ``<params>`` attributes a type accepts, read by kind, keyed by field name.

        Returns:
            (values, lines): field → value and field → line.
        """
        values: dict = {}
        lines: dict = {}
        if params_el is None:
            return values, lines
        for key, text in params_el.attrib.items():
            param = rules.params.get(key)
            if param is None:
                self.refuse_unknown_attribute(params_el, key, text, rules.params)
                continue
            what = f"<params> {key}"
            kind = param.kind
            bounds = _param_bounds(param)
            unbounded = (-math.inf, math.inf, "")
            if kind is ParamKind.NONNEGATIVE:
                value = self.number(text, what, params_el, unbounded)
                if value < 0:
                    raise self.error(f"{what}={text!r} must be ≥ 0", params_el)
                value = self.within(value, text, what, params_el, bounds)
            elif kind is ParamKind.POSITIVE:
                value = self.number(text, what, params_el, unbounded)
                if value <= 0:
                    raise self.error(f"{what}={text!r} must be > 0", params_el)
                value = self.within(value, text, what, params_el, bounds)
            elif kind is ParamKind.REAL:
                value = self.number(text, what, params_el, bounds)
            elif kind is ParamKind.INTEGER:
                value = self.integer(text, what, params_el)
            elif kind is ParamKind.AXES:
                value = self.read_axes(text, params_el)
            elif kind is ParamKind.BOOL:
                value = self.flag(text, what, params_el)
            else:
                value = text.strip()
                if value not in param.choices:
                    raise self.error(
                        f"{what}={text!r}: valid choices are {', '.join(param.choices)}", params_el
                    )
            field_name = param.field or key
            values[field_name] = value
            lines[field_name] = params_el.sourceline
        return values, lines

    def flag(self, text: str, what: str, element) -> bool:
        word = text.strip().lower()
        if word not in ("true", "false", "1", "0"):
            raise self.error(f"{what}={text!r}: expected true or false", element)
        return word in ("true", "1")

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
        legacy = [u for u in unknown if u.upper() in IGNORED_AXIS_LETTERS]
        unknown = [u for u in unknown if u.upper() not in IGNORED_AXIS_LETTERS]
        if unknown:
            letters = ", ".join(repr(u) for u in unknown)
            raise self.error(
                f"<params> axes={text!r}: {letters} not an axis; valid letters: X, Y, Z (any "
                "case and order, e.g. 'XYZ' or 'XY')",
                element,
            )
        if legacy:
            self.warn(
                f"<params> axes={text!r}: OCRA's {', '.join(repr(u) for u in legacy)} ignored "
                "(not an ocra_drake axis)",
                element,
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
                self.refuse_unknown_attribute(element, key, value, (*_POS_KEYS, *_QUAT_KEYS))
        text = self.value_text(element, given)
        offset_bounds = (-MAX_OFFSET_M, MAX_OFFSET_M, "m (an offset from the segment's frame)")
        if given:
            position = self.attribute_numbers(
                given, _POS_KEYS, element, 0.0, dict.fromkeys(_POS_KEYS, offset_bounds)
            )
            quaternion = None
            if any(k in given for k in _QUAT_KEYS):
                quaternion = self.attribute_numbers(
                    given, _QUAT_KEYS, element, 0.0, dict.fromkeys(_QUAT_KEYS, _ANY)
                )
        elif text:
            values = [self.number(t, f"<{tag}>", element, _ANY) for t in text.split()]
            for value in values[:3]:
                if abs(value) > MAX_OFFSET_M:
                    raise self.error(
                        f"<{tag}> position {_fmt(values[:3])} is outside its range "
                        f"[{-MAX_OFFSET_M:g}, {MAX_OFFSET_M:g}] m per coordinate (an offset "
                        "from the segment's frame)",
                        element,
                    )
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

    def read_desired(self, element, form: DesiredForm, type_name: str) -> Desired:
        relative = False
        attrs = dict(element.attrib)
        if "relative" in attrs:
            relative = self.flag(attrs.pop("relative"), "<desired> relative", element)
        if relative and not form.relative:
            raise self.error(
                f'<desired relative="true"> is not supported for {type_name} tasks; it applies '
                "to positions and joint values",
                element,
            )
        text = self.value_text(element, attrs)
        if form.keys is None:
            if attrs:
                raise self.error(
                    f"<desired> of a {type_name} task gives its values as text "
                    f"(one per joint), not attributes ({', '.join(attrs)})",
                    element,
                )
            values = [
                self.number(
                    t, "<desired>", element, (-MAX_JOINT_VALUE, MAX_JOINT_VALUE, "rad or m")
                )
                for t in text.split()
            ]
            if not values:
                raise self.error("<desired> is empty; give one value per joint", element)
            return Desired(np.asarray(values, dtype=float), relative)

        keys = form.keys
        expected = form.description
        if attrs:
            for key in list(attrs):
                if key not in keys:
                    self.refuse_unknown_attribute(element, key, attrs.pop(key), (*keys, "relative"))
            if not attrs:
                raise self.error(
                    f"<desired> gives none of {', '.join(keys)}; expected text of {expected} "
                    "numbers or attributes",
                    element,
                )
            is_position = form in (POSITION, POSE)
            generic = (-MAX_MAGNITUDE, MAX_MAGNITUDE, "")
            position_bounds = (-MAX_POSITION_M, MAX_POSITION_M, "m") if is_position else generic
            values = self.attribute_numbers(
                attrs,
                keys,
                element,
                math.nan,
                {**dict.fromkeys(_QUAT_KEYS, _ANY), **dict.fromkeys(_POS_KEYS, position_bounds)},
            )
        elif text:
            values = [self.number(t, "<desired>", element, _ANY) for t in text.split()]
            if len(values) not in form.valid_counts:
                raise self.error(
                    f"<desired> has {len(values)} numbers; a {type_name} task expects {expected}",
                    element,
                )
            positions = values[:3] if form in (POSITION, POSE) else []
            if any(abs(v) > MAX_MAGNITUDE for v in values[: len(values) - 4 * form.quaternion]):
                raise self.error(
                    f"<desired> {_fmt(values)} is outside its range [{-MAX_MAGNITUDE:g}, "
                    f"{MAX_MAGNITUDE:g}]",
                    element,
                )
            if any(abs(v) > MAX_POSITION_M for v in positions):
                raise self.error(
                    f"<desired> position {_fmt(positions)} is outside its range "
                    f"[{-MAX_POSITION_M:g}, {MAX_POSITION_M:g}] m per coordinate",
                    element,
                )
        else:
            raise self.error(
                f"<desired> is empty; expected {expected} numbers or attributes", element
            )
        values = np.asarray(values, dtype=float)
        if form.quaternion and not np.isnan(values[-4:]).any():
            values[-4:] = self.unit_quaternion(values[-4:], "<desired>", element)
        return Desired(values, relative)


def _param_bounds(param) -> tuple[float, float, str]:
    """(low, high, unit) of a ``<params>`` number: by its unit (:data:`UNIT_RANGES`),
    else ±:data:`MAX_MAGNITUDE`."""
    low, high = UNIT_RANGES.get(param.unit, (-MAX_MAGNITUDE, MAX_MAGNITUDE))
    return low, high, param.unit if param.unit not in ("", "-") else ""

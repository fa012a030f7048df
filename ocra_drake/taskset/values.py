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
from ocra_drake.registry import DesiredForm, ParamKind, XmlRules
from ocra_drake.taskset.spec import Desired, Offset

_QUAT_KEYS = ("qw", "qx", "qy", "qz")
_POS_KEYS = ("x", "y", "z")

#: Quaternions whose norm differs from 1 by more than this get a warning.
_QUAT_NORM_TOL = 1e-4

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

    def warn_unknown_attribute(self, element, key: str, value: str, known: str = "") -> None:
        """Warns that attribute ``key`` of ``element`` is ignored; ``known``
        (e.g. ``"known: x, y, z"``) is added in parentheses."""
        suffix = f" ({known})" if known else ""
        self.warn(f'unknown <{element.tag}> attribute {key}="{value}" ignored{suffix}', element)

    def warn_unused(self, element, task_type: str) -> None:
        """Warns that ``element`` means nothing for a ``task_type`` task."""
        self.warn(f"<{element.tag}> is not used by {task_type} tasks; ignored", element)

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

    def nonnegative(self, text: str, what: str, element) -> float:
        """A number of attribute ``what`` (e.g. ``"<params> kp"``) that must be ≥ 0."""
        value = self.number(text, what, element)
        if value < 0:
            raise self.error(f"{what}={text!r} must be ≥ 0", element)
        return value

    def integer(self, text: str, what: str, element) -> int:
        stripped = text.strip()
        if not _INT_RE.match(stripped):
            raise self.error(f"{what}: {text!r} is not an integer", element)
        value = int(stripped)
        if value < 0:
            raise self.error(f"{what}: {text!r} must be ≥ 0", element)
        return value

    def attribute_numbers(self, attrs: dict, keys, element, missing: float) -> list[float]:
        """The numbers of attributes ``keys`` of ``element``, in that order.

        An absent key is ``missing``, except an absent quaternion component
        (``qw qx qy qz``) when another one is given: that is the identity's
        (qw 1, the others 0).
        """
        any_quat = any(k in attrs for k in _QUAT_KEYS)
        values = []
        for key in keys:
            if key in attrs:
                values.append(self.number(attrs[key], f"<{element.tag}> {key}", element))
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
        known = ", ".join(rules.params) or "none"
        for key, text in params_el.attrib.items():
            param = rules.params.get(key)
            if param is None:
                self.warn(
                    f'unknown parameter {key}="{text}" ignored (known for {type_name}: {known})',
                    params_el,
                )
                continue
            what = f"<params> {key}"
            kind = param.kind
            if kind is ParamKind.NONNEGATIVE:
                value = self.nonnegative(text, what, params_el)
            elif kind is ParamKind.POSITIVE:
                value = self.number(text, what, params_el)
                if value <= 0:
                    raise self.error(f"{what}={text!r} must be > 0", params_el)
            elif kind is ParamKind.REAL:
                value = self.number(text, what, params_el)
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
                self.warn_unknown_attribute(element, key, value, "known: x, y, z, qw, qx, qy, qz")
        text = self.value_text(element, given)
        if given:
            position = self.attribute_numbers(given, _POS_KEYS, element, 0.0)
            quaternion = None
            if any(k in given for k in _QUAT_KEYS):
                quaternion = self.attribute_numbers(given, _QUAT_KEYS, element, 0.0)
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
            values = self.numbers(text, "<desired>", element)
            if not values:
                raise self.error("<desired> is empty; give one value per joint", element)
            return Desired(np.asarray(values, dtype=float), relative)

        keys = form.keys
        expected = form.description
        if attrs:
            for key in list(attrs):
                if key not in keys:
                    self.warn_unknown_attribute(
                        element,
                        key,
                        attrs.pop(key),
                        f"known for {type_name}: {', '.join((*keys, 'relative'))}",
                    )
            if not attrs:
                raise self.error(
                    f"<desired> gives none of {', '.join(keys)}; expected text of {expected} "
                    "numbers or attributes",
                    element,
                )
            values = self.attribute_numbers(attrs, keys, element, math.nan)
        elif text:
            values = self.numbers(text, "<desired>", element)
            if len(values) not in form.valid_counts:
                raise self.error(
                    f"<desired> has {len(values)} numbers; a {type_name} task expects {expected}",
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

"""The base of every task, contact and constraint configuration.

A configuration is a frozen dataclass whose fields carry units in their
docs, have defaults, and are checked when the object is made: a bad value
raises :class:`~ocra_drake.exceptions.ConfigError` naming the field, the
value and the valid range, and the file and line when the configuration was
read from a task set (:attr:`EntryConfig.source`). Each type's module
defines its own configuration (see :mod:`ocra_drake.registry`).

Sequences given to a configuration (lists, arrays) are stored as tuples of
floats, so that configurations compare and print as values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ocra_drake.exceptions import ConfigError, InvalidInputError

#: Largest weight a task may have. Task weights are relative; above this the
#: QP's cost overflows what the solvers take (the controller also scales).
MAX_WEIGHT = 1e6


@dataclass(frozen=True)
class SourceLocation:
    """Where an element was read: file path and 1-based line."""

    file: str
    line: int | None = None

    def __str__(self) -> str:
        return f"{self.file}:{self.line}" if self.line is not None else self.file


@dataclass(frozen=True, kw_only=True)
class EntryConfig:
    """Fields every task, contact and constraint configuration has.

    Attributes:
        name: Unique name in the controller (also the system's name and the
            suffix of its ports).
        source: Where it was read from (file and line), or None when built
            in Python; error messages name it.
        lines: Lines of individual fields in the file (field → line), for
            messages that point at the element that set the field.
    """

    name: str
    source: SourceLocation | None = field(default=None, compare=False, repr=False)
    lines: Mapping[str, int] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise self.fail("name", f"name={self.name!r}: expected a non-empty string")
        self.validate()

    def validate(self) -> None:
        """Checks every field (subclasses extend it and call ``super().validate()``)."""

    # ----- helpers for subclasses ------------------------------------------------------------
    def fail(self, field_name: str | None, reason: str) -> ConfigError:
        """The error for a bad field, located at its line when it was read from a file."""
        source = self.source
        line = None
        if source is not None:
            line = self.lines.get(field_name, source.line) if field_name else source.line
        return ConfigError(
            reason,
            file=None if source is None else source.file,
            line=line,
            task=self.name if isinstance(self.name, str) else None,
            field=field_name,
        )

    def _set(self, name: str, value) -> None:
        object.__setattr__(self, name, value)

    def normalize_rows(
        self,
        field_name: str,
        *,
        minimum: float = 0.0,
        strict: bool = False,
        maximum: float = math.inf,
        allow_none: bool = False,
        unit: str = "",
    ) -> None:
        """Stores a scalar or per-row field as a float or a tuple of floats, checked.

        Args:
            field_name: The field.
            minimum: Smallest valid value (exclusive when ``strict``).
            maximum: Largest valid value.
            allow_none: Whether None is valid (a default computed elsewhere).
            unit: For the message.
        """
        value = getattr(self, field_name)
        if value is None:
            if allow_none:
                return
            raise self.fail(field_name, f"{field_name} is required{_unit(unit)}")
        try:
            array = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise self.fail(field_name, f"{field_name}={value!r}: expected numbers") from None
        if array.size == 0:
            raise self.fail(field_name, f"{field_name}={value!r}: expected at least one value")
        low_ok = array > minimum if strict else array >= minimum
        if not (np.all(np.isfinite(array)) and np.all(low_ok) and np.all(array <= maximum)):
            relation = ">" if strict else ">="
            upper = f" and <= {maximum:g}" if math.isfinite(maximum) else ""
            raise self.fail(
                field_name,
                f"{field_name}={value!r}: must be finite, {relation} {minimum:g}{upper}"
                f"{_unit(unit)}",
            )
        self._set(field_name, float(array[0]) if np.ndim(value) == 0 else tuple(array.tolist()))

    def normalize_vector(self, field_name: str, size: int | None = None, *, nan_ok=False) -> None:
        """Stores an optional vector field as a tuple of floats (finite; NaN if ``nan_ok``)."""
        value = getattr(self, field_name)
        if value is None:
            return
        try:
            array = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise self.fail(field_name, f"{field_name}={value!r}: expected numbers") from None
        if size is not None and array.size != size:
            raise self.fail(field_name, f"{field_name}={value!r}: expected {size} values")
        bad = np.isinf(array) if nan_ok else ~np.isfinite(array)
        if np.any(bad):
            raise self.fail(field_name, f"{field_name}={value!r}: values must be finite")
        self._set(field_name, tuple(array.tolist()))

    def normalize_quaternion(self, field_name: str) -> None:
        """Stores an optional (w, x, y, z) quaternion field normalized, refusing one whose
        norm is outside [0.5, 2] (zero, non-finite, a typo or an overflow)."""
        value = getattr(self, field_name)
        if value is None:
            return
        self.normalize_vector(field_name, 4)
        q = np.asarray(getattr(self, field_name))
        with np.errstate(over="ignore"):
            scale = np.max(np.abs(q))
            norm = scale * np.linalg.norm(q / scale) if scale > 0 else 0.0
        if not (np.isfinite(norm) and norm > 1e-9):
            raise self.fail(
                field_name,
                f"{field_name}={value!r}: not a usable rotation (norm {norm:g}); "
                "the identity is (1, 0, 0, 0) in (w, x, y, z) order",
            )
        if not 0.5 <= norm <= 2.0:
            raise self.fail(
                field_name,
                f"{field_name}={value!r}: a quaternion of norm {norm:.6g}, far from 1 "
                "(accepted, and normalized: [0.5, 2]; normalizing this one would give "
                "another rotation than meant); the identity is (1, 0, 0, 0) in (w, x, y, z) "
                "order",
            )
        self._set(field_name, tuple((q / norm).tolist()))


def config_of(owner: str, Config: type, config, fields: Mapping) -> EntryConfig:
    """The configuration a system is built from: ``config``, or ``Config(**fields)``.

    Raises:
        InvalidInputError: when both are given, or ``config`` is not a ``Config``.
    """
    if config is None:
        return Config(**fields)
    if fields:
        raise InvalidInputError(
            f"{owner}: give either config= or its fields, not both "
            f"(got config and {sorted(fields)})"
        )
    if not isinstance(config, Config):
        raise InvalidInputError(f"{owner}: config={config!r}: expected a {Config.__name__}")
    return config


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def rows_of(value, size: int) -> np.ndarray:
    """A scalar or per-row configuration value as an (size,) array."""
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.size == 1:
        return np.full(size, float(array[0]))
    return array.copy()


@dataclass(frozen=True)
class JointSetting:
    """One joint of a posture-style task, by name or by index, with its own values.

    Exactly one of ``name`` and ``index`` is set. ``index`` counts the robot's
    actuated joints in actuator order (the controller's τ order, listed with
    their indices by ``python -m ocra_drake.taskset``). For iCub this is not
    the order of OCRA's 25-joint iCub, where indices 0-2 were the torso.

    Attributes:
        name: Joint name.
        index: Actuated-joint index.
        desired: This joint's desired value (rad, or N·m for a torque task), or None.
        weight: This joint's weight, or None.
    """

    name: str | None = None
    index: int | None = None
    desired: float | None = None
    weight: float | None = None

    @property
    def label(self) -> str:
        return self.name if self.name is not None else f"#{self.index}"


def resolve_joints(config: EntryConfig, joints, model, field_name: str = "joints") -> np.ndarray:
    """τ indices of a tuple of :class:`JointSetting` (or joint names/indices).

    Raises:
        ConfigError: for an unknown name, an index out of range or a repeat,
            naming the valid joints.
    """
    names = model.actuated_joint_names
    listing = ", ".join(f"{i}: {n}" for i, n in enumerate(names))
    indices = []
    for joint in joints:
        if isinstance(joint, str):
            joint = JointSetting(name=joint)
        elif isinstance(joint, (int, np.integer)):
            joint = JointSetting(index=int(joint))
        if joint.name is not None:
            if joint.name not in names:
                raise config.fail(
                    field_name, f"unknown joint {joint.name!r}; joints (index: name): {listing}"
                )
            index = names.index(joint.name)
        else:
            index = joint.index
            if not 0 <= index < len(names):
                raise config.fail(
                    field_name,
                    f"joint index {index} out of range 0..{len(names) - 1}; joints (index: name): "
                    f"{listing}",
                )
        if index in indices:
            raise config.fail(field_name, f"joint {names[index]!r} (index {index}) is listed twice")
        indices.append(index)
    return np.array(indices, dtype=int)


def as_joint_settings(config: EntryConfig, field_name: str) -> None:
    """Stores a joints field (names, indices or JointSetting) as a tuple of JointSetting."""
    value = getattr(config, field_name)
    settings = []
    for joint in value:
        if isinstance(joint, str):
            joint = JointSetting(name=joint)
        elif isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
            joint = JointSetting(index=int(joint))
        elif not isinstance(joint, JointSetting):
            raise config.fail(
                field_name, f"{field_name}: {joint!r} is not a joint name, index or JointSetting"
            )
        if (joint.name is None) == (joint.index is None):
            raise config.fail(field_name, f"{field_name}: {joint!r}: give a name or an index")
        for attribute in ("desired", "weight"):
            v = getattr(joint, attribute)
            if v is not None and not math.isfinite(v):
                raise config.fail(
                    field_name, f"joint {joint.label}: {attribute}={v!r} must be finite"
                )
        if joint.weight is not None and joint.weight < 0:
            raise config.fail(
                field_name, f"joint {joint.label}: weight={joint.weight!r} must be >= 0"
            )
        settings.append(joint)
    config._set(field_name, tuple(settings))

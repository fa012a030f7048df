"""A task's ``<trajectory>`` element (an ocra_drake extension), read into a TrajectorySpec.

:class:`_TrajectoryReader` adds :meth:`~_TrajectoryReader.read_trajectory`
to the value reader: the ``<trajectory>`` attributes, its ``<waypoint>``
children (values in the task's ``<desired>`` form), the timing rules of
each kind and the value kind the task's type can take. The format is
described in ``docs/taskset_format.md`` ("Trajectories"); the systems are built by
:mod:`ocra_drake.taskset.trajectories`.
"""

from __future__ import annotations

import math

import numpy as np

from ocra_drake import registry
from ocra_drake.registry import DesiredForm, TrajectoryKind, TrajectoryOption, TypeInfo
from ocra_drake.tasks.base import AccelerationTerm
from ocra_drake.taskset.spec import SourceLocation, TrajectorySpec, WaypointSpec
from ocra_drake.taskset.values import _ValueReader
from ocra_drake.trajectories.base import Termination

#: Attributes every ``<trajectory>`` takes.
_COMMON_ATTRIBUTES = (
    "type",
    "termination",
    "relative",
    "duration",
    "maxVelocity",
    "maxAcceleration",
    "startTime",
)
#: ``<waypoint>`` attributes other than the values.
_WAYPOINT_ATTRIBUTES = ("duration", "relative")


def trajectory_target(info: TypeInfo) -> tuple[str, int | None] | None:
    """``(kind, value size)`` of the reference a ``<trajectory>`` can feed for a type:
    kind "vector", "orientation" or "pose"; the size is None when it is the task's
    joint count. None for a type with no [value; rate; acceleration] reference (a
    contact, a torque or a force task)."""
    term = getattr(info.system, "Term", None)
    if not (isinstance(term, type) and issubclass(term, AccelerationTerm)):
        return None
    value, rate = getattr(term, "value_size", None), getattr(term, "rate_size", None)
    if value is None or rate is None:
        return "vector", None
    if value == rate:
        return "vector", int(value)
    return {(4, 3): ("orientation", 4), (7, 6): ("pose", 7)}.get((value, rate))


def rate_size(kind: str, size: int | None) -> int | None:
    """The rate size of a value kind (None: not known before the robot is)."""
    return {"orientation": 3, "pose": 6}.get(kind, size)


class _TrajectoryReader(_ValueReader):
    """Adds ``<trajectory>`` to :class:`_ValueReader`."""

    def read_trajectory(
        self, element, info: TypeInfo, target: tuple[str, int | None], size: int | None
    ) -> TrajectorySpec:
        """The spec of a ``<trajectory>`` of a task of type ``info``.

        Args:
            element: The ``<trajectory>`` element.
            info: The task's type.
            target: Its :func:`trajectory_target`.
            size: The task's value size when the target's is the joint count
                and the joints are listed, else None.
        """
        kind, value_size = target
        if value_size is None:
            value_size = size
        attrs = dict(element.attrib)
        type_text = attrs.pop("type", "").strip()
        valid = ", ".join(k.name for k in registry.trajectory_kinds())
        if not type_text:
            raise self.error(
                f'<trajectory> without a type: add type="..."; valid types are {valid}', element
            )
        rules = registry.trajectory_kind(type_text)
        if rules is None:
            raise self.error(
                f"unknown trajectory type {type_text!r}; valid types are {valid} "
                "(case does not matter)",
                element,
            )
        trajectory_type = rules.name
        termination = Termination.STOP
        if "termination" in attrs:
            text = attrs.pop("termination")
            words = {t.value: t for t in Termination}
            termination = words.get(text.strip().lower())
            if termination is None:
                raise self.error(
                    f"<trajectory> termination={text!r}: valid terminations are {', '.join(words)}",
                    element,
                )
        relative = False
        if "relative" in attrs:
            relative = self.flag(attrs.pop("relative"), "<trajectory> relative", element)
        duration = None
        if "duration" in attrs:
            duration = self._positive(attrs.pop("duration"), "<trajectory> duration", element)
        rates = rate_size(kind, value_size)
        limits = {}
        for key in ("maxVelocity", "maxAcceleration"):
            if key in attrs:
                limits[key] = self._limits(attrs.pop(key), key, rates, kind, element)
        start_time = None
        if "startTime" in attrs:
            text = attrs.pop("startTime")
            start_time = self.number(text, "<trajectory> startTime", element)
            if start_time < 0:
                raise self.error(f"<trajectory> startTime={text!r} must be ≥ 0 (s)", element)
        options = {}
        for key, text in attrs.items():
            option = rules.options.get(key)
            if option is None:
                self.refuse_unknown_attribute(
                    element, key, text, (*_COMMON_ATTRIBUTES, *rules.options)
                )
                continue
            value = self._option(text, key, option, element)
            if kind != "vector" and option.vector_only is not None and value == option.vector_only:
                raise self.error(
                    f'<trajectory> {key}="{text.strip()}" needs a position or joint task (this '
                    f"task's value is an {kind}){option.why}",
                    element,
                )
            options[option.keyword] = value

        pairs = self._waypoints(element, info, value_size, relative)
        self._check_timing(trajectory_type, rules, pairs, duration, limits, termination, element)
        waypoints = [spec for spec, _ in pairs]
        return TrajectorySpec(
            type=trajectory_type,
            kind=kind,
            waypoints=tuple(waypoints),
            termination=termination,
            duration=duration,
            max_velocity=limits.get("maxVelocity"),
            max_acceleration=limits.get("maxAcceleration"),
            start_time=start_time,
            options=options,
            source=SourceLocation(self.file, element.sourceline),
        )

    # -- attributes --------------------------------------------------------

    def _positive(self, text: str, what: str, element) -> float:
        value = self.number(text, what, element)
        if value <= 0:
            raise self.error(f"{what}={text!r} must be > 0", element)
        return value

    def _limits(self, text: str, key: str, rates: int | None, kind: str, element) -> np.ndarray:
        what = f"<trajectory> {key}"
        values = [self._positive(word, what, element) for word in text.split()]
        units = "m/s or rad/s" if key == "maxVelocity" else "m/s² or rad/s²"
        if not values:
            raise self.error(f"{what} is empty; give one limit for all coordinates", element)
        if len(values) != 1 and rates is not None and len(values) != rates:
            per = {
                "pose": " (x y z in m, then the three rotation axes in rad)",
                "orientation": " (the three world rotation axes)",
            }.get(kind, "")
            raise self.error(
                f"{what} has {len(values)} numbers; give one for all coordinates or {rates}, "
                f"one per coordinate of the task's rate{per} ({units})",
                element,
            )
        return np.asarray(values[0] if len(values) == 1 else values, dtype=float)

    def _option(self, text: str, key: str, option: TrajectoryOption, element):
        what = f"<trajectory> {key}"
        if option.read == "flag":
            return self.flag(text, what, element)
        if option.read == "positive":
            return self._positive(text, what, element)
        word = text.strip()
        if word not in option.read:
            raise self.error(
                f"{what}={text!r}: valid choices are {', '.join(option.read)}", element
            )
        return word

    # -- waypoints ---------------------------------------------------------

    def _waypoints(self, element, info, size, relative) -> list[tuple[WaypointSpec, object]]:
        """(spec, element) of each ``<waypoint>``."""
        for text, where in [(element.text, element), *((c.tail, c) for c in element)]:
            if (text or "").strip():
                raise self.error(
                    f"<trajectory> holds <waypoint> elements, not text ({text.strip()[:40]!r})",
                    where,
                )
        form = info.xml.desired or DesiredForm(None, description="one value per joint")
        waypoints = []
        for child in element:
            if not isinstance(child.tag, str):
                continue
            if child.tag != "waypoint":
                self.warn(
                    f"unknown element <{child.tag}> in <trajectory> ignored (expected <waypoint>)",
                    child,
                )
                continue
            waypoints.append((self._waypoint(child, form, info.name, size, relative), child))
        if not waypoints:
            raise self.error(
                "<trajectory> has no <waypoint>: give at least one (the trajectory starts from "
                "the task's value at the start of the run)",
                element,
            )
        return waypoints

    def _waypoint(self, element, form: DesiredForm, type_name: str, size, relative):
        attrs = dict(element.attrib)
        duration = None
        if "duration" in attrs:
            duration = self._positive(attrs.pop("duration"), "<waypoint> duration", element)
        if "relative" in attrs:
            relative = self.flag(attrs.pop("relative"), "<waypoint> relative", element)
        text = self.value_text(element, attrs)
        if form.keys is None:
            if attrs:
                raise self.error(
                    f"<waypoint> of a {type_name} task gives its values as text "
                    f"(one per joint), not attributes ({', '.join(attrs)})",
                    element,
                )
            values = self.numbers(text, "<waypoint>", element)
            if values and size is not None and len(values) != size:
                raise self.error(
                    f"<waypoint> has {len(values)} numbers; this {type_name} task has {size} "
                    "joints: give one value per joint (or none: the start value)",
                    element,
                )
            values = np.asarray(values, dtype=float)
        else:
            keys = form.keys
            for key in list(attrs):
                if key not in keys:
                    self.refuse_unknown_attribute(
                        element, key, attrs.pop(key), (*keys, *_WAYPOINT_ATTRIBUTES)
                    )
            if attrs:
                values = self.attribute_numbers(attrs, keys, element, math.nan)
            elif text:
                values = self.numbers(text, "<waypoint>", element)
                if len(values) not in form.valid_counts:
                    raise self.error(
                        f"<waypoint> has {len(values)} numbers; a {type_name} task expects "
                        f"{form.description} (or attributes {' '.join(keys)})",
                        element,
                    )
            else:
                values = [math.nan] * len(keys)
            values = np.asarray(values, dtype=float)
            if form.quaternion and not np.isnan(values[-4:]).any():
                values[-4:] = self.unit_quaternion(values[-4:], "<waypoint>", element)
        return WaypointSpec(values, bool(relative), duration, element.sourceline)

    # -- timing ------------------------------------------------------------

    def _check_timing(
        self, trajectory_type, rules: TrajectoryKind, pairs, duration, limits, termination, element
    ):
        own = [child for spec, child in pairs if spec.duration is not None]
        without = [child for spec, child in pairs if spec.duration is None]
        timed = duration is not None or bool(own)
        note = f" ({rules.note})" if rules.note else ""
        if timed and not rules.durations:
            where = own[0] if own else element
            raise self.error(
                f"a {trajectory_type} trajectory takes no duration{note}: give maxVelocity "
                "and maxAcceleration on <trajectory>",
                where,
            )
        if "maxAcceleration" in limits and not rules.max_acceleration:
            raise self.error(
                f"a {trajectory_type} trajectory takes no maxAcceleration{note}", element
            )
        missing = [key for key in rules.limits_required if key not in limits]
        if missing:
            raise self.error(
                f"a {trajectory_type} trajectory needs {' and '.join(missing)} on <trajectory>"
                f"{note}",
                element,
            )
        if timed and limits:
            raise self.error(
                f"<trajectory> gives both durations and limits ({', '.join(limits)}); time it "
                "by one of them: a duration per <waypoint> (or duration= on <trajectory>), or "
                "maxVelocity/maxAcceleration",
                element,
            )
        if not timed and not limits:
            allowed = ["maxVelocity"] + (["maxAcceleration"] if rules.max_acceleration else [])
            raise self.error(
                "<trajectory> is not timed: give each <waypoint> a duration (s), or "
                f"duration= on <trajectory> for all, or {' and/or '.join(allowed)}",
                element,
            )
        if own and duration is None:
            if without:
                raise self.error(
                    "<waypoint> without a duration while others have one; give it a "
                    'duration, or a default with <trajectory duration="...">',
                    without[0],
                )
            if termination is Termination.CYCLE:
                raise self.error(
                    'termination="cycle" returns to the start value through a closing segment: '
                    'give its time with <trajectory duration="...">',
                    element,
                )

"""Checks of task specs against a robot: its frame names and joint names.

:func:`ocra_drake.taskset.reader.robot_names` gives these names for a Drake
plant. The reader checks each task as it reads it, with the lines of its
elements (:class:`_Lines`); :func:`ocra_drake.taskset.reader.validate_taskset`
checks a finished :class:`~ocra_drake.taskset.spec.TaskSet` with each task's
own line.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field

from ocra_drake import registry
from ocra_drake.exceptions import TaskSetError
from ocra_drake.registry import JointRule
from ocra_drake.taskset.spec import JointSpec, TaskSpec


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


def _close_hint(name: str, choices, none: str = "") -> str:
    """``"close matches: A, B; "`` for the choices that look like ``name``,
    else ``none``."""
    close = difflib.get_close_matches(name, choices, n=5, cutoff=0.6)
    return f"close matches: {', '.join(close)}; " if close else none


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
            hint = _close_hint(segment, valid, none="no close match; ")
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
                    hint = _close_hint(joint.name, self.joints)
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
        rule = registry.get(spec.type).xml.joints
        every_joint = rule is JointRule.ALL_WITH_OVERRIDES or (
            rule is JointRule.SELECTED_OR_ALL and not spec.joints
        )
        if every_joint:
            if spec.desired is not None and len(spec.desired.values) != n:
                raise fail(
                    self._per_joint_count(spec.type, "desired", len(spec.desired.values)),
                    lines.desired,
                )
            weights = spec.joint_weights
            if weights is not None and not spec.joints and len(weights) != n:
                raise fail(self._per_joint_count(spec.type, "weights", len(weights)), lines.weights)
            if spec.trajectory is not None:
                self._check_trajectory(spec, fail)

    def _check_trajectory(self, spec: TaskSpec, fail) -> None:
        """One value per robot joint in each waypoint and limit of a task on every joint."""
        trajectory = spec.trajectory
        n = len(self.joints)
        for waypoint in trajectory.waypoints:
            count = len(waypoint.values)
            if count and count != n:
                raise fail(self._per_joint_count(spec.type, "waypoint", count), waypoint.line)
        for key, limit in (
            ("maxVelocity", trajectory.max_velocity),
            ("maxAcceleration", trajectory.max_acceleration),
        ):
            if limit is not None and limit.ndim == 1 and limit.size != n:
                raise fail(
                    f"<trajectory> {key} has {limit.size} numbers; give one for all joints or "
                    f"one per robot joint ({n}; index: name): {self._joint_list()}",
                    trajectory.source.line,
                )

    def _per_joint_count(self, type_name: str, tag: str, count: int) -> str:
        """Why a ``<tag>`` with ``count`` numbers does not fit a task on every joint."""
        n = len(self.joints)
        return (
            f"<{tag}> has {count} numbers; a {type_name} task "
            f"needs one per robot joint ({n}; index: name): {self._joint_list()}"
        )

"""What a task-set file says, as plain dataclasses.

The XML reader (:mod:`ocra_drake.taskset.reader`) produces a :class:`TaskSet`:
for every ``<task>`` (or ``<constraint>``) element a :class:`TaskSpec`, what
the element says, and the configuration of its registered type
(:mod:`ocra_drake.registry`) made from it. The server
(:mod:`ocra_drake.server`) builds one system per configuration.

Units: positions in m, angles in rad, gains kp in 1/s², kd in 1/s, friction
margin in N.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ocra_drake import registry
from ocra_drake.config import JointSetting, SourceLocation
from ocra_drake.exceptions import TaskSetError
from ocra_drake.registry import Kind
from ocra_drake.trajectories.base import Termination

__all__ = [
    "CONTROL_RATE_RANGE_HZ",
    "MAX_DURATION_S",
    "Desired",
    "JointSpec",
    "Offset",
    "SourceLocation",
    "TaskSet",
    "TaskSpec",
    "TrajectorySpec",
    "WaypointSpec",
]

#: The control rates a task set is checked at and simulated at, Hz (the validator's
#: ``--rate`` and ``ocra_drake.sim``'s): from a slow 10 Hz loop to a 10 kHz one.
CONTROL_RATE_RANGE_HZ = (10.0, 10000.0)
#: The longest time a task set or a simulation may name (durations, start, settle and
#: transition times): a day, s.
MAX_DURATION_S = 86400.0

#: One ``<joint>`` of a posture-style task (the configuration's joint setting).
JointSpec = JointSetting


@dataclass(frozen=True)
class Offset:
    """A pose of a point/frame in its segment's frame (OCRA's ``<offset>``).

    Attributes:
        position: (3,) position in the segment frame, m.
        quaternion: (4,) unit quaternion (w, x, y, z) of the offset frame's
            orientation in the segment frame, or None when not given
            (identity).
    """

    position: np.ndarray
    quaternion: np.ndarray | None = None


@dataclass(frozen=True)
class Desired:
    """A desired value (OCRA's ``<desired>``).

    Attributes:
        values: The numbers as given, in the order of the type's desired
            form (e.g. x y z; w x y z; one per joint). Attributes that were
            not given are NaN.
        relative: True when the file says ``relative="true"`` (an ocra_drake
            extension): ``values`` is then added to the task's value at the
            start of the run, in world axes (positions) or joint space; NaN
            entries mean "no change".
    """

    values: np.ndarray
    relative: bool = False


@dataclass(frozen=True)
class WaypointSpec:
    """One ``<waypoint>`` of a ``<trajectory>``.

    Attributes:
        values: The numbers as given, in the order of the task's value (as
            its ``<desired>``: x y z; qw qx qy qz; x y z qw qx qy qz; one per
            joint); attributes that were not given are NaN (absolute: the
            start value's; relative: no change).
        relative: An offset from the task's value at the start of the run
            (world axes; for a rotation, applied in world axes).
        duration: Time to reach it from the previous waypoint (the first:
            from the start value), s; None when the trajectory is timed by
            its limits or by its own ``duration``.
        line: Line of the element.
    """

    values: np.ndarray
    relative: bool = False
    duration: float | None = None
    line: int | None = None


@dataclass(frozen=True)
class TrajectorySpec:
    """A task's ``<trajectory>`` (an ocra_drake extension): a trajectory system that
    feeds the task's reference from its value at the start through the waypoints.

    Attributes:
        type: The name of a registered trajectory kind
            (:func:`ocra_drake.registry.trajectory_kinds`).
        kind: The value kind it interpolates, from the task's type: "vector",
            "orientation" or "pose" (:mod:`ocra_drake.trajectories.spaces`).
        waypoints: The waypoints after the start value (at least one).
        termination: What happens at the end.
        duration: The ``duration`` attribute: each segment's time unless a
            waypoint gives its own (and a cycle's closing segment), s; or None.
        max_velocity: Per rate coordinate (or one for all) limit, m/s or
            rad/s, or None.
        max_acceleration: Per rate coordinate (or one for all) limit, m/s² or
            rad/s², or None.
        start_time: Absolute start time, s; None: when the run starts.
        options: The kind's own constructor keywords (``through_velocities``,
            ``path``, ``length_scale``).
        source: Where the element starts.
    """

    type: str
    kind: str
    waypoints: tuple[WaypointSpec, ...]
    termination: Termination = Termination.STOP
    duration: float | None = None
    max_velocity: np.ndarray | None = None
    max_acceleration: np.ndarray | None = None
    start_time: float | None = None
    options: Mapping[str, object] = field(default_factory=dict)
    source: SourceLocation | None = None

    @property
    def durations(self):
        """The segment durations as the trajectory systems take them: None (timed
        by the limits), one for all segments, or one per segment (a cycle's
        closing segment last)."""
        own = [w.duration for w in self.waypoints]
        if all(d is None for d in own):
            return self.duration
        durations = [self.duration if d is None else d for d in own]
        if self.termination is Termination.CYCLE:
            durations.append(self.duration)
        return tuple(durations)

    @property
    def relative(self) -> tuple[bool, ...]:
        """Each waypoint's relative flag."""
        return tuple(w.relative for w in self.waypoints)


@dataclass(frozen=True)
class TaskSpec:
    """What one ``<task>`` (or one contact, or one ``<constraint>``) element says.

    Attributes:
        name: Unique name within the task set.
        type: The registered type name (legacy names already mapped).
        source: Where the element starts.
        legacy_type: The type name as written when it was a legacy name, else None.
        element: "task" or "constraint".
        params: The ``<params>`` attributes, by configuration field name
            (e.g. ``hierarchy_level``), already read as numbers, words or flags.
        segment: Frame name (``<segment>``), or None.
        offset: Offset in the segment frame, or None.
        desired: Desired value, or None (hold the value at the start).
        joints: Posture-style joints (``<joints>``/``<joint>`` or
            ``<jointIndexes>``), as written.
        joint_weights: Per-joint weights given by ``<weights>``, or None.
        elements: Other single text elements of the type (tag → text).
        trajectory: The task's ``<trajectory>`` (an ocra_drake extension), or
            None; it is not part of the configuration:
            :func:`ocra_drake.taskset.trajectories.add_taskset_trajectories`
            builds it.
        lines: Line of the element that set each configuration field.
        warnings: Unknown or legacy parameters that were ignored, one
            message each (e.g. ``usesYarp``).
    """

    name: str
    type: str
    source: SourceLocation
    legacy_type: str | None = None
    element: str = "task"
    params: Mapping[str, object] = field(default_factory=dict)
    segment: str | None = None
    offset: Offset | None = None
    desired: Desired | None = None
    joints: tuple[JointSpec, ...] = ()
    joint_weights: np.ndarray | None = None
    elements: Mapping[str, str] = field(default_factory=dict)
    trajectory: TrajectorySpec | None = None
    lines: Mapping[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    # Shortcuts for the parameters most types share.
    @property
    def kp(self):
        return self.params.get("kp")

    @property
    def kd(self):
        return self.params.get("kd")

    @property
    def weight(self):
        return self.params.get("weight")

    @property
    def axes(self):
        return self.params.get("axes")

    @property
    def hierarchy_level(self) -> int:
        return self.params.get("hierarchy_level", 0)


@dataclass(frozen=True)
class TaskSet:
    """Every task, contact and constraint of one or more task-set files, in file order.

    Attributes:
        tasks: What each element says.
        configs: The configuration of each, in the same order (see
            :mod:`ocra_drake.registry`).
        files: The files read.
        priorities: GHC priorities the files set, {(task, under): α}: how
            much ``task`` is projected into the null space of ``under``
            (``<priority task="..." under="..." alpha="..."/>``; the
            default α follows the tasks' hierarchy levels).
        strategy: The controller's strategy the files choose with
            ``<controller strategy="wocra|hocra|ghc"/>``, or None.
        tolerances: The error each task may keep after its settle time in a
            simulation's verdict, {task: (tolerance, settle time s or None)}
            (``<tolerance task="..." error="..." settleTime="..."/>``; the unit
            is that of the task's error: m, rad, N, N·m, ...). Tasks not in it
            get their type's default (:func:`ocra_drake.sim.report.task_tolerances`).
        strict_contact: The verdict fails a run in which a support lost its
            contact even briefly (``<verdict strictContact="true"/>``); by
            default a short loss the robot recovers from is a warning.
        robot: The robot the files name (``<robot model="arm/arm.urdf"
            fixedBase="true"/>``): (model file, fixed base), or None (iCub). The
            validator checks the files against it when no ``--robot`` is given.
    """

    tasks: tuple[TaskSpec, ...]
    configs: tuple = ()
    files: tuple[str, ...] = field(default_factory=tuple)
    priorities: dict = field(default_factory=dict)
    strategy: str | None = None
    tolerances: dict = field(default_factory=dict)
    strict_contact: bool = False
    robot: tuple[str, bool] | None = None

    @staticmethod
    def from_configs(configs, *, name: str = "<configs>") -> TaskSet:
        """A task set made in Python from configurations (no file).

        Raises:
            TaskSetError: for a configuration that is not of a registered
                type, or a repeated name.
        """
        specs = []
        seen = set()
        for config in configs:
            info = registry.type_of_config(config)
            if config.name in seen:
                raise TaskSetError(f"duplicate name {config.name!r}", file=None, task=config.name)
            seen.add(config.name)
            specs.append(
                TaskSpec(
                    name=config.name,
                    type=info.name,
                    source=config.source or SourceLocation(name),
                    element="constraint" if info.kind is registry.Kind.CONSTRAINT else "task",
                )
            )
        return TaskSet(tuple(specs), tuple(configs), files=())

    def __iter__(self):
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def by_name(self, name: str) -> TaskSpec:
        """Returns the entry called ``name``.

        Raises:
            KeyError: naming the valid names.
        """
        for task in self.tasks:
            if task.name == name:
                return task
        raise KeyError(f"no task {name!r}; tasks are {[t.name for t in self.tasks]}")

    def config(self, name: str):
        """The configuration of the entry called ``name``."""
        for spec, config in zip(self.tasks, self.configs, strict=True):
            if spec.name == name:
                return config
        raise KeyError(f"no task {name!r}; tasks are {[t.name for t in self.tasks]}")

    def _of_kind(self, kind) -> tuple[TaskSpec, ...]:
        return tuple(t for t in self.tasks if registry.get(t.type).kind is kind)

    @property
    def contacts(self) -> tuple[TaskSpec, ...]:
        """The contact entries."""
        return self._of_kind(Kind.CONTACT)

    @property
    def objectives(self) -> tuple[TaskSpec, ...]:
        """The task entries (objectives)."""
        return self._of_kind(Kind.TASK)

    @property
    def constraints(self) -> tuple[TaskSpec, ...]:
        """The ``<constraint>`` entries."""
        return self._of_kind(Kind.CONSTRAINT)

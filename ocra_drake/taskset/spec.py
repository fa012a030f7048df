"""What a task-set file says, as plain dataclasses.

The XML reader (:mod:`ocra_drake.taskset.reader`) produces a :class:`TaskSet`;
the server (:mod:`ocra_drake.server`) turns each :class:`TaskSpec` into a task
or contact system. Nothing here depends on Drake.

Units: positions in m, angles in rad, gains kp in 1/s², kd in 1/s, friction
margin in N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Canonical task type names, as OCRA's current reader spelled them.
TASK_TYPES = (
    "CoM",
    "Cartesian",
    "Orientation",
    "Pose",
    "FullPosture",
    "PartialPosture",
    "PointContact",
)

#: Names of the systems the server adds itself: a task or contact may not use
#: them (system names and port suffixes must be unique in a Diagram).
RESERVED_TASK_NAMES = ("robot_model", "WeightedController", "EquationOfMotion", "TorqueLimits")

#: Task types that ocra_drake can build today. The others are parsed and
#: reported as not yet supported.
SUPPORTED_TASK_TYPES = ("CoM", "Cartesian", "Orientation", "FullPosture", "PointContact")


@dataclass(frozen=True)
class SourceLocation:
    """Where an element was read: file path and 1-based line."""

    file: str
    line: int | None = None

    def __str__(self) -> str:
        return f"{self.file}:{self.line}" if self.line is not None else self.file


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
        values: The numbers as given. Cartesian/CoM: (3,) position in the
            world frame, m. Orientation: (4,) quaternion (w, x, y, z) of the
            frame in the world. Pose: (7,) position then quaternion (w, x, y,
            z). FullPosture/PartialPosture: one joint position per selected
            joint, rad. Axis-wise attributes that were not given are NaN.
        relative: True when the file says ``relative="true"`` (an ocra_drake
            extension): ``values`` is then added to the task's value at the
            start of the run, in world axes (positions) or joint space; NaN
            entries mean "no change".
    """

    values: np.ndarray
    relative: bool = False


@dataclass(frozen=True)
class JointSpec:
    """One ``<joint>`` child of a posture task's ``<joints>``.

    Exactly one of ``name`` and ``index`` is set. ``index`` counts the
    robot's actuated joints in actuator order (the controller's τ order,
    listed with their indices by ``python -m ocra_drake.taskset`` when an
    index or name is wrong). For iCub this is not the order of OCRA's
    25-joint iCub, where indices 0-2 were the torso.
    """

    name: str | None = None
    index: int | None = None
    desired: float | None = None
    weight: float | None = None


@dataclass(frozen=True)
class TaskSpec:
    """One task (or one point contact) of a task set.

    Attributes:
        name: Unique name within the task set.
        type: One of :data:`TASK_TYPES` (legacy names already mapped).
        source: Where the ``<task>`` element starts.
        legacy_type: The type name as written when it was a legacy
            ``*TaskManager`` name, else None.
        kp: Proportional gain, 1/s², or None when not given.
        kd: Derivative gain, 1/s, or None when not given (the server then
            uses 2·sqrt(kp)).
        weight: Scalar task weight, or None when not given.
        axes: Selected axes as an upper-case subset of "XYZ" in order (e.g.
            "XY"), or None for all axes.
        hierarchy_level: OCRA's ``hierarchyLevel`` (0 when absent).
        segment: Frame/link name (``<segment>``), or None.
        offset: Offset in the segment frame, or None.
        desired: Desired value, or None (hold the value at the start).
        joints: Posture joints (``<joints>``/``<joint>`` or
            ``<jointIndexes>``), empty for a full posture without them.
        joint_weights: Per-joint weights given by ``<weights>``, or None.
        mu: Friction coefficient (PointContact).
        margin: Friction cone margin, N (PointContact).
        warnings: Unknown or legacy parameters that were ignored, one
            message each (e.g. ``usesYarp``).
    """

    name: str
    type: str
    source: SourceLocation
    legacy_type: str | None = None
    kp: float | None = None
    kd: float | None = None
    weight: float | None = None
    axes: str | None = None
    hierarchy_level: int = 0
    segment: str | None = None
    offset: Offset | None = None
    desired: Desired | None = None
    joints: tuple[JointSpec, ...] = ()
    joint_weights: np.ndarray | None = None
    mu: float | None = None
    margin: float | None = None
    warnings: tuple[str, ...] = ()

    @property
    def supported(self) -> bool:
        """Whether ocra_drake can build this task type today."""
        return self.type in SUPPORTED_TASK_TYPES


@dataclass(frozen=True)
class TaskSet:
    """Every task of one or more task-set files, in file order."""

    tasks: tuple[TaskSpec, ...]
    files: tuple[str, ...] = field(default_factory=tuple)

    def __iter__(self):
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def by_name(self, name: str) -> TaskSpec:
        """Returns the task called ``name``.

        Raises:
            KeyError: naming the valid task names.
        """
        for task in self.tasks:
            if task.name == name:
                return task
        raise KeyError(f"no task {name!r}; tasks are {[t.name for t in self.tasks]}")

    @property
    def contacts(self) -> tuple[TaskSpec, ...]:
        return tuple(t for t in self.tasks if t.type == "PointContact")

    @property
    def objectives(self) -> tuple[TaskSpec, ...]:
        return tuple(t for t in self.tasks if t.type != "PointContact")

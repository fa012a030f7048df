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

from ocra_drake.config import JointSetting, SourceLocation

__all__ = ["Desired", "JointSpec", "Offset", "SourceLocation", "TaskSet", "TaskSpec"]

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
    """

    tasks: tuple[TaskSpec, ...]
    configs: tuple = ()
    files: tuple[str, ...] = field(default_factory=tuple)
    priorities: dict = field(default_factory=dict)

    @staticmethod
    def from_configs(configs, *, name: str = "<configs>") -> TaskSet:
        """A task set made in Python from configurations (no file).

        Raises:
            TaskSetError: for a configuration that is not of a registered
                type, or a repeated name.
        """
        from ocra_drake import registry
        from ocra_drake.exceptions import TaskSetError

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
        from ocra_drake import registry

        return tuple(t for t in self.tasks if registry.get(t.type).kind is kind)

    @property
    def contacts(self) -> tuple[TaskSpec, ...]:
        """The contact entries."""
        from ocra_drake.registry import Kind

        return self._of_kind(Kind.CONTACT)

    @property
    def objectives(self) -> tuple[TaskSpec, ...]:
        """The task entries (objectives)."""
        from ocra_drake.registry import Kind

        return self._of_kind(Kind.TASK)

    @property
    def constraints(self) -> tuple[TaskSpec, ...]:
        """The ``<constraint>`` entries."""
        from ocra_drake.registry import Kind

        return self._of_kind(Kind.CONSTRAINT)

"""One ``<task>`` element, read into one or more TaskSpecs.

:class:`_TaskReader` checks the task's name and type, sorts its children,
reads each with :mod:`ocra_drake.taskset.values` and
:mod:`ocra_drake.taskset.posture`, and builds the
:class:`~ocra_drake.taskset.spec.TaskSpec` (one per contact point for a
``ContactSetTaskManager``), with the lines of its elements for the robot
checks.
"""

from __future__ import annotations

from ocra_drake.taskset.posture import _PostureReader
from ocra_drake.taskset.robot_check import _Lines
from ocra_drake.taskset.spec import JointSpec, SourceLocation, TaskSpec
from ocra_drake.taskset.task_types import (
    _FRAME_TASKS,
    _POSTURES,
    _is_contact_set,
    _resolve_type,
    _valid_types,
)

_OFFSET_TAGS = ("offset", "contactPoint", "contactOffset")
_SINGLE_TAGS = ("params", "segment", "desired", "joints", "jointIndexes", "weights")


class _TaskReader(_PostureReader):
    """Reads one ``<task>`` element into one or more TaskSpecs."""

    def read(self) -> list[tuple[TaskSpec, _Lines, str]]:
        """``(spec, lines, written_name)`` for each TaskSpec of the element."""
        el = self.element
        name = (el.get("name") or "").strip()
        if not name:
            raise self.error('<task> without a name: add name="..."')
        self.name = name
        type_text = (el.get("type") or "").strip()
        if not type_text:
            raise self.error(f'<task> without a type: add type="..."; {_valid_types()}')
        resolved = _resolve_type(type_text)
        if resolved is None:
            raise self.error(f"unknown task type {type_text!r}; {_valid_types()}")
        task_type, legacy = resolved
        is_set = _is_contact_set(legacy)
        for key, value in el.attrib.items():
            if key not in ("name", "type"):
                self.warn_unknown_attribute(el, key, value)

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
            self.warn_unused(seg_el, task_type)

        # <offset> and its legacy spellings
        offset = None
        if task_type not in _FRAME_TASKS:
            for child in offsets:
                self.warn_unused(child, task_type)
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
                self.warn_unused(des_el, task_type)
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
                    self.warn_unused(singles[tag], task_type)

        common = dict(
            type=task_type,
            legacy_type=legacy,
            segment=segment,
            desired=desired,
            joints=joints,
            joint_weights=joint_weights,
            **params,
        )

        def make_spec(spec_name: str, element, spec_offset) -> TaskSpec:
            return TaskSpec(
                name=spec_name,
                source=SourceLocation(self.file, element.sourceline),
                offset=spec_offset,
                warnings=tuple(self.warnings),
                **common,
            )

        if not is_set:
            return [(make_spec(name, el, offset), lines, name)]
        result = []
        shared = list(self.warnings)
        for i, child in enumerate(offsets):
            self.warnings = list(shared)
            contact_offset = self.read_offset(child)
            result.append((make_spec(f"{name}_{i}", child, contact_offset), lines, name))
        return result

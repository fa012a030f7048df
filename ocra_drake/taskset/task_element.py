"""One ``<task>`` or ``<constraint>`` element, read into one or more TaskSpecs.

:class:`_TaskReader` checks the element's name and type, sorts its children
by what the type's :class:`~ocra_drake.registry.XmlRules` accept, reads
each with :mod:`ocra_drake.taskset.values` and
:mod:`ocra_drake.taskset.posture`, and builds the
:class:`~ocra_drake.taskset.spec.TaskSpec` (one per contact point for an
alias such as OCRA's ``ContactSetTaskManager``), with the lines of its
elements for the robot checks and the configuration's messages.
"""

from __future__ import annotations

from ocra_drake import registry
from ocra_drake.registry import JointRule, Kind
from ocra_drake.taskset.posture import _PostureReader
from ocra_drake.taskset.robot_check import _Lines
from ocra_drake.taskset.spec import JointSpec, SourceLocation, TaskSpec
from ocra_drake.taskset.task_types import ELEMENT_KINDS, resolve_type, valid_types
from ocra_drake.taskset.trajectory_element import _TrajectoryReader, trajectory_target

_OFFSET_TAGS = ("offset", "contactPoint", "contactOffset")
_SINGLE_TAGS = (
    "params",
    "segment",
    "desired",
    "joints",
    "jointIndexes",
    "weights",
    "trajectory",
)
#: Configuration fields an ``<offset>`` may set (position, orientation).
_OFFSET_FIELDS = ("p_FP", "p_FC", "quaternion_FB", "quaternion_FC")


class _TaskReader(_PostureReader, _TrajectoryReader):
    """Reads one ``<task>`` or ``<constraint>`` element into one or more TaskSpecs."""

    def read(self) -> list[tuple[TaskSpec, _Lines, str]]:
        """``(spec, lines, written_name)`` for each TaskSpec of the element."""
        el = self.element
        tag = el.tag
        type_text = (el.get("type") or "").strip()
        name = (el.get("name") or "").strip()
        if not name:
            if tag == "constraint" and type_text:
                name = type_text
            else:
                raise self.error(f'<{tag}> without a name: add name="..."')
        self.name = name
        if not type_text:
            raise self.error(f'<{tag}> without a type: add type="..."; {valid_types(tag)}')
        resolved = resolve_type(type_text)
        if resolved is None or resolved[0].kind not in ELEMENT_KINDS[tag]:
            hint = ""
            if resolved is not None:
                other = "constraint" if resolved[0].kind is Kind.CONSTRAINT else "task"
                hint = f" ({resolved[0].name} is a <{other}> type)"
            raise self.error(f"unknown {tag} type {type_text!r}{hint}; {valid_types(tag)}")
        info, legacy, alias = resolved
        type_name = info.name
        rules = info.xml
        one_per_offset = alias is not None and alias.one_per_offset
        for key, value in el.attrib.items():
            if key not in ("name", "type"):
                self.refuse_unknown_attribute(el, key, value, ("name", "type"))

        extra_tags = tuple(rules.elements)
        singles: dict[str, object] = {}
        offsets = []
        for child in el:
            if not isinstance(child.tag, str):
                continue
            if child.tag in _OFFSET_TAGS:
                offsets.append(child)
            elif child.tag in _SINGLE_TAGS or child.tag in extra_tags:
                if child.tag in singles:
                    raise self.error(
                        f"a second <{child.tag}> (the first is at line "
                        f"{singles[child.tag].sourceline}); give it once",
                        child,
                    )
                singles[child.tag] = child
            else:
                expected = ", ".join(f"<{t}>" for t in (*_SINGLE_TAGS, *_OFFSET_TAGS, *extra_tags))
                self.warn(f"unknown element <{child.tag}> ignored (expected {expected})", child)

        lines = _Lines(el.sourceline)
        field_lines: dict[str, int] = {}
        params, param_lines = self.read_params(singles.get("params"), rules, type_name)
        field_lines.update(param_lines)

        # <segment>
        segment = None
        seg_el = singles.get("segment")
        if rules.segment:
            if seg_el is None:
                raise self.error(
                    f"a {type_name} task needs a <segment> naming the robot frame it acts on"
                )
            segment = self.text_of(seg_el)
            if not segment:
                raise self.error("empty <segment>: name the robot frame the task acts on", seg_el)
            lines.segment = seg_el.sourceline
            field_lines["frame"] = seg_el.sourceline
        elif seg_el is not None:
            self.warn_unused(seg_el, type_name)

        # <offset> and its legacy spellings
        offset = None
        if not rules.segment:
            for child in offsets:
                self.warn_unused(child, type_name)
        elif one_per_offset:
            if not offsets:
                raise self.error(
                    f"a {legacy} needs one <offset> (or <contactOffset>) per contact point"
                )
        elif len(offsets) > 1:
            sets = [a for t in registry.types() for a, r in t.aliases.items() if r.one_per_offset]
            raise self.error(
                f"more than one offset (<{offsets[0].tag}> at line {offsets[0].sourceline}, "
                f"<{offsets[1].tag}> at line {offsets[1].sourceline}); only a "
                f"{' or '.join(sets)} has several",
                offsets[1],
            )
        elif offsets:
            offset = self.read_offset(offsets[0])
            field_lines.update(dict.fromkeys(_OFFSET_FIELDS, offsets[0].sourceline))

        # <desired>
        desired = None
        des_el = singles.get("desired")
        if des_el is not None:
            if rules.desired is None:
                self.warn_unused(des_el, type_name)
            else:
                desired = self.read_desired(des_el, rules.desired, type_name)
                lines.desired = des_el.sourceline
                field_lines["desired"] = des_el.sourceline

        # Posture-style joints.
        joints: tuple[JointSpec, ...] = ()
        joint_weights = None
        if rules.joints is not JointRule.NONE:
            joints, lines.joints = self.read_joints(singles, rules.joints, type_name)
            joint_weights, lines.weights = self.read_weights(singles.get("weights"), joints)
            self.check_posture_values(rules.joints, joints, desired, des_el)
            for tag in ("joints", "jointIndexes"):
                if tag in singles:
                    field_lines["joints"] = singles[tag].sourceline
            if lines.weights is not None:
                field_lines["weights"] = lines.weights
        else:
            for tag in ("joints", "jointIndexes", "weights"):
                if tag in singles:
                    self.warn_unused(singles[tag], type_name)

        # <trajectory> (an ocra_drake extension): a client that feeds the task's reference.
        trajectory = None
        traj_el = singles.get("trajectory")
        if traj_el is not None:
            trajectory = self._task_trajectory(
                traj_el, info, params, joints, des_el if desired is not None else None
            )

        # The type's own text elements.
        elements = {}
        for tag in extra_tags:
            child = singles.get(tag)
            if child is None:
                if tag in rules.required_elements:
                    raise self.error(f"a {type_name} task needs a <{tag}> ({rules.elements[tag]})")
                continue
            text = self.text_of(child)
            if not text:
                raise self.error(f"empty <{tag}>: give {rules.elements[tag]}", child)
            elements[tag] = text
            field_lines[tag] = child.sourceline

        common = dict(
            type=type_name,
            legacy_type=legacy,
            element=tag,
            params=params,
            segment=segment,
            desired=desired,
            joints=joints,
            joint_weights=joint_weights,
            elements=elements,
            trajectory=trajectory,
        )

        def make_spec(spec_name: str, element, spec_offset, spec_lines) -> TaskSpec:
            return TaskSpec(
                name=spec_name,
                source=SourceLocation(self.file, element.sourceline),
                offset=spec_offset,
                lines=spec_lines,
                warnings=tuple(self.warnings),
                **common,
            )

        if not one_per_offset:
            return [(make_spec(name, el, offset, field_lines), lines, name)]
        result = []
        shared = list(self.warnings)
        for i, child in enumerate(offsets):
            self.warnings = list(shared)
            contact_offset = self.read_offset(child)
            child_lines = {**field_lines, **dict.fromkeys(_OFFSET_FIELDS, child.sourceline)}
            result.append(
                (make_spec(f"{name}_{i}", child, contact_offset, child_lines), lines, name)
            )
        return result

    def _task_trajectory(self, traj_el, info, params, joints, des_el):
        """The TrajectorySpec of a ``<trajectory>``, checked against the task."""
        target = trajectory_target(info)
        if target is None:
            takers = [
                t.name for t in registry.types() if t.kind is Kind.TASK and trajectory_target(t)
            ]
            raise self.error(
                f"a {info.name} {info.kind.value} has no reference a <trajectory> can feed (a "
                "value with its rate and acceleration); types that take a <trajectory>: "
                f"{', '.join(takers)}",
                traj_el,
            )
        if des_el is not None:
            raise self.error(
                f"a task with a <trajectory> takes no <desired> (line {des_el.sourceline}): the "
                "trajectory starts from the task's value at the start of the run and its last "
                "<waypoint> is the goal",
                traj_el,
            )
        for joint in joints:
            if joint.desired is not None:
                raise self.error(
                    f"a task with a <trajectory> takes no joint des= (joint "
                    f"{joint.name if joint.name is not None else joint.index!r}): the trajectory "
                    "starts from the task's value at the start of the run and its last "
                    "<waypoint> is the goal",
                    traj_el,
                )
        # A joint task's value size is its joint count when it lists its joints (a task on
        # every joint is counted against the robot by robot_check).
        rule = info.xml.joints
        listed = rule is JointRule.SELECTED or (rule is JointRule.SELECTED_OR_ALL and joints)
        size = len(joints) if target[1] is None and listed else None
        spec = self.read_trajectory(traj_el, info, target, size)
        if spec.termination.deactivates and params.get("active") is False:
            raise self.error(
                f'<params active="false"> and termination="{spec.termination.value}": the '
                "trajectory drives the task's active port, 1 from the start until its end; "
                "remove one of them",
                traj_el,
            )
        return spec

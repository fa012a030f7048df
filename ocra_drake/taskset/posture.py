"""The joints of a posture-style task: ``<joints>``/``<joint>``, ``<jointIndexes>``
and ``<weights>``, and how they agree with ``<desired>``, following the type's
:class:`~ocra_drake.registry.JointRule`.

Only what the file alone can tell is checked here; joint names and indexes
are checked against the robot by :mod:`ocra_drake.taskset.robot_check`.
"""

from __future__ import annotations

import numpy as np

from ocra_drake.registry import JointRule
from ocra_drake.taskset.spec import JointSpec
from ocra_drake.taskset.values import _ValueReader


class _PostureReader(_ValueReader):
    """Adds the posture elements to :class:`_ValueReader`."""

    def read_joints(self, singles, rule: JointRule, type_name: str):
        joints_el = singles.get("joints")
        indexes_el = singles.get("jointIndexes")
        required = rule is JointRule.SELECTED
        if rule is JointRule.ALL_WITH_OVERRIDES and indexes_el is not None:
            raise self.error(
                f"<jointIndexes> selects joints, which a {type_name} task cannot (it acts on "
                "every joint); use a task type that selects joints",
                indexes_el,
            )
        if joints_el is not None and indexes_el is not None:
            raise self.error(
                f"both <joints> (line {joints_el.sourceline}) and <jointIndexes>; "
                "give the joints once",
                indexes_el,
            )
        specs: list[JointSpec] = []
        lines: list[int | None] = []
        if joints_el is not None:
            first_seen: dict[object, int] = {}
            for child in joints_el:
                if not isinstance(child.tag, str):
                    continue
                if child.tag != "joint":
                    self.warn(
                        f"unknown element <{child.tag}> in <joints> ignored (expected <joint>)",
                        child,
                    )
                    continue
                spec = self.read_joint(child)
                key = spec.name if spec.name is not None else spec.index
                if key in first_seen:
                    raise self.error(
                        f"joint {key!r} is listed twice (first at line {first_seen[key]})", child
                    )
                first_seen[key] = child.sourceline
                specs.append(spec)
                lines.append(child.sourceline)
            if not specs and required:
                raise self.error(
                    f"<joints> lists no <joint>; a {type_name} task needs at least one",
                    joints_el,
                )
        elif indexes_el is not None:
            words = self.text_of(indexes_el).split()
            if not words:
                raise self.error(
                    "<jointIndexes> is empty; give the joint indexes, e.g. 0 1 2", indexes_el
                )
            seen: set[int] = set()
            for word in words:
                index = self.integer(word, "<jointIndexes>", indexes_el)
                if index in seen:
                    raise self.error(f"<jointIndexes> lists index {index} twice", indexes_el)
                seen.add(index)
                specs.append(JointSpec(index=index))
                lines.append(indexes_el.sourceline)
        elif required:
            raise self.error(
                f"a {type_name} task needs <joints> or <jointIndexes> to select its joints"
            )
        return tuple(specs), lines

    def read_joint(self, element) -> JointSpec:
        name = element.get("name")
        index_text = element.get("index")
        if (name is None) == (index_text is None):
            raise self.error('<joint> needs exactly one of name="..." and index="..."', element)
        index = None
        if name is not None:
            name = name.strip()
            if not name:
                raise self.error('<joint name=""> is empty', element)
        else:
            index = self.integer(index_text, "<joint> index", element)
        desired = weight = None
        for key, value in element.attrib.items():
            if key == "des":
                desired = self.number(value, "<joint> des", element)
            elif key == "weight":
                weight = self.nonnegative(value, "<joint> weight", element)
            elif key not in ("name", "index"):
                self.refuse_unknown_attribute(
                    element, key, value, ("name", "index", "des", "weight")
                )
        return JointSpec(name=name, index=index, desired=desired, weight=weight)

    def read_weights(self, element, joints):
        if element is None:
            return None, None
        values = self.numbers(self.text_of(element), "<weights>", element)
        if not values:
            raise self.error("<weights> is empty; give one weight per joint", element)
        for value in values:
            if value < 0:
                raise self.error(f"<weights>: {value:g} must be ≥ 0", element)
        if joints and len(values) != len(joints):
            raise self.error(
                f"<weights> has {len(values)} numbers; expected one per listed joint "
                f"({len(joints)})",
                element,
            )
        if any(j.weight is not None for j in joints):
            raise self.error(
                "<weights> and <joint weight=...> both give joint weights; use one of them",
                element,
            )
        return np.asarray(values, dtype=float), element.sourceline

    def check_posture_values(self, rule: JointRule, joints, desired, des_el):
        if desired is None:
            return
        if any(j.desired is not None for j in joints):
            raise self.error(
                "<desired> and <joint des=...> both give desired joint positions; use one of them",
                des_el,
            )
        selected = rule is JointRule.SELECTED or (rule is JointRule.SELECTED_OR_ALL and joints)
        if selected and len(desired.values) != len(joints):
            raise self.error(
                f"<desired> has {len(desired.values)} numbers; expected one per selected "
                f"joint ({len(joints)})",
                des_el,
            )

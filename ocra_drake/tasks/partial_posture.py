"""Partial-posture task: some joints toward reference positions (OCRA's ``PartialPosture``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.config import JointSetting, as_joint_settings, resolve_joints
from ocra_drake.registry import GAIN_PARAMS, JOINT_VALUES, TASK_PARAMS, JointRule, Kind, XmlRules
from ocra_drake.tasks.base import AccelerationTerm, ServoTaskConfig, TaskKinematics, TaskSystem


@dataclass(frozen=True, kw_only=True)
class PartialPostureTaskConfig(ServoTaskConfig):
    """A partial-posture task, in either of OCRA's forms: joints by name with their own
    desired values and weights, or joint indexes with ``desired`` and ``weights`` vectors.

    Attributes:
        joints: The controlled joints (names, actuated-joint indexes, or
            :class:`~ocra_drake.config.JointSetting` with per-joint ``desired``
            and ``weight``), in row order. At least one.
        desired: One desired position per listed joint, rad (NaN: the start
            value); or None. A joint's own ``desired`` wins over it.
        desired_relative: ``desired`` is an offset from the start positions.
        weights: One weight per listed joint, replacing ``weight``; or None.
            A joint's own ``weight`` wins over it.
    """

    joints: tuple[JointSetting, ...] = ()
    desired: tuple[float, ...] | None = None
    desired_relative: bool = False
    weights: tuple[float, ...] | None = None

    def validate(self) -> None:
        super().validate()
        as_joint_settings(self, "joints")
        n = len(self.joints)
        if n == 0:
            raise self.fail("joints", "joints: list at least one joint")
        self.normalize_vector("desired", n, nan_ok=True)
        if self.weights is not None:
            self.normalize_rows("weights")
            if np.size(self.weights) != n:
                raise self.fail(
                    "weights", f"weights={self.weights!r}: expected one per joint ({n})"
                )
        if np.ndim(self.weight) and np.size(self.weight) != n:
            raise self.fail("weight", f"weight={self.weight!r}: expected a scalar or {n} values")

    @classmethod
    def from_spec(cls, spec):
        fields = cls.joint_list_fields(spec)
        if spec.desired is not None:
            fields["desired_relative"] = spec.desired.relative
        return cls(**fields)


class PartialPostureTerm(AccelerationTerm):
    """‖ν̇_s − q̈_des‖² over the listed joints s (rows in listed order).

    The reference is [q_ref (n) rad; q̇_ref (n) rad/s; q̈_ref (n) rad/s²].
    """

    def __init__(self, config: PartialPostureTaskConfig, model, build=None):
        n = len(config.joints)
        self.value_size = self.rate_size = self.num_rows = n
        super().__init__(config, model, build)
        self.indices = resolve_joints(config, config.joints, model)
        self.joint_names = tuple(model.actuated_joint_names[i] for i in self.indices)
        weight = np.full(n, config.weight) if np.ndim(config.weight) == 0 else None
        if weight is None:
            weight = np.asarray(config.weight, dtype=float)
        if config.weights is not None:
            weight = np.asarray(config.weights, dtype=float)
        desired = None if config.desired is None else np.asarray(config.desired, dtype=float)
        for k, joint in enumerate(config.joints):
            if joint.weight is not None:
                weight[k] = joint.weight
            if joint.desired is not None:
                if desired is None:
                    desired = np.full(n, np.nan)
                desired[k] = joint.desired
        self._weight = weight
        self._desired = desired
        self._q_index = model.actuated_position_indices[self.indices]
        self._v_index = model.actuated_velocity_indices[self.indices]
        self._J = np.zeros((n, model.nv))
        self._J[np.arange(n), self._v_index] = 1.0
        self._J.setflags(write=False)
        self.selection = np.asarray(self._v_index, dtype=int)
        self._zeros = np.zeros(n)

    def default_weight(self) -> np.ndarray:
        return self._weight.copy()

    def initial_reference(self, state):
        current = state.q[self._q_index].copy()
        if self._desired is not None:
            current = self.resolve_desired(current, self._desired, self.config.desired_relative)
        return np.concatenate([current, np.zeros(2 * self.rate_size)])

    def kinematics(self, state) -> TaskKinematics:
        return TaskKinematics(
            value=state.q[self._q_index],
            velocity=state.v[self._v_index],
            J=self._J,
            Jdot_v=self._zeros,
        )

    def error_terms(self, kinematics, reference):
        q_ref, v_ref, a_ref = self.split_reference(reference)
        return q_ref - kinematics.value, v_ref - kinematics.velocity, a_ref


class PartialPostureTask(TaskSystem):
    """Joint-space acceleration task over the listed joints.

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [q_ref (n) rad; q̇_ref (n) rad/s; q̈_ref (n) rad/s²] for
    the n listed joints, in listed order.
    """

    Config = PartialPostureTaskConfig
    Term = PartialPostureTerm


INFO = registry.register(
    registry.TypeInfo(
        name="PartialPosture",
        kind=Kind.TASK,
        config=PartialPostureTaskConfig,
        system=PartialPostureTask,
        summary="listed joints toward positions, by name or by index (PD law)",
        xml=XmlRules(
            params={**GAIN_PARAMS, **TASK_PARAMS},
            desired=JOINT_VALUES,
            joints=JointRule.SELECTED,
        ),
        aliases={"PartialPostureTaskManager": registry.AliasRule()},
        example='<task name="Torso" type="{type}"><params kp="10" weight="0.01"/>'
        '<joints><joint name="torso_pitch" des="0.1" weight="0.02"/><joint name="torso_yaw"/>'
        "</joints></task>",
    )
)

"""Full-posture task: every actuated joint toward a reference posture (OCRA's ``FullPosture``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.config import JointSetting, as_joint_settings, resolve_joints
from ocra_drake.registry import GAIN_PARAMS, JOINT_VALUES, TASK_PARAMS, JointRule, Kind, XmlRules
from ocra_drake.tasks.base import AccelerationTerm, ServoTaskConfig, TaskKinematics, TaskSystem


@dataclass(frozen=True, kw_only=True)
class FullPostureTaskConfig(ServoTaskConfig):
    """A full-posture task.

    Attributes:
        desired: One desired position per actuated joint (τ order), rad; NaN
            entries: the start value. None: hold the start posture.
        desired_relative: ``desired`` is an offset from the start posture.
        weights: One weight per actuated joint, replacing ``weight``; or None.
        joints: Joints whose weight or desired value differ from the rest
            (:class:`~ocra_drake.config.JointSetting`, by name or index).
    """

    name: str = "Posture"
    desired: tuple[float, ...] | None = None
    desired_relative: bool = False
    weights: tuple[float, ...] | None = None
    joints: tuple[JointSetting, ...] = ()

    def validate(self) -> None:
        super().validate()
        self.normalize_vector("desired", nan_ok=True)
        if self.weights is not None:
            self.normalize_rows("weights")
        as_joint_settings(self, "joints")

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        joints = list(spec.joints)
        if spec.joint_weights is not None:
            if joints:  # <weights> gives one weight per listed joint.
                joints = [
                    JointSetting(j.name, j.index, j.desired, float(w))
                    for j, w in zip(joints, spec.joint_weights, strict=True)
                ]
            else:
                fields["weights"] = spec.joint_weights
        fields["joints"] = tuple(joints)
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
            fields["desired_relative"] = spec.desired.relative
        return cls(**fields)


class FullPostureTerm(AccelerationTerm):
    """‖ν̇_j − q̈_des‖² over every actuated joint, rows in τ order.

    The reference is [q_ref (na) rad; q̇_ref (na) rad/s; q̈_ref (na) rad/s²].
    """

    def __init__(self, config: FullPostureTaskConfig, model, build=None):
        na = model.na
        self.value_size = self.rate_size = self.num_rows = na
        super().__init__(config, model, build)
        weight = np.full(na, config.weight) if np.ndim(config.weight) == 0 else None
        if config.weights is not None:
            weight = np.asarray(config.weights, dtype=float)
            if weight.size != na:
                raise config.fail("weights", self._count_message("weights", weight.size))
        elif weight is None:
            weight = np.asarray(config.weight, dtype=float)
            if weight.size != na:
                raise config.fail("weight", self._count_message("weight", weight.size))
        desired = None
        if config.desired is not None:
            desired = np.asarray(config.desired, dtype=float)
            if desired.size != na:
                raise config.fail("desired", self._count_message("desired", desired.size))
        indices = resolve_joints(config, config.joints, model)
        for i, joint in zip(indices, config.joints, strict=True):
            if joint.weight is not None:
                weight[i] = joint.weight
            if joint.desired is not None:
                if desired is None:
                    desired = np.full(na, np.nan)
                desired[i] = joint.desired
        self._weight = weight
        self._desired = desired
        self._J = np.zeros((na, model.nv))
        self._J[np.arange(na), model.actuated_velocity_indices] = 1.0
        self._J.setflags(write=False)
        self.selection = np.asarray(model.actuated_velocity_indices, dtype=int)
        self._zeros = np.zeros(na)

    def _count_message(self, what: str, count: int) -> str:
        names = self.model.actuated_joint_names
        listing = ", ".join(f"{i}: {n}" for i, n in enumerate(names))
        return f"{what} has {count} values, the robot has {len(names)} joints: {listing}"

    def default_weight(self) -> np.ndarray:
        return self._weight.copy()

    def initial_reference(self, state):
        current = state.actuated_q.copy()
        if self._desired is not None:
            current = self.resolve_desired(current, self._desired, self.config.desired_relative)
        return np.concatenate([current, np.zeros(2 * self.rate_size)])

    def kinematics(self, state) -> TaskKinematics:
        return TaskKinematics(
            value=state.actuated_q, velocity=state.actuated_v, J=self._J, Jdot_v=self._zeros
        )

    def error_terms(self, kinematics, reference):
        q_ref, v_ref, a_ref = self.split_reference(reference)
        return q_ref - kinematics.value, v_ref - kinematics.velocity, a_ref


class FullPostureTask(TaskSystem):
    """Joint-space acceleration task over all actuated joints (τ order).

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [q_ref (na) rad; q̇_ref (na) rad/s; q̈_ref (na) rad/s²].
    """

    Config = FullPostureTaskConfig
    Term = FullPostureTerm


INFO = registry.register(
    registry.TypeInfo(
        name="FullPosture",
        kind=Kind.TASK,
        config=FullPostureTaskConfig,
        system=FullPostureTask,
        summary="every actuated joint toward a posture; listed joints may override (PD law)",
        xml=XmlRules(
            params={**GAIN_PARAMS, **TASK_PARAMS},
            desired=JOINT_VALUES,
            joints=JointRule.ALL_WITH_OVERRIDES,
        ),
        aliases={"FullPostureTaskManager": registry.AliasRule()},
        example='<task name="Posture" type="{type}"><params kp="5" kd="4.5" '
        'weight="0.0001"/></task>',
    )
)

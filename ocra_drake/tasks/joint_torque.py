"""Joint-torque task: ‖τ_s − τ_des‖² on some actuated joints (seed Table 2, "joint torque").

The task acts on the torque block τ of the QP directly (no gains: the
desired torque is the reference itself). Typical uses: a feed-forward
torque on a joint, a passive (zero-torque, back-drivable) joint, or a
per-joint effort penalty.

Its ``error`` output is τ_ref − S τ_commanded (S selects the task's
joints), where τ_commanded are the torques the controller sends (its
``torques`` output, held between ticks): the
:class:`~ocra_drake.server.WholeBodyController` wires that output to the
task's ``commanded_torques`` input (see
:attr:`JointTorqueTask.controller_inputs`). Before the first tick the
controller's torques are zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydrake.systems.framework import BasicVector

from ocra_drake import registry
from ocra_drake.config import JointSetting, as_joint_settings, resolve_joints, rows_of
from ocra_drake.registry import TASK_PARAMS, DesiredForm, JointRule, Kind, XmlRules
from ocra_drake.tasks.base import TaskConfig, TaskSystem, TaskTerm
from ocra_drake.terms import TAU

#: ``<desired>`` of a torque task: one torque per selected joint, N·m, as text.
TORQUE_VALUES = DesiredForm(None, description="one torque per selected joint (N·m)")


@dataclass(frozen=True, kw_only=True)
class JointTorqueTaskConfig(TaskConfig):
    """A joint-torque task.

    Attributes:
        joints: The controlled joints (names, actuated-joint indexes, or
            :class:`~ocra_drake.config.JointSetting` with per-joint
            ``desired`` torque in N·m and ``weight``), in row order; empty:
            every actuated joint, in τ order.
        desired: One desired torque per row, N·m (finite); None: 0 N·m. A
            joint's own ``desired`` wins over it.
        weights: One weight per row, replacing ``weight``; or None. A joint's
            own ``weight`` wins over it.
    """

    joints: tuple[JointSetting, ...] = ()
    desired: tuple[float, ...] | None = None
    weights: tuple[float, ...] | None = None

    def validate(self) -> None:
        super().validate()
        as_joint_settings(self, "joints")
        self.normalize_vector("desired")
        if self.weights is not None:
            self.normalize_rows("weights")
        n = len(self.joints)
        if n == 0:
            return  # Sizes are checked against the robot's joints by the term.
        for name in ("desired", "weights", "weight"):
            value = getattr(self, name)
            if np.ndim(value) and np.size(value) != n:
                raise self.fail(
                    name, f"{name}={value!r}: expected one value per listed joint ({n})"
                )

    @classmethod
    def from_spec(cls, spec):
        return cls(**cls.joint_list_fields(spec))


class JointTorqueTerm(TaskTerm):
    """‖S τ − τ_ref‖² with S selecting the task's joints in τ (rows in listed order).

    The reference is [τ_ref (n) N·m].
    """

    def __init__(self, config: JointTorqueTaskConfig, model, build=None):
        super().__init__(config, model, build)
        na = model.na
        if config.joints:
            self.indices = resolve_joints(config, config.joints, model)
        else:
            self.indices = np.arange(na)
        n = self.num_rows = self.reference_size = len(self.indices)
        self.joint_names = tuple(model.actuated_joint_names[i] for i in self.indices)
        for name in ("weight", "weights", "desired"):
            value = getattr(config, name)
            if value is not None and np.ndim(value) and np.size(value) != n:
                raise config.fail(name, self._count_message(name, np.size(value)))
        weight = rows_of(config.weight, n)
        if config.weights is not None:
            weight = np.asarray(config.weights, dtype=float).copy()
        desired = np.zeros(n) if config.desired is None else np.array(config.desired, dtype=float)
        if config.joints:
            for k, joint in enumerate(config.joints):
                if joint.weight is not None:
                    weight[k] = joint.weight
                if joint.desired is not None:
                    desired[k] = joint.desired
        self._weight = weight
        self._desired = desired
        self.S = np.zeros((n, na))
        self.S[np.arange(n), self.indices] = 1.0
        self.S.setflags(write=False)

    def _count_message(self, what: str, count: int) -> str:
        names = self.model.actuated_joint_names
        listing = ", ".join(f"{i}: {n}" for i, n in enumerate(names))
        return (
            f"{what} has {count} values; the task acts on every joint ({len(names)}; "
            f"index: name): {listing}"
        )

    def default_weight(self) -> np.ndarray:
        return self._weight.copy()

    def initial_reference(self, state) -> np.ndarray:
        return self._desired.copy()

    def objective(self, state, reference, params):
        return self.make_objective({TAU: self.S}, np.asarray(reference, dtype=float), params)

    def error(self, state, reference, commanded_torques=None) -> np.ndarray:
        """τ_ref − S τ_commanded (n,) in N·m; NaN without the commanded torques (na,):
        a torque task's error is not a function of the robot state."""
        if commanded_torques is None:
            return np.full(self.num_rows, np.nan)
        return np.asarray(reference, dtype=float) - self.S @ commanded_torques


class JointTorqueTask(TaskSystem):
    """Joint-torque task on the listed actuated joints, or on all of them.

    .. pydrake_system::

        name: JointTorqueTask
        input_ports:
        - robot_state
        - reference
        - weight (optional)
        - active (optional)
        - commanded_torques (optional)
        output_ports:
        - command
        - objective
        - error

    - ``reference``: [τ_ref (n)] in N·m, rows in listed order; unconnected,
      the task holds its desired torques (0 N·m by default).
    - ``commanded_torques`` (na, N·m, τ order): the controller's ``torques``
      output (wired by the server); ``error`` is τ_ref − S τ_commanded, NaN
      when it is not connected.

    See :class:`~ocra_drake.tasks.base.TaskSystem` for the other ports.
    """

    Config = JointTorqueTaskConfig
    Term = JointTorqueTerm
    #: Input port → the controller output the server connects to it.
    controller_inputs: ClassVar[dict[str, str]] = {"commanded_torques": "torques"}

    def __init__(self, *, model, config=None, build=None, **fields):
        super().__init__(model=model, config=config, build=build, **fields)
        self.commanded_torques_input = self.DeclareVectorInputPort(
            "commanded_torques", BasicVector(model.na)
        )

    def _calc_error(self, context, output) -> None:
        port = self.commanded_torques_input
        tau = port.Eval(context) if port.HasValue(context) else None
        output.SetFromVector(self.term.error(None, self.reference(context), tau))


INFO = registry.register(
    registry.TypeInfo(
        name="JointTorque",
        kind=Kind.TASK,
        config=JointTorqueTaskConfig,
        system=JointTorqueTask,
        summary="listed joints' torques toward desired values, N·m (all joints if none listed)",
        xml=XmlRules(params=TASK_PARAMS, desired=TORQUE_VALUES, joints=JointRule.SELECTED_OR_ALL),
        example='<task name="PassiveWrists" type="{type}"><params weight="0.01"/>'
        '<joints><joint name="l_wrist_pitch" des="0.0"/><joint name="r_wrist_pitch" '
        'des="0.0" weight="0.02"/></joints></task>',
    )
)

"""Full-posture task: every actuated joint toward a reference posture."""

from __future__ import annotations

import numpy as np

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import Task, TaskKinematics


class FullPostureTask(Task):
    """Joint-space acceleration task ‖ν̇_j − q̈_des‖² over all actuated joints.

    Rows follow τ order (:attr:`RobotModel.actuated_joint_names`).

    .. pydrake_system::

        name: FullPostureTask
        input_ports:
        - robot_state
        - reference
        output_ports:
        - objective

    ``reference`` is [q_ref (na) rad; q̇_ref (na) rad/s; q̈_ref (na) rad/s²].

    Args:
        name: Task name.
        model: Shared robot model.
        **task_args: the other arguments of :class:`~ocra_drake.tasks.base.Task`:
            kp, kd (scalar or (na,)), weight (scalar or (na,) per joint), level,
            active, desired ((na,) joint positions, NaN: start value),
            desired_relative.
    """

    def __init__(self, *, name: str = "FullPosture", model: RobotModel, **task_args):
        na = model.na
        self._J = np.zeros((na, model.nv))
        self._J[np.arange(na), model.actuated_velocity_indices] = 1.0
        self._zeros = np.zeros(na)
        super().__init__(
            name=name, model=model, num_rows=na, value_size=na, rate_size=na, **task_args
        )

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        return TaskKinematics(
            value=robot_state.actuated_q,
            velocity=robot_state.actuated_v,
            J=self._J,
            Jdot_v=self._zeros,
        )

    def calc_error(self, kinematics, reference):
        q_ref, v_ref, a_ref = self.split_reference(reference)
        return q_ref - kinematics.value, v_ref - kinematics.velocity, a_ref

"""Cartesian position task of a point fixed in a frame."""

from __future__ import annotations

import numpy as np

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import Task, TaskKinematics, select_axes


class CartesianTask(Task):
    """Tracks the world position p_WP of a point P fixed in frame F (OCRA's segment + offset).

    .. pydrake_system::

        name: CartesianTask
        input_ports:
        - robot_state
        - reference
        output_ports:
        - objective

    ``reference`` is [p_WP_ref (3); v_ref (3); a_ref (3)] in m, m/s, m/s².

    Args:
        name: Task name.
        model: Shared robot model.
        frame: Name of the frame F (OCRA's ``segment``).
        p_FP: (3,) offset of P in F, m (default: the frame origin).
        kp, kd, weight, axes, level, active, desired: as for
            :class:`~ocra_drake.tasks.com.ComTask`.
    """

    def __init__(
        self,
        *,
        name,
        model: RobotModel,
        frame: str,
        p_FP=(0.0, 0.0, 0.0),
        kp,
        kd=None,
        weight=1.0,
        axes=None,
        level=0,
        active=True,
        desired=None,
        desired_relative=False,
    ):
        self.rows = select_axes(axes)
        self.frame_name = frame
        self.p_FP = np.asarray(p_FP, dtype=float).reshape(3)
        self._point = model.register_point(frame, self.p_FP)
        super().__init__(
            name=name,
            model=model,
            num_rows=len(self.rows),
            value_size=3,
            rate_size=3,
            kp=kp,
            kd=kd,
            weight=weight,
            level=level,
            active=active,
            desired=desired,
            desired_relative=desired_relative,
        )

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        point = robot_state.point_kinematics(self._point)
        return TaskKinematics(
            value=point.p_WP,
            velocity=point.v_WP,
            J=point.J_WP[self.rows],
            Jdot_v=point.Jdot_v[self.rows],
        )

    def calc_error(self, kinematics, reference):
        p_ref, v_ref, a_ref = self.split_reference(reference)
        rows = self.rows
        return ((p_ref - kinematics.value)[rows], (v_ref - kinematics.velocity)[rows], a_ref[rows])

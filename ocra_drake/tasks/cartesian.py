"""Cartesian position task of a point fixed in a frame."""

from __future__ import annotations

import numpy as np

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import PositionTask, TaskKinematics


class CartesianTask(PositionTask):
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
        **task_args: as for :class:`~ocra_drake.tasks.com.ComTask`.
    """

    def __init__(
        self, *, name: str, model: RobotModel, frame: str, p_FP=(0.0, 0.0, 0.0), **task_args
    ):
        self.frame_name = frame
        self.p_FP = np.asarray(p_FP, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.p_FP)):
            raise InvalidInputError(f"task {name!r}: p_FP={p_FP!r} must be finite")
        self._point = model.register_point(frame, self.p_FP)
        super().__init__(name=name, model=model, **task_args)

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        point = robot_state.point_kinematics(self._point)
        return TaskKinematics(
            value=point.p_WP,
            velocity=point.v_WP,
            J=point.J_WP[self.rows],
            Jdot_v=point.Jdot_v[self.rows],
        )

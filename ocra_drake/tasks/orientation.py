"""Orientation task of a frame."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import Task, TaskKinematics, select_axes


def rotation_error(R_WD: np.ndarray, R_WF: np.ndarray) -> np.ndarray:
    """Rotation vector (world axes, rad) that turns frame F onto frame D: log(R_WD R_WFᵀ)."""
    angle_axis = RotationMatrix(R_WD @ R_WF.T).ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def quaternion_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=float)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


class OrientationTask(Task):
    """Tracks the orientation R_WF of a frame F, with the log-map error in world axes.

    ε = log(R_WD R_WFᵀ) (rotation vector, rad), ε̇ = ω_ref − ω_WF, and the
    rows are the angular acceleration ω̇_WF = J_w ν̇ + J̇_w ν.

    .. pydrake_system::

        name: OrientationTask
        input_ports:
        - robot_state
        - reference
        output_ports:
        - objective

    ``reference`` is [quaternion of D in W (w, x, y, z) (4); ω_ref (3) rad/s;
    ω̇_ref (3) rad/s²].

    Args:
        name: Task name.
        model: Shared robot model.
        frame: Name of the frame F.
        R_FB: (3, 3) orientation of the controlled frame B in F (OCRA's
            offset orientation), default identity.
        kp, kd, weight, axes, level, active: as for ComTask (axes select
            world rotation axes).
        desired: (4,) desired quaternion (w, x, y, z) of B in W, or None.
    """

    def __init__(
        self,
        *,
        name,
        model: RobotModel,
        frame: str,
        R_FB=None,
        kp,
        kd=None,
        weight=1.0,
        axes=None,
        level=0,
        active=True,
        desired=None,
    ):
        self.rows = select_axes(axes)
        model.register_frame(frame)
        self.frame_name = frame
        self.R_FB = np.eye(3) if R_FB is None else np.asarray(R_FB, dtype=float)
        if self.R_FB.shape != (3, 3) or not (
            np.allclose(self.R_FB @ self.R_FB.T, np.eye(3), atol=1e-6)
            and np.linalg.det(self.R_FB) > 0
        ):
            raise InvalidInputError(f"task {name!r}: R_FB={R_FB!r} is not a rotation matrix")
        super().__init__(
            name=name,
            model=model,
            num_rows=len(self.rows),
            value_size=4,
            rate_size=3,
            kp=kp,
            kd=kd,
            weight=weight,
            level=level,
            active=active,
            desired=desired,
        )

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        frame = robot_state.frame_kinematics(self.frame_name)
        R_WB = frame.R_WF @ self.R_FB
        return TaskKinematics(
            value=R_WB, velocity=frame.w_WF, J=frame.J_w[self.rows], Jdot_v=frame.Jdot_v[self.rows]
        )

    def initial_value(self, kinematics):
        return RotationMatrix(kinematics.value).ToQuaternion().wxyz()

    def resolve_desired(self, current, desired):
        if np.any(np.isnan(desired)):
            return current
        return desired / np.linalg.norm(desired)

    def calc_error(self, kinematics, reference):
        quat, w_ref, dw_ref = self.split_reference(reference)
        if not np.linalg.norm(quat) > 1e-9:
            raise InvalidInputError(
                f"task {self.get_name()!r}: the reference quaternion {quat!r} (input port "
                f"'reference' or desired value) has zero norm"
            )
        rows = self.rows
        e = rotation_error(quaternion_to_matrix(quat), kinematics.value)
        return e[rows], (w_ref - kinematics.velocity)[rows], dw_ref[rows]

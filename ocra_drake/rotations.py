"""Rotation helpers shared by tasks and contacts (quaternions in (w, x, y, z) order)."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix


def rotation_error(R_WD: np.ndarray, R_WF: np.ndarray) -> np.ndarray:
    """Rotation vector (world axes, rad) that turns frame F onto frame D: log(R_WD R_WFᵀ)."""
    angle_axis = RotationMatrix(R_WD @ R_WF.T).ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def quaternion_to_matrix(quat_wxyz) -> np.ndarray:
    """The rotation matrix of a (w, x, y, z) quaternion (normalized first)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """The (w, x, y, z) quaternion of a rotation matrix."""
    return RotationMatrix(R).ToQuaternion().wxyz()


def skew(r: np.ndarray) -> np.ndarray:
    """The matrix [r]× with [r]× u = r × u."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (much cheaper than ``np.cross`` on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )

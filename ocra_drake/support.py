"""What a task set asks of the robot's support at the start of a run.

A CoM target whose horizontal position lies outside the support polygon of
the active contacts cannot be held by a robot that stands still on them:
the controller either gives the task away or lets the robot tip over. The
check is static (the contacts where they are at the start, the CoM's ground
projection): it warns, it does not refuse, since a client may move the
supports before the CoM gets there.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram, Solve

from ocra_drake.tasks.base import parse_axes
from ocra_drake.tasks.com import ComTaskConfig

#: A CoM target this far outside the support polygon, m, is warned about.
COM_OUTSIDE_SUPPORT_WARNING = 0.005


def distance_to_convex_hull(points_xy: np.ndarray, p_xy: np.ndarray) -> float:
    """Distance, m, from a point to the convex hull of planar points (0 inside).

    Solved as the small QP min ‖P λ − p‖² over λ ≥ 0, Σλ = 1.

    Args:
        points_xy: (n, 2) points, n ≥ 1.
        p_xy: (2,) the point.
    """
    P = np.asarray(points_xy, dtype=float).reshape(-1, 2).T
    p = np.asarray(p_xy, dtype=float).reshape(2)
    n = P.shape[1]
    prog = MathematicalProgram()
    lam = prog.NewContinuousVariables(n, "lambda")
    prog.AddBoundingBoxConstraint(0.0, 1.0, lam)
    prog.AddLinearEqualityConstraint(np.ones((1, n)), np.ones(1), lam)
    prog.AddQuadraticCost(2.0 * P.T @ P + 1e-12 * np.eye(n), -2.0 * P.T @ p, lam, is_convex=True)
    result = Solve(prog)
    if not result.is_success():  # pragma: no cover - a feasible, convex QP
        return float(np.min(np.linalg.norm(P.T - p, axis=1)))
    return float(np.linalg.norm(P @ result.GetSolution(lam) - p))


def com_target_warnings(controller, plant, plant_context, model_instances=None) -> list[str]:
    """Warns about CoM tasks whose desired value lies outside the support polygon.

    Args:
        controller: The :class:`~ocra_drake.server.WholeBodyController`.
        plant: A plant with the controller's frames (the simulated or the
            control plant), its Context at the start of the run.
        plant_context: That Context.
        model_instances: The robot's model instances, for its CoM (None: all).

    Returns:
        One ``FILE:LINE: warning: ...`` message per such task (tasks driven
        by a ``<trajectory>`` are left out: their target moves).
    """
    points = []
    for contact in controller.contacts.values():
        if not contact.config.active:
            continue
        X_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(plant_context)
        points.append(X_WF.multiply(contact.term.support_points().T)[:2].T)
    if not points:
        return []
    points = np.vstack(points)
    if model_instances is None:
        p_WCom = plant.CalcCenterOfMassPositionInWorld(plant_context)
    else:
        p_WCom = plant.CalcCenterOfMassPositionInWorld(plant_context, model_instances)
    messages = []
    for name, task in controller.tasks.items():
        config = task.config
        if not isinstance(config, ComTaskConfig) or config.desired is None:
            continue
        spec = controller.taskset.by_name(name)
        if spec.trajectory is not None:
            continue
        desired = np.asarray(config.desired, dtype=float)
        if config.desired_relative:
            target = p_WCom + np.nan_to_num(desired)
        else:
            target = np.where(np.isnan(desired), p_WCom, desired)
        controlled = np.zeros(3, dtype=bool)
        controlled[parse_axes(config)] = True
        target = np.where(controlled, target, p_WCom)
        distance = distance_to_convex_hull(points, target[:2])
        if distance > COM_OUTSIDE_SUPPORT_WARNING:
            messages.append(
                f"{spec.source}: warning: task {name!r}: its desired CoM (x, y) = "
                f"({target[0]:.3f}, {target[1]:.3f}) m is {distance:.3f} m outside the support "
                "polygon of the active contacts at the start: standing on them, the robot "
                "cannot hold it (the task is not met, or the robot tips over)"
            )
    return messages

"""Builds a whole-body controller Diagram from a control plant and a task set.

This is OCRA's "server": it creates the shared robot model, one system per
task and per constraint, and the QP controller, wires them, and exports

- input ``state``: the plant state [q; ν];
- input ``reference_<task>``: one per task (optional: a task whose
  reference is not connected holds its desired or initial value);
- outputs ``torques``, ``accelerations``, ``contact_forces``, ``status``,
  ``solve_time`` (see :class:`~ocra_drake.controllers.weighted.WeightedController`).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder

from ocra_drake.constraints import EquationOfMotion, PointContact, TorqueLimits
from ocra_drake.controllers.qp import Regularization
from ocra_drake.controllers.weighted import FallbackPolicy, WeightedController
from ocra_drake.exceptions import ModelError, TaskSetError
from ocra_drake.model import RobotModel, RobotModelSystem
from ocra_drake.tasks import CartesianTask, ComTask, FullPostureTask, OrientationTask, Task
from ocra_drake.taskset.spec import (
    RESERVED_TASK_NAMES,
    SUPPORTED_TASK_TYPES,
    TaskSet,
    TaskSpec,
)


def _rotation(quaternion_wxyz) -> np.ndarray | None:
    if quaternion_wxyz is None:
        return None
    q = np.asarray(quaternion_wxyz, dtype=float)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


def _fail(spec: TaskSpec, reason: str) -> TaskSetError:
    return TaskSetError(reason, file=spec.source.file, line=spec.source.line, task=spec.name)


def _posture_arguments(spec: TaskSpec, model: RobotModel) -> dict:
    """Per-joint weights and desired positions of a FullPosture spec, in τ order.

    ``<weights>`` has one value per listed ``<joint>`` when joints are listed,
    else one per robot joint; listed joints override the task weight and
    desired value for themselves only.
    """
    na = model.na
    indices = []
    for joint in spec.joints:
        if joint.name is not None:
            try:
                indices.append(model.actuated_index(joint.name))
            except ModelError as e:
                raise _fail(spec, str(e)) from None
        elif 0 <= joint.index < na:
            indices.append(joint.index)
        else:
            raise _fail(spec, f"joint index {joint.index} out of range 0..{na - 1}")
    weight = np.full(na, 1.0 if spec.weight is None else spec.weight)
    if spec.joint_weights is not None:
        given = np.asarray(spec.joint_weights, dtype=float).reshape(-1)
        expected = len(indices) if indices else na
        if given.size != expected:
            what = f"{expected} listed joints" if indices else f"{na} robot joints"
            raise _fail(spec, f"<weights> has {given.size} values for {what}")
        if indices:
            weight[indices] = given
        else:
            weight = given
    desired = None
    if spec.desired is not None:
        desired = np.asarray(spec.desired.values, dtype=float)
        if desired.size != na:
            raise _fail(
                spec,
                f"<desired> has {desired.size} values, the robot has {na} "
                f"joints: {list(model.actuated_joint_names)}",
            )
    for i, joint in zip(indices, spec.joints, strict=True):
        if joint.weight is not None:
            weight[i] = joint.weight
        if joint.desired is not None:
            if desired is None:
                desired = np.full(na, np.nan)
            desired[i] = joint.desired
    return {
        "weight": weight,
        "desired": desired,
        "desired_relative": bool(spec.desired is not None and spec.desired.relative),
    }


def make_task(spec: TaskSpec, model: RobotModel) -> Task | PointContact:
    """Creates the task or contact system described by one task-set entry.

    Raises:
        TaskSetError: naming the file and line of the entry, for an
            unsupported type, a missing gain, or a frame or joint the robot
            lacks (with the valid choices).
    """
    if spec.name in RESERVED_TASK_NAMES:
        raise _fail(
            spec,
            f"task name {spec.name!r} is reserved for a system of the "
            f"controller; reserved names: {', '.join(RESERVED_TASK_NAMES)}",
        )
    if spec.type not in SUPPORTED_TASK_TYPES:
        raise _fail(
            spec,
            f"task type {spec.type!r} is not yet supported by ocra_drake "
            f"(supported: {', '.join(SUPPORTED_TASK_TYPES)})",
        )
    try:
        if spec.type == "PointContact":
            offset = spec.offset
            return PointContact(
                name=spec.name,
                model=model,
                frame=spec.segment,
                p_FC=np.zeros(3) if offset is None else offset.position,
                R_FC=None if offset is None else _rotation(offset.quaternion),
                mu=1.0 if spec.mu is None else spec.mu,
                margin=0.0 if spec.margin is None else spec.margin,
            )
        if spec.kp is None:
            raise _fail(spec, "params 'kp' is required for this task type")
        common = {
            "name": spec.name,
            "model": model,
            "kp": spec.kp,
            "kd": spec.kd,
            "level": spec.hierarchy_level,
        }
        if spec.type == "FullPosture":
            return FullPostureTask(**common, **_posture_arguments(spec, model))
        relative = bool(spec.desired is not None and spec.desired.relative)
        operational = {
            **common,
            "weight": 1.0 if spec.weight is None else spec.weight,
            "axes": spec.axes,
            "desired": None if spec.desired is None else spec.desired.values,
        }
        if spec.type == "CoM":
            return ComTask(**operational, desired_relative=relative)
        if spec.type == "Cartesian":
            p_FP = np.zeros(3) if spec.offset is None else spec.offset.position
            return CartesianTask(
                **operational, frame=spec.segment, p_FP=p_FP, desired_relative=relative
            )
        if relative:
            raise _fail(spec, "relative desired orientations are not supported")
        R_FB = None if spec.offset is None else _rotation(spec.offset.quaternion)
        return OrientationTask(**operational, frame=spec.segment, R_FB=R_FB)
    except (ModelError, ValueError) as e:
        if isinstance(e, TaskSetError):
            raise
        raise _fail(spec, str(e)) from None


class WholeBodyController(Diagram):
    """The controller Diagram for a plant and a task set (OCRA's server).

    .. pydrake_system::

        name: WholeBodyController
        input_ports:
        - state
        - reference_<task> (one per task)
        output_ports:
        - torques
        - accelerations
        - contact_forces
        - status
        - solve_time

    Args:
        plant: A finalized control plant (kinematics and dynamics only; a
            plant without SceneGraph is fastest). Its state layout is the
            ``state`` input's.
        taskset: The tasks and contacts.
        period: Control period, s.
        solver: "osqp" or "clarabel".
        solver_options: Extra solver options.
        torque_limit_scale: Fraction of the effort limits the QP may use.
        regularization: QP regularization.
        fallback: The safe command on QP failure.

    Attributes:
        model: The :class:`RobotModel`.
        taskset: The task set it was built from.
        tasks: Task name → task system.
        contacts: Contact name → :class:`PointContact`.
        controller: The :class:`WeightedController`.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        taskset: TaskSet,
        period: float = 1e-3,
        solver: str = "osqp",
        solver_options: dict | None = None,
        torque_limit_scale: float = 1.0,
        regularization: Regularization = Regularization(),
        fallback: FallbackPolicy = FallbackPolicy(),
    ):
        super().__init__()
        model = RobotModel(plant)
        self.model = model
        self.taskset = taskset
        builder = DiagramBuilder()
        model_system = builder.AddNamedSystem("robot_model", RobotModelSystem(model=model))
        self.tasks: dict[str, Task] = {}
        self.contacts: dict[str, PointContact] = {}
        for spec in taskset:
            system = make_task(spec, model)
            (self.contacts if isinstance(system, PointContact) else self.tasks)[spec.name] = system
        if not self.tasks:
            raise TaskSetError(
                "the task set has no task to optimize (only contacts)",
                file=", ".join(taskset.files) or "<taskset>",
            )
        eom = EquationOfMotion(model=model, contacts=list(self.contacts.values()))
        limits = TorqueLimits(model=model, scale=torque_limit_scale)
        constraints = [eom, limits, *self.contacts.values()]
        controller = WeightedController(
            model=model,
            task_names=list(self.tasks),
            constraints=constraints,
            period=period,
            solver=solver,
            solver_options=solver_options,
            regularization=regularization,
            fallback=fallback,
        )
        self.controller = builder.AddSystem(controller)
        builder.ExportInput(model_system.state_input, "state")
        robot_state = model_system.robot_state_output
        builder.Connect(robot_state, controller.robot_state_input)
        for name, task in self.tasks.items():
            builder.AddSystem(task)
            builder.Connect(robot_state, task.robot_state_input)
            builder.Connect(task.objective_output, controller.objective_inputs[name])
            builder.ExportInput(task.reference_input, f"reference_{name}")
        for c in constraints:
            builder.AddSystem(c)
            builder.Connect(robot_state, c.robot_state_input)
            builder.Connect(c.constraints_output, controller.constraint_inputs[c.get_name()])
        for port in ("torques", "accelerations", "contact_forces", "status", "solve_time"):
            builder.ExportOutput(controller.GetOutputPort(port), port)
        builder.BuildInto(self)
        self.set_name("WholeBodyController")
        self.equation_of_motion = eom
        self.torque_limits = limits

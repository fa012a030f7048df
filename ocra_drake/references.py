"""References in Drake's types: a ``RigidTransform``, a ``PiecewisePose`` or any
``Trajectory`` turned into the ``reference`` port of a CoM, Cartesian, Orientation, Pose
or posture task.

Drake writes spatial vectors rotation first (``SpatialVelocity`` [ω; v],
``SpatialAcceleration`` [ω̇; a]); the tasks' reference ports keep OCRA's layout, value,
rate, then the rate's derivative, translation before rotation: CoM and Cartesian
[p; v; a] (m, m/s, m/s²), Orientation [q (w, x, y, z); ω; ω̇], Pose
[p; q; v; ω; a; ω̇], posture tasks [q; q̇; q̈] (world axes; the table is in
docs/drake_users.md, "References in Drake's types"). What is here takes Drake's order
and writes that layout:

- :func:`reference_from_pose` (a ``RigidTransform`` and optional [ω; v], [ω̇; a]);
- :class:`TrajectoryReference` (a trajectory evaluated at the Context's time);
- :class:`PoseReference` (an abstract ``RigidTransform`` input and optional spatial
  velocity and acceleration inputs);
- :func:`connect_reference` (picks and wires the right one for a controller's task).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.trajectories import PiecewisePose, PiecewiseQuaternionSlerp, Trajectory

from ocra_drake.exceptions import InvalidInputError

#: The reference kinds and their port sizes (value, rate).
KINDS = {"position": (3, 3), "orientation": (4, 3), "pose": (7, 6)}


def reference_size(kind: str) -> int:
    """The size of a task's ``reference`` port of this kind."""
    value, rate = _sizes(kind)
    return value + 2 * rate


def _sizes(kind: str) -> tuple[int, int]:
    try:
        return KINDS[kind]
    except KeyError:
        raise InvalidInputError(f"kind={kind!r}: valid choices are {tuple(KINDS)}") from None


def _spatial(name: str, value) -> np.ndarray:
    if value is None:
        return np.zeros(6)
    vector = np.asarray(getattr(value, "get_coeffs", lambda: value)(), dtype=float).reshape(-1)
    if vector.shape != (6,) or not np.all(np.isfinite(vector)):
        raise InvalidInputError(
            f"{name}={value!r}: expected 6 finite numbers in Drake's order [rotation; "
            "translation] ([ω; v] rad/s, m/s or [ω̇; a] rad/s², m/s²)"
        )
    return vector


def reference_from_pose(
    kind: str,
    X_WB: RigidTransform,
    V_WB=None,
    A_WB=None,
) -> np.ndarray:
    """A task's reference vector (the module's table) from Drake's pose types.

    Args:
        kind: "position" (the translation only: CoM, Cartesian), "orientation" or
            "pose".
        X_WB: The desired pose of the task's point or frame in the world.
        V_WB: Its spatial velocity [ω; v] (rad/s, m/s), a ``SpatialVelocity`` or 6
            numbers; None: at rest.
        A_WB: Its spatial acceleration [ω̇; a] (rad/s², m/s²), a
            ``SpatialAcceleration`` or 6 numbers; None: zero.

    Raises:
        InvalidInputError: for an unknown kind or a bad vector.
    """
    _sizes(kind)
    if not isinstance(X_WB, RigidTransform):
        raise InvalidInputError(f"X_WB={X_WB!r}: expected a pydrake.math.RigidTransform")
    V = _spatial("V_WB", V_WB)
    A = _spatial("A_WB", A_WB)
    p = X_WB.translation()
    q = X_WB.rotation().ToQuaternion().wxyz()
    if kind == "position":
        return np.concatenate([p, V[3:], A[3:]])
    if kind == "orientation":
        return np.concatenate([q, V[:3], A[:3]])
    return np.concatenate([p, q, V[3:], V[:3], A[3:], A[:3]])


class TrajectoryReference(LeafSystem):
    """Evaluates a Drake trajectory at the Context's time as a task's reference.

    .. pydrake_system::

        name: TrajectoryReference
        output_ports:
        - reference

    Accepted trajectories, by ``kind``:

    - "pose": a ``PiecewisePose`` (``GetPose``, ``GetVelocity`` [ω; v],
      ``GetAcceleration`` [ω̇; a]);
    - "orientation": a ``PiecewisePose`` (its rotation) or a
      ``PiecewiseQuaternionSlerp``;
    - "position": a ``PiecewisePose`` (its translation) or any ``Trajectory`` of 3 rows
      (e.g. a ``PiecewisePolynomial``; its first and second derivatives are the rate
      and the acceleration, so give it continuous ones, a cubic or a quintic);
    - "vector": any ``Trajectory`` of n rows (a posture task's joints: [q; q̇; q̈]).

    Before its start time and after its end the trajectory holds its end values (Drake
    trajectories clamp), with the rate and acceleration it has there. The quaternion's
    sign is Drake's (q and −q are one rotation to the tasks, whose error is the
    rotation's log).

    Args:
        trajectory: The trajectory (cloned: later changes to the argument do not
            reach the system).
        kind: "position", "orientation", "pose" or "vector".
        time_offset: Seconds added to the Context's time before evaluating (e.g. the
            negative of the time the motion should start at, for a trajectory that
            starts at 0).

    Attributes:
        reference_output: The ``reference`` output port.
    """

    def __init__(self, *, trajectory: Trajectory, kind: str, time_offset: float = 0.0):
        super().__init__()
        if not isinstance(trajectory, Trajectory):
            raise InvalidInputError(
                f"trajectory={trajectory!r}: expected a pydrake.trajectories.Trajectory "
                "(PiecewisePose, PiecewiseQuaternionSlerp, PiecewisePolynomial, ...)"
            )
        if not np.isfinite(time_offset):
            raise InvalidInputError(f"time_offset={time_offset!r}: expected a finite number of s")
        self._trajectory = trajectory.Clone()
        self._kind = kind
        self._offset = float(time_offset)
        is_pose = isinstance(trajectory, PiecewisePose)
        if kind == "vector":
            if trajectory.cols() != 1:
                raise InvalidInputError(
                    f"kind='vector': the trajectory has {trajectory.cols()} columns, expected 1"
                )
            size = 3 * trajectory.rows()
            self._derivatives = [self._trajectory.MakeDerivative(k) for k in (1, 2)]
        else:
            _sizes(kind)
            size = reference_size(kind)
            fits = {
                "pose": is_pose,
                "orientation": is_pose or isinstance(trajectory, PiecewiseQuaternionSlerp),
                "position": is_pose or (trajectory.rows(), trajectory.cols()) == (3, 1),
            }[kind]
            if not fits:
                raise InvalidInputError(
                    f"kind={kind!r}: a {type(trajectory).__name__} of {trajectory.rows()}x"
                    f"{trajectory.cols()} does not give one: 'pose' takes a PiecewisePose, "
                    "'orientation' a PiecewisePose or a PiecewiseQuaternionSlerp, 'position' "
                    "a PiecewisePose or a 3-row trajectory"
                )
            if kind == "position" and not is_pose:
                self._derivatives = [self._trajectory.MakeDerivative(k) for k in (1, 2)]
        self.reference_output = self.DeclareVectorOutputPort("reference", size, self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector(self.evaluate(context.get_time()))

    def evaluate(self, t: float) -> np.ndarray:
        """The reference at the Context time ``t`` (the output port's value)."""
        t = t + self._offset
        trajectory = self._trajectory
        kind = self._kind
        if kind == "vector" or (kind == "position" and not isinstance(trajectory, PiecewisePose)):
            d1, d2 = self._derivatives
            return np.concatenate(
                [np.ravel(trajectory.value(t)), np.ravel(d1.value(t)), np.ravel(d2.value(t))]
            )
        if isinstance(trajectory, PiecewisePose):
            reference = reference_from_pose(
                kind,
                trajectory.GetPose(t),
                np.ravel(trajectory.GetVelocity(t)),
                np.ravel(trajectory.GetAcceleration(t)),
            )
        else:  # a PiecewiseQuaternionSlerp
            R = RotationMatrix(trajectory.orientation(t))
            w = np.ravel(trajectory.angular_velocity(t))
            dw = np.ravel(trajectory.angular_acceleration(t))
            reference = reference_from_pose(
                "orientation",
                RigidTransform(R, np.zeros(3)),
                np.concatenate([w, np.zeros(3)]),
                np.concatenate([dw, np.zeros(3)]),
            )
        return reference


class PoseReference(LeafSystem):
    """A task's reference from a pose signal: an abstract ``RigidTransform`` input and
    optional spatial velocity [ω; v] and acceleration [ω̇; a] inputs (Drake's order).

    .. pydrake_system::

        name: PoseReference
        input_ports:
        - pose
        - spatial_velocity (optional)
        - spatial_acceleration (optional)
        output_ports:
        - reference

    Unconnected, the velocity and the acceleration are zero. Connect e.g. a
    ``ConstantValueSource(AbstractValue.Make(RigidTransform(...)))``, or a system that
    computes a target pose each tick.

    Args:
        kind: "position" (the pose's translation), "orientation" or "pose".

    Attributes:
        pose_input, spatial_velocity_input, spatial_acceleration_input: The inputs.
        reference_output: The ``reference`` output port.
    """

    def __init__(self, *, kind: str):
        super().__init__()
        _sizes(kind)
        self._kind = kind
        self.pose_input = self.DeclareAbstractInputPort(
            "pose", AbstractValue.Make(RigidTransform())
        )
        self.spatial_velocity_input = self.DeclareVectorInputPort("spatial_velocity", 6)
        self.spatial_acceleration_input = self.DeclareVectorInputPort("spatial_acceleration", 6)
        self.reference_output = self.DeclareVectorOutputPort(
            "reference", reference_size(kind), self._calc
        )

    def _calc(self, context, output) -> None:
        V = (
            self.spatial_velocity_input.Eval(context)
            if self.spatial_velocity_input.HasValue(context)
            else None
        )
        A = (
            self.spatial_acceleration_input.Eval(context)
            if self.spatial_acceleration_input.HasValue(context)
            else None
        )
        output.SetFromVector(reference_from_pose(self._kind, self.pose_input.Eval(context), V, A))


def task_reference_kind(task) -> str:
    """The reference kind of a task system: "position" (CoM, Cartesian), "orientation",
    "pose", or "vector" (joint-space tasks).

    Raises:
        InvalidInputError: for a task without a [value; rate; acceleration] reference.
    """
    from ocra_drake.tasks.base import AccelerationTerm, PositionTerm
    from ocra_drake.tasks.orientation import OrientationTerm
    from ocra_drake.tasks.pose import PoseTerm

    term = task.term
    if isinstance(term, PositionTerm):
        return "position"
    if isinstance(term, OrientationTerm):
        return "orientation"
    if isinstance(term, PoseTerm):
        return "pose"
    if isinstance(term, AccelerationTerm) and term.value_size == term.rate_size:
        return "vector"
    raise InvalidInputError(
        f"task {task.get_name()!r} ({type(task).__name__}) has no [value; rate; acceleration] "
        "reference that a pose or a trajectory could drive"
    )


def connect_reference(
    builder: DiagramBuilder,
    controller,
    task: str,
    source,
    *,
    time_offset: float = 0.0,
):
    """Adds the system that turns ``source`` into the reference of ``task`` and wires
    it to the controller's ``reference_<task>`` input; returns that system.

    Args:
        builder: The builder holding ``controller``.
        controller: A :class:`~ocra_drake.server.WholeBodyController`.
        task: The task's name.
        source: A ``RigidTransform`` (a constant target, at rest), a ``Trajectory``
            (:class:`TrajectoryReference`), or an ``OutputPort`` of an abstract
            ``RigidTransform`` (:class:`PoseReference`).
        time_offset: For a trajectory: added to the time (see
            :class:`TrajectoryReference`).

    Raises:
        InvalidInputError: for an unknown task (with the valid ones), a source that does
            not fit the task, or a reference port already connected.
    """
    if task not in controller.tasks:
        raise InvalidInputError(f"no task {task!r}; tasks: {list(controller.tasks)}")
    kind = task_reference_kind(controller.tasks[task])
    port = controller.GetInputPort(f"reference_{task}")
    if builder.IsConnectedOrExported(port):
        raise InvalidInputError(f"connect_reference: reference_{task} is already connected")
    if isinstance(source, RigidTransform):
        if kind == "vector":
            raise InvalidInputError(f"task {task!r} takes joint values, not a RigidTransform")
        system = builder.AddNamedSystem(
            f"reference_source_{task}", ConstantVectorSource(reference_from_pose(kind, source))
        )
        output = system.get_output_port()
    elif isinstance(source, Trajectory):
        system = builder.AddNamedSystem(
            f"reference_source_{task}",
            TrajectoryReference(trajectory=source, kind=kind, time_offset=time_offset),
        )
        output = system.reference_output
    elif isinstance(source, OutputPort):
        if kind == "vector":
            raise InvalidInputError(f"task {task!r} takes joint values, not a pose signal")
        system = builder.AddNamedSystem(f"reference_source_{task}", PoseReference(kind=kind))
        builder.Connect(source, system.pose_input)
        output = system.reference_output
    else:
        raise InvalidInputError(
            f"source={source!r}: expected a RigidTransform, a Trajectory or an OutputPort of "
            "a RigidTransform"
        )
    builder.Connect(output, port)
    return system

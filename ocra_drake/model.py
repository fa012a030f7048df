"""The robot model shared by every task and constraint of a controller.

- :class:`RobotModel` holds what does not change while the robot moves: the
  control plant, the base kind, the actuation matrix, the limits, frame and
  joint lookups. It is complete and frozen once constructed.
- :class:`Requirements` is what a task or constraint declares, when it is
  built, that it will read each tick (dynamics, CoM, points, frames,
  centroidal momentum).
- :class:`RobotState` is one tick's state and every requested quantity, as
  plain read-only arrays: readers never modify it, and a copy (e.g. by
  ``FixValue``) keeps q, ν and every quantity.
- :class:`RobotModelSystem` is the Drake system that, once per tick, sets a
  plant Context (a per-Context cache entry of its own) from the measured
  state and computes the union of the declared requirements into a
  :class:`RobotState` on its ``robot_state`` output.

:func:`calc_robot_state` computes a :class:`RobotState` without a Diagram,
e.g. to evaluate a task term in a test.

Notation: Drake's monogram notation, e.g. ``p_WP`` is the position of point P
in the world W, ``J_WP`` its translational Jacobian with respect to ν.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, FrameIndex, JacobianWrtVariable, JointIndex
from pydrake.systems.framework import LeafSystem, ValueProducer

from ocra_drake.exceptions import InvalidInputError, ModelError
from ocra_drake.rotations import skew

_KV = JacobianWrtVariable.kV


class RobotModel:
    """Static facts about a robot, from a finalized control plant (frozen).

    The plant must be finalized, hold one robot (floating or fixed base)
    and have one actuator per actuated joint with a finite effort limit. It
    is used only for kinematics and dynamics; a plant without a SceneGraph
    is cheapest.

    Args:
        plant: The control plant.

    Raises:
        ModelError: when the plant is not finalized, has no actuator, or an
            actuator has no finite effort limit.
    """

    def __init__(self, plant: MultibodyPlant):
        if not plant.is_finalized():
            raise ModelError("the control plant must be finalized (call plant.Finalize())")
        if plant.num_actuators() == 0:
            raise ModelError(
                "the control plant has no JointActuator: add one per actuated joint "
                "(URDF <transmission> or plant.AddJointActuator)"
            )
        self.plant = plant
        self.nq = plant.num_positions()
        self.nv = plant.num_velocities()
        self.na = plant.num_actuated_dofs()
        #: Actuation matrix B (nv × na): generalized force = B τ.
        self.B = _frozen(plant.MakeActuationMatrix())
        self.torque_max = _frozen(plant.GetEffortUpperLimits())
        self.torque_min = _frozen(plant.GetEffortLowerLimits())
        actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
        bad = [
            a.name()
            for a, hi in zip(actuators, self.torque_max, strict=True)
            if not np.isfinite(hi)
        ]
        if bad:
            raise ModelError(f"actuators without a finite effort limit: {bad!r}")
        multi = [a.joint().name() for a in actuators if a.joint().num_velocities() != 1]
        if multi:
            raise ModelError(f"actuated joints must have one degree of freedom: {multi!r}")
        #: Actuated joint names, in actuator (= τ) order.
        self.actuated_joint_names = tuple(a.joint().name() for a in actuators)
        #: Velocity index of each actuated joint, in τ order.
        self.actuated_velocity_indices = _frozen(
            [a.joint().velocity_start() for a in actuators], dtype=int
        )
        self.actuated_position_indices = _frozen(
            [a.joint().position_start() for a in actuators], dtype=int
        )
        self.position_lower = _frozen(plant.GetPositionLowerLimits())
        self.position_upper = _frozen(plant.GetPositionUpperLimits())
        self.velocity_lower = _frozen(plant.GetVelocityLowerLimits())
        self.velocity_upper = _frozen(plant.GetVelocityUpperLimits())
        self.world_frame = plant.world_frame()
        damping = np.zeros(self.nv)
        for i in plant.GetJointIndices():
            joint = plant.get_joint(i)
            if joint.num_velocities() > 0:
                start = joint.velocity_start()
                damping[start : start + joint.num_velocities()] = joint.default_damping_vector()
        #: Joint viscous damping per velocity, N·m·s/rad (Drake applies it in
        #: simulation but leaves it out of CalcBiasTerm, so n adds it).
        self.damping = _frozen(damping)
        default_context = plant.CreateDefaultContext()
        self.total_mass = float(plant.CalcTotalMass(default_context))

        floating = sorted(plant.GetFloatingBaseBodies())
        self.is_floating = len(floating) > 0
        self.base_body = plant.get_body(floating[0]) if len(floating) == 1 else None
        #: The base body's frame name (floating base), else None.
        self.base_frame_name = (
            None if self.base_body is None else self.base_body.body_frame().name()
        )
        # With one free root whose joint velocities are [ω_WB; v_WB] in W and a
        # single tree, rows of M and of C(q,ν)ν are the total momentum about the
        # base origin and its drift: J_WCom = M[lin]/m and J̇ν = (Cν)[lin]/m.
        # That makes the CoM and centroidal terms O(1) extra instead of O(bodies²).
        self._base_rows = None
        if self.base_body is not None:
            joint = _free_joint_of(plant, self.base_body)
            one_tree = joint is not None and plant.num_bodies() - 1 == len(
                plant.GetBodiesKinematicallyAffectedBy([joint.index()])
            )
            if one_tree:
                start = joint.velocity_start()
                self._base_rows = (slice(start, start + 3), slice(start + 3, start + 6))
        self._frame_names = tuple(
            sorted({plant.get_frame(FrameIndex(i)).name() for i in range(plant.num_frames())})
        )
        self._body_names = tuple(
            sorted(plant.get_body(BodyIndex(i)).name() for i in range(1, plant.num_bodies()))
        )
        #: Frame name → plant frame (looked up once, not every tick).
        self._frame_objects = {
            plant.get_frame(FrameIndex(i)).name(): plant.get_frame(FrameIndex(i))
            for i in range(plant.num_frames())
        }
        #: Requested points, as (3, n) arrays per frame, per Requirements.points.
        self._point_arrays = _PointArrays()
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"RobotModel is frozen: cannot set {name!r}")
        super().__setattr__(name, value)

    def __deepcopy__(self, memo):
        # Frozen, so sharing it is copying it.
        return self

    # ----- lookups ---------------------------------------------------------------------------
    def frame(self, name: str):
        """Returns the plant frame called ``name``.

        Raises:
            ModelError: naming the valid frames.
        """
        if not self.plant.HasFrameNamed(name):
            close = difflib.get_close_matches(name, self._frame_names, n=5, cutoff=0.5)
            hint = f"did you mean {close}? " if close else ""
            raise ModelError(
                f"no frame {name!r} in the robot; {hint}body frames: {list(self._body_names)} "
                f"({len(self._frame_names)} frames in all, listed by RobotModel.frame_names())"
            )
        return self.plant.GetFrameByName(name)

    def body_names(self) -> list[str]:
        """Names of the robot's bodies (each is also a frame name), sorted."""
        return list(self._body_names)

    def frame_names(self) -> list[str]:
        """All frame names of the plant, sorted."""
        return list(self._frame_names)

    def actuated_index(self, joint_name: str) -> int:
        """Index in τ of the actuated joint called ``joint_name``.

        Raises:
            ModelError: naming the actuated joints.
        """
        try:
            return self.actuated_joint_names.index(joint_name)
        except ValueError:
            raise ModelError(
                f"no actuated joint {joint_name!r}; actuated joints (τ order): "
                f"{list(self.actuated_joint_names)}"
            ) from None

    def check_requirements(self, requirements: Requirements) -> None:
        """Raises ModelError naming a requested frame the robot lacks."""
        for name in {*requirements.frames, *(f for f, _ in requirements.points)}:
            self.frame(name)


class _PointArrays(dict):
    """points tuple → {frame: (3, n) array of its points}, filled on first use."""

    def __missing__(self, points):
        by_frame: dict[str, list] = {}
        for frame, p in points:
            by_frame.setdefault(frame, []).append(p)
        value = {frame: np.array(ps, dtype=float).T for frame, ps in by_frame.items()}
        for array in value.values():
            array.setflags(write=False)
        self[points] = value
        return value


def _frozen(values, dtype=float) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


def _free_joint_of(plant, body):
    for i in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(i))
        if joint.child_body().index() == body.index() and joint.type_name() in (
            "quaternion_floating",
            "rpy_floating",
        ):
            return joint
    return None


# ----- requirements ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Requirements:
    """The kinematic and dynamic quantities a term reads each tick.

    Declared by every task and constraint when it is built; the model
    system computes their union once per tick.

    Attributes:
        dynamics: M(q), C(q,ν)ν, τ_g(q) and n(q,ν).
        com: The CoM position, Jacobian and drift.
        centroidal: The centroidal angular momentum, its Jacobian and drift.
        points: (frame name, (x, y, z) in that frame, m) of points whose
            translational kinematics are read (with the frame's angular
            velocity).
        frames: Frames whose pose, spatial velocity, spatial Jacobian and
            spatial bias acceleration are read.
    """

    dynamics: bool = False
    com: bool = False
    centroidal: bool = False
    points: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    frames: tuple[str, ...] = ()

    @staticmethod
    def point(frame: str, p_FP) -> tuple[str, tuple[float, float, float]]:
        """The key of the point p_FP (m) fixed in ``frame``, as a hashable tuple."""
        p = np.asarray(p_FP, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise InvalidInputError(f"point {p_FP!r} in frame {frame!r}: must be finite")
        return frame, (float(p[0]), float(p[1]), float(p[2]))

    @staticmethod
    def union(items: Iterable[Requirements]) -> Requirements:
        """The requirements of several terms together (points and frames without repeats)."""
        items = list(items)
        points = tuple(dict.fromkeys(p for r in items for p in r.points))
        frames = tuple(dict.fromkeys(f for r in items for f in r.frames))
        return Requirements(
            dynamics=any(r.dynamics for r in items),
            com=any(r.com for r in items),
            centroidal=any(r.centroidal for r in items),
            points=points,
            frames=frames,
        )


@dataclass(frozen=True)
class PointKinematics:
    """Kinematics of one point P fixed in a frame F, in the world frame.

    Attributes:
        p_WP: (3,) position, m.
        v_WP: (3,) velocity, m/s.
        J_WP: (3, nv) translational Jacobian with respect to ν.
        Jdot_v: (3,) bias acceleration J̇ν, m/s².
        w_WF: (3,) angular velocity of the frame (and of its body), rad/s.
        R_WF: (3, 3) orientation of the frame.
    """

    p_WP: np.ndarray
    v_WP: np.ndarray
    J_WP: np.ndarray
    Jdot_v: np.ndarray
    w_WF: np.ndarray
    R_WF: np.ndarray


@dataclass(frozen=True)
class FrameKinematics:
    """Pose and spatial kinematics of a frame F in the world (angular rows first).

    Attributes:
        R_WF: (3, 3) orientation.
        p_WF: (3,) position of the origin, m.
        w_WF: (3,) angular velocity, rad/s.
        v_WF: (3,) velocity of the origin, m/s.
        J: (6, nv) spatial velocity Jacobian [J_ω; J_v] with respect to ν.
        Jdot_v: (6,) spatial bias acceleration [α_bias; a_bias].
    """

    R_WF: np.ndarray
    p_WF: np.ndarray
    w_WF: np.ndarray
    v_WF: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


@dataclass(frozen=True)
class ComKinematics:
    """The robot's center of mass in the world.

    Attributes:
        p_WCom: (3,) position, m. v_WCom: (3,) velocity, m/s.
        J: (3, nv) Jacobian. Jdot_v: (3,) drift, m/s².
    """

    p_WCom: np.ndarray
    v_WCom: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


@dataclass(frozen=True)
class CentroidalKinematics:
    """The centroidal angular momentum k (about the CoM, world axes).

    Attributes:
        k: (3,) angular momentum, N·m·s.
        A: (3, nv) its Jacobian (k = A ν).
        Adot_v: (3,) drift, N·m (k̇ = A ν̇ + Adot_v).
    """

    k: np.ndarray
    A: np.ndarray
    Adot_v: np.ndarray


@dataclass(frozen=True)
class RobotState:
    """The robot's state at one tick and every quantity requested of it (read-only).

    Obtained from :class:`RobotModelSystem`'s ``robot_state`` output or from
    :func:`calc_robot_state`. Reading a quantity that no term requested
    raises :class:`~ocra_drake.exceptions.InvalidInputError` naming the
    :class:`Requirements` field to set.

    Attributes:
        model: The :class:`RobotModel`.
        q: (nq,) positions. v: (nv,) velocities.
        accelerations_in_flight: (D, nv) the accelerations ν̇ of the commands
            already sent that will act before the command of this tick does,
            oldest first, rad/s² (D, the loop's command delay in control
            periods, is 0 in a Drake Diagram that connects the controller to a
            discrete MultibodyPlant: the plant's step from the state the
            controller measured uses the command computed from it; see
            ``WholeBodyController(command_delay_periods=...)``). A row of a
            command whose QP failed is NaN (unknown).
    """

    model: RobotModel
    q: np.ndarray
    v: np.ndarray
    requirements: Requirements
    accelerations_in_flight: np.ndarray = field(default_factory=lambda: _NO_COMMANDS)
    _dynamics: tuple | None = field(default=None, repr=False)
    _com: ComKinematics | None = field(default=None, repr=False)
    _centroidal: CentroidalKinematics | None = field(default=None, repr=False)
    _points: MappingProxyType = field(default_factory=lambda: MappingProxyType({}), repr=False)
    _frames: MappingProxyType = field(default_factory=lambda: MappingProxyType({}), repr=False)

    def __deepcopy__(self, memo):
        # Every array is read-only: a copy may share them.
        return self

    def _missing(self, what: str, field_name: str):
        return InvalidInputError(
            f"robot state: {what} was not requested; a term that reads it must declare "
            f"Requirements({field_name}=...)"
        )

    # ----- dynamics ---------------------------------------------------------------------------
    def _dyn(self):
        if self._dynamics is None:
            raise self._missing("the dynamics (M, C(q,ν)ν, τ_g)", "dynamics")
        return self._dynamics

    @property
    def mass_matrix(self) -> np.ndarray:
        """M(q), (nv, nv)."""
        return self._dyn()[0]

    @property
    def coriolis(self) -> np.ndarray:
        """C(q, ν)ν, (nv,) (no gravity)."""
        return self._dyn()[1]

    @property
    def gravity_force(self) -> np.ndarray:
        """τ_g(q), the generalized gravity force, (nv,) (M ν̇ + Cν = τ_g + …)."""
        return self._dyn()[2]

    @property
    def nonlinear_terms(self) -> np.ndarray:
        """n(q, ν) = C(q, ν)ν − τ_g(q) + D ν, so that M ν̇ + n = B τ + Σ Jᵀ f."""
        return self._dyn()[3]

    # ----- kinematics -------------------------------------------------------------------------
    @property
    def com(self) -> ComKinematics:
        """The center of mass (requested with ``Requirements(com=True)``)."""
        if self._com is None:
            raise self._missing("the CoM", "com")
        return self._com

    @property
    def centroidal(self) -> CentroidalKinematics:
        """The centroidal angular momentum (``Requirements(centroidal=True)``)."""
        if self._centroidal is None:
            raise self._missing("the centroidal momentum", "centroidal")
        return self._centroidal

    def point(self, key: tuple[str, tuple[float, float, float]]) -> PointKinematics:
        """The kinematics of a point, by its key :meth:`Requirements.point`."""
        try:
            return self._points[key]
        except KeyError:
            raise self._missing(f"point {key!r}", "points") from None

    def frame(self, name: str) -> FrameKinematics:
        """The kinematics of a frame requested in ``Requirements(frames=...)``."""
        try:
            return self._frames[name]
        except KeyError:
            raise self._missing(f"frame {name!r}", "frames") from None

    @property
    def actuated_q(self) -> np.ndarray:
        """Positions of the actuated joints, τ order, rad."""
        return self.q[self.model.actuated_position_indices]

    @property
    def actuated_v(self) -> np.ndarray:
        """Velocities of the actuated joints, τ order, rad/s."""
        return self.v[self.model.actuated_velocity_indices]


def calc_robot_state(
    model: RobotModel,
    requirements: Requirements,
    x: np.ndarray,
    plant_context=None,
    accelerations_in_flight: np.ndarray | None = None,
) -> RobotState:
    """Computes a :class:`RobotState` at the plant state x = [q; ν].

    Args:
        model: The robot model.
        requirements: What to compute.
        x: (nq + nv,) plant state.
        plant_context: A Context of ``model.plant`` to compute in (it is
            overwritten); None makes a new one.
        accelerations_in_flight: (D, nv) or (D·nv,) ν̇ of the commands in flight,
            oldest first (see :attr:`RobotState.accelerations_in_flight`), or None
            for none.

    Raises:
        InvalidInputError: for a wrongly sized or non-finite state.
    """
    plant = model.plant
    x = np.array(x, dtype=float)  # a copy: the state keeps its own q and ν
    nq = model.nq
    if x.shape != (nq + model.nv,):
        raise InvalidInputError(
            f"state input has size {x.reshape(-1).shape[0]}, expected nq + nv = {nq + model.nv}"
        )
    if not np.isfinite(x).all():
        bad = np.flatnonzero(~np.isfinite(x))
        raise InvalidInputError(f"state input contains NaN or inf at indices {bad.tolist()}")
    ctx = plant.CreateDefaultContext() if plant_context is None else plant_context
    plant.SetPositionsAndVelocities(ctx, x)
    x.setflags(write=False)
    q, v = x[:nq], x[nq:]  # read-only views
    req = requirements
    W = model.world_frame
    frames_by_name = model._frame_objects
    base_rows = model._base_rows
    need_dynamics = req.dynamics or (base_rows is not None and (req.com or req.centroidal))
    dynamics = None
    if need_dynamics:
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        n = Cv - tau_g + model.damping * v
        for array in (M, Cv, tau_g, n):
            array.setflags(write=False)
        dynamics = (M, Cv, tau_g, n)
    com = None
    if req.com or req.centroidal:
        p_WCom = plant.CalcCenterOfMassPositionInWorld(ctx)
        if base_rows is not None:
            lin = base_rows[1]
            J = dynamics[0][lin] * (1.0 / model.total_mass)
            Jdot_v = dynamics[1][lin] * (1.0 / model.total_mass)
        else:
            J = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, _KV, W, W)
            Jdot_v = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, _KV, W, W)
        v_WCom = J @ v
        for array in (p_WCom, v_WCom, J, Jdot_v):
            array.setflags(write=False)
        com = ComKinematics(p_WCom, v_WCom, J, Jdot_v)
    centroidal = None
    if req.centroidal:
        centroidal = _centroidal(model, ctx, dynamics, com, v)
    points = {}
    for frame_name, keys in _points_by_frame(req):
        frame = frames_by_name[frame_name]
        p_FP = model._point_arrays[req.points][frame_name]  # (3, n)
        X_WF = frame.CalcPoseInWorld(ctx)
        R_WF = X_WF.rotation().matrix()
        p_WP = R_WF @ p_FP + X_WF.translation()[:, None]
        J = plant.CalcJacobianTranslationalVelocity(ctx, _KV, frame, p_FP, W, W)
        Jdot_v = plant.CalcBiasTranslationalAcceleration(ctx, _KV, frame, p_FP, W, W)
        w_WF = frame.CalcSpatialVelocityInWorld(ctx).rotational()
        velocities = J @ v
        for array in (p_WP, J, Jdot_v, w_WF, R_WF, velocities):
            array.setflags(write=False)
        for k, key in enumerate(keys):
            points[key] = PointKinematics(
                p_WP=p_WP[:, k],
                v_WP=velocities[3 * k : 3 * k + 3],
                J_WP=J[3 * k : 3 * k + 3],
                Jdot_v=Jdot_v[:, k],
                w_WF=w_WF,
                R_WF=R_WF,
            )
    frames = {}
    origin = _ORIGIN
    for frame_name in req.frames:
        frame = frames_by_name[frame_name]
        X_WF = frame.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(ctx, _KV, frame, origin, W, W)
        bias = plant.CalcBiasSpatialAcceleration(ctx, _KV, frame, origin, W, W).get_coeffs()
        V = J @ v
        R_WF = X_WF.rotation().matrix()
        p_WF = X_WF.translation()
        for array in (J, bias, V, R_WF, p_WF):
            array.setflags(write=False)
        frames[frame_name] = FrameKinematics(
            R_WF=R_WF, p_WF=p_WF, w_WF=V[:3], v_WF=V[3:], J=J, Jdot_v=bias
        )
    if accelerations_in_flight is None:
        in_flight = np.zeros((0, model.nv))
    else:
        in_flight = np.array(accelerations_in_flight, dtype=float)
        if in_flight.size % model.nv:
            raise InvalidInputError(
                f"accelerations_in_flight of size {in_flight.size}: expected a multiple of "
                f"nv = {model.nv}"
            )
        in_flight = in_flight.reshape(-1, model.nv)
        in_flight.setflags(write=False)
    return RobotState(
        model=model,
        q=q,
        v=v,
        requirements=req,
        accelerations_in_flight=in_flight,
        _dynamics=dynamics if req.dynamics else None,
        _com=com if req.com else None,
        _centroidal=centroidal,
        _points=MappingProxyType(points),
        _frames=MappingProxyType(frames),
    )


_ORIGIN = np.zeros(3)
#: No command in flight (a loop without delay), for the default robot state.
_NO_COMMANDS = np.zeros((0, 0))
_NO_COMMANDS.setflags(write=False)


def _ro(array) -> np.ndarray:
    array = np.asarray(array)
    array.setflags(write=False)
    return array


@functools.lru_cache(maxsize=256)
def _points_by_frame(requirements: Requirements) -> tuple:
    """The requested points grouped by frame: ((frame, (key, ...)), ...), computed once."""
    by_frame: dict[str, list] = {}
    for key in requirements.points:
        by_frame.setdefault(key[0], []).append(key)
    return tuple((frame, tuple(keys)) for frame, keys in by_frame.items())


def _centroidal(model, ctx, dynamics, com: ComKinematics, v) -> CentroidalKinematics:
    """k_G = A ν and its drift.

    Floating base (one tree, base velocities [ω_WB; v_WB] in W): the base rows
    of M ν are the momentum about the base origin Bo, so with r = p_WBo − p_WG,
    A = M_ang + [r]× M_lin and, from Newton–Euler about a moving point,
    k̇_G = (Mν̇ + Cν)_ang + r × (Mν̇ + Cν)_lin, i.e. Adot_v = Cν_ang + r × Cν_lin.
    Otherwise: the sum over bodies of I_W ω + m (p − p_G) × v (slower).
    """
    if model._base_rows is not None:
        ang, lin = model._base_rows
        M, Cv = dynamics[0], dynamics[1]
        p_WBo = model.base_body.EvalPoseInWorld(ctx).translation()
        r = p_WBo - com.p_WCom
        rx = skew(r)
        A = M[ang, :] + rx @ M[lin, :]
        Adot_v = Cv[ang] + rx @ Cv[lin]
        return CentroidalKinematics(_ro(A @ v), _ro(A), _ro(Adot_v))
    return calc_centroidal_by_bodies(model, ctx, com.p_WCom, v)


def calc_centroidal_by_bodies(model, ctx, p_WG, v) -> CentroidalKinematics:
    """The centroidal angular momentum summed body by body (any robot; O(bodies) calls).

    k = Σ_b I_b,W ω_b + m_b (p_b − p_G) × v_b over body centers of mass b, and
    k̇ = Σ_b I_b,W α_b + ω_b × I_b,W ω_b + m_b (p_b − p_G) × a_b.
    """
    plant = model.plant
    W = model.world_frame
    A = np.zeros((3, model.nv))
    Adot_v = np.zeros(3)
    for i in range(1, plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(ctx)
        mass = M_BBo_B.get_mass()
        if mass <= 0:
            continue
        p_BoBcm_B = M_BBo_B.get_com()
        I_Bcm_B = M_BBo_B.Shift(p_BoBcm_B).CalcRotationalInertia().CopyToFullMatrix3()
        frame = body.body_frame()
        R_WB = frame.CalcRotationMatrixInWorld(ctx).matrix()
        I_W = R_WB @ I_Bcm_B @ R_WB.T
        J = plant.CalcJacobianSpatialVelocity(ctx, _KV, frame, p_BoBcm_B, W, W)
        bias = plant.CalcBiasSpatialAcceleration(ctx, _KV, frame, p_BoBcm_B, W, W).get_coeffs()
        p = frame.CalcPoseInWorld(ctx).multiply(p_BoBcm_B)
        rx = skew(p - p_WG)
        w = J[:3] @ v
        A += I_W @ J[:3] + mass * rx @ J[3:]
        Adot_v += I_W @ bias[:3] + np.cross(w, I_W @ w) + mass * rx @ bias[3:]
    return CentroidalKinematics(_ro(A @ v), _ro(A), _ro(Adot_v))


# ----- the system ------------------------------------------------------------------------------
class _PlantScratch:
    """A plant Context used to compute one tick's quantities (a per-Context cache value).

    It holds nothing that outlives a calculation, so a copy is a new Context.
    """

    def __init__(self, plant):
        self.plant = plant
        self.context = plant.CreateDefaultContext()

    def __deepcopy__(self, memo):
        return _PlantScratch(self.plant)


class RobotModelSystem(LeafSystem):
    """Computes, once per tick, every quantity the controller's terms declared.

    .. pydrake_system::

        name: RobotModelSystem
        input_ports:
        - state
        - accelerations_in_flight (when command_delay_periods > 0)
        output_ports:
        - robot_state

    ``state`` is the control plant's state vector [q; ν] (size nq + nv).
    ``accelerations_in_flight`` (D·nv, rad/s²) holds the ν̇ of the D commands
    sent that act before the next one (the server connects the controller's
    output of the same name: held state, no algebraic loop), so that terms can
    predict the state the next command acts on
    (:attr:`RobotState.accelerations_in_flight`). ``robot_state`` is an
    abstract, read-only :class:`RobotState`; it is recomputed only when an
    input changes. The plant Context it is computed
    in is a cache entry of this system, one per Context.

    Args:
        model: The robot model.
        requirements: The union of what the controller's terms read.
        command_delay_periods: D, the loop's command delay in control periods
            (0: no ``accelerations_in_flight`` input).

    Raises:
        ModelError: when a requirement names a frame the robot lacks.
    """

    def __init__(
        self,
        *,
        model: RobotModel,
        requirements: Requirements = Requirements(),
        command_delay_periods: int = 0,
    ):
        super().__init__()
        model.check_requirements(requirements)
        self.model = model
        self.requirements = requirements
        self.state_input = self.DeclareVectorInputPort("state", model.nq + model.nv)
        #: The commands in flight (None without a command delay).
        self.accelerations_in_flight_input = None
        tickets = {self.input_port_ticket(self.state_input.get_index())}
        if command_delay_periods:
            self.accelerations_in_flight_input = self.DeclareVectorInputPort(
                "accelerations_in_flight", command_delay_periods * model.nv
            )
            tickets.add(self.input_port_ticket(self.accelerations_in_flight_input.get_index()))
        self._scratch = self.DeclareCacheEntry(
            "plant_scratch_context",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(_PlantScratch(model.plant)),
                calc=lambda context, value: None,
            ),
            {self.nothing_ticket()},
        )
        x0 = np.concatenate(
            [model.plant.GetPositions(model.plant.CreateDefaultContext()), np.zeros(model.nv)]
        )
        self.robot_state_output = self.DeclareAbstractOutputPort(
            "robot_state",
            alloc=lambda: AbstractValue.Make(calc_robot_state(model, Requirements(), x0)),
            calc=self._calc_robot_state,
            prerequisites_of_calc=tickets,
        )

    def _calc_robot_state(self, context, output) -> None:
        scratch = self._scratch.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()
        port = self.accelerations_in_flight_input
        in_flight = None if port is None or not port.HasValue(context) else port.Eval(context)
        output.set_value(
            calc_robot_state(
                self.model,
                self.requirements,
                self.state_input.Eval(context),
                scratch.context,
                in_flight,
            )
        )

"""The robot model shared by every task and constraint of a controller.

:class:`RobotModel` holds what does not change while the robot moves: the
control plant, the base kind, the actuation matrix, the limits, frame and
joint lookups. :class:`RobotModelSystem` is the Drake system that, once per
control tick, copies the plant state from its input into a plant Context
owned by its own output value (one per system Context, never shared through
``self``), and hands that :class:`RobotState` to the tasks. A
:class:`RobotState` computes the expensive terms (mass matrix, bias, point
Jacobians) lazily, at most once per tick, whoever asks first.

Notation: Drake's monogram notation, e.g. ``p_WP`` is the position of point P
in the world W, ``J_WP`` its translational Jacobian with respect to ν.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from ocra_drake.exceptions import InvalidInputError, ModelError

_KV = JacobianWrtVariable.kV


class RobotModel:
    """Static facts about a robot, from a finalized control plant.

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
        self.B = plant.MakeActuationMatrix()
        self.torque_max = np.asarray(plant.GetEffortUpperLimits(), dtype=float)
        self.torque_min = np.asarray(plant.GetEffortLowerLimits(), dtype=float)
        actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
        bad = [
            a.name()
            for a, hi in zip(actuators, self.torque_max, strict=True)
            if not np.isfinite(hi)
        ]
        if bad:
            raise ModelError(f"actuators without a finite effort limit: {bad!r}")
        #: Actuated joint names, in actuator (= τ) order.
        self.actuated_joint_names = tuple(a.joint().name() for a in actuators)
        #: Velocity index of each actuated joint, in τ order.
        self.actuated_velocity_indices = np.array(
            [a.joint().velocity_start() for a in actuators], dtype=int
        )
        self.actuated_position_indices = np.array(
            [a.joint().position_start() for a in actuators], dtype=int
        )
        self.position_lower = np.asarray(plant.GetPositionLowerLimits())
        self.position_upper = np.asarray(plant.GetPositionUpperLimits())
        self.velocity_lower = np.asarray(plant.GetVelocityLowerLimits())
        self.velocity_upper = np.asarray(plant.GetVelocityUpperLimits())
        self.world_frame = plant.world_frame()
        #: Joint viscous damping per velocity, N·m·s/rad (Drake applies it in
        #: simulation but leaves it out of CalcBiasTerm, so n adds it).
        self.damping = np.zeros(self.nv)
        for i in plant.GetJointIndices():
            joint = plant.get_joint(i)
            if joint.num_velocities() > 0:
                start = joint.velocity_start()
                self.damping[start : start + joint.num_velocities()] = (
                    joint.default_damping_vector()
                )
        self.total_mass = plant.CalcTotalMass(plant.CreateDefaultContext())

        floating = sorted(plant.GetFloatingBaseBodies())
        self.is_floating = len(floating) > 0
        self.base_body = plant.get_body(floating[0]) if len(floating) == 1 else None
        # With one free root whose joint velocities are [ω_WB; v_WB] in W and a
        # single tree, rows 3:6 of M and of C(q,ν)ν are the total linear
        # momentum map and its drift: J_WCom = M[3:6]/m and J̇ν = (Cν)[3:6]/m.
        # That makes the CoM terms O(1) extra instead of O(bodies²).
        self._com_rows = None
        if self.base_body is not None and len(floating) == 1:
            joint = _free_joint_of(plant, self.base_body)
            one_tree = joint is not None and plant.num_bodies() - 1 == len(
                plant.GetBodiesKinematicallyAffectedBy([joint.index()])
            )
            if one_tree:
                start = joint.velocity_start()
                self._com_rows = slice(start + 3, start + 6)
        self._point_sets: dict[str, _PointSet] = {}
        self._frames: list[str] = []
        self._motion_frames: list[str] = []

    # ----- lookups ---------------------------------------------------------------------------
    def frame(self, name: str):
        """Returns the plant frame called ``name``.

        Raises:
            ModelError: naming the valid frames.
        """
        if not self.plant.HasFrameNamed(name):
            names = self.frame_names()
            close = difflib.get_close_matches(name, names, n=5, cutoff=0.5)
            bodies = self.body_names()
            hint = f"did you mean {close}? " if close else ""
            raise ModelError(
                f"no frame {name!r} in the robot; {hint}body frames: {bodies} "
                f"({len(names)} frames in all, listed by RobotModel.frame_names())"
            )
        return self.plant.GetFrameByName(name)

    def body_names(self) -> list[str]:
        """Names of the robot's bodies (each is also a frame name), sorted."""
        from pydrake.multibody.tree import BodyIndex

        plant = self.plant
        return sorted(plant.get_body(BodyIndex(i)).name() for i in range(1, plant.num_bodies()))

    def frame_names(self) -> list[str]:
        """All frame names of the plant, sorted."""
        plant = self.plant
        return sorted({plant.get_frame(i).name() for i in _frame_indices(plant)})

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

    # ----- batched point kinematics ----------------------------------------------------------
    def register_point(self, frame_name: str, p_FP: np.ndarray) -> tuple[str, int]:
        """Registers a point fixed in a frame whose kinematics tasks need each tick.

        All points registered on one frame are computed together (one
        Jacobian and one bias call per frame and tick).

        Args:
            frame_name: The frame F the point is fixed in.
            p_FP: (3,) position of P in F, m.

        Returns:
            A key for :meth:`RobotState.point_kinematics`.
        """
        self.frame(frame_name)
        p_FP = np.asarray(p_FP, dtype=float).reshape(3)
        points = self._point_sets.setdefault(frame_name, _PointSet(frame_name, []))
        for i, p in enumerate(points.points):
            if np.array_equal(p, p_FP):
                return frame_name, i
        points.points.append(p_FP)
        return frame_name, len(points.points) - 1

    def register_frame_motion(self, frame_name: str) -> str:
        """Registers a frame whose pose and angular velocity are needed each tick."""
        self.frame(frame_name)
        if frame_name not in self._motion_frames:
            self._motion_frames.append(frame_name)
        return frame_name

    def register_frame(self, frame_name: str) -> str:
        """Registers a frame whose orientation kinematics tasks need each tick."""
        self.frame(frame_name)
        if frame_name not in self._frames:
            self._frames.append(frame_name)
        return frame_name

    def __deepcopy__(self, memo):
        # A RobotModel is immutable after construction (apart from point
        # registration, which happens at build time): share it.
        return self


def _frame_indices(plant):
    from pydrake.multibody.tree import FrameIndex

    return [FrameIndex(i) for i in range(plant.num_frames())]


def _free_joint_of(plant, body):
    from pydrake.multibody.tree import JointIndex

    for i in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(i))
        if joint.child_body().index() == body.index() and joint.type_name() in (
            "quaternion_floating",
            "rpy_floating",
        ):
            return joint
    return None


@dataclass
class _PointSet:
    frame_name: str
    points: list


@dataclass(frozen=True)
class PointKinematics:
    """Kinematics of one point P fixed in a frame, in the world frame.

    Attributes:
        p_WP: (3,) position, m.
        v_WP: (3,) velocity, m/s.
        J_WP: (3, nv) translational Jacobian with respect to ν.
        Jdot_v: (3,) bias acceleration J̇ν, m/s².
    """

    p_WP: np.ndarray
    v_WP: np.ndarray
    J_WP: np.ndarray
    Jdot_v: np.ndarray


@dataclass(frozen=True)
class FrameKinematics:
    """Orientation kinematics of a frame F in the world.

    Attributes:
        R_WF: (3, 3) rotation matrix.
        w_WF: (3,) angular velocity, rad/s.
        J_w: (3, nv) angular-velocity Jacobian with respect to ν.
        Jdot_v: (3,) angular bias acceleration, rad/s².
    """

    R_WF: np.ndarray
    w_WF: np.ndarray
    J_w: np.ndarray
    Jdot_v: np.ndarray


class RobotState:
    """The robot's state at one control tick, with lazily cached dynamics terms.

    Obtained from :class:`RobotModelSystem`'s ``robot_state`` output. Do not
    keep it across ticks: the next tick overwrites it.

    Attributes:
        model: The :class:`RobotModel`.
        context: The plant Context holding this tick's q and ν.
        q: (nq,) positions. v: (nv,) velocities.
    """

    def __init__(self, model: RobotModel):
        self.model = model
        self.context = model.plant.CreateDefaultContext()
        self.q = model.plant.GetPositions(self.context)
        self.v = model.plant.GetVelocities(self.context)
        self.tick = -1
        self._cache: dict = {}

    def __deepcopy__(self, memo):
        # Each Context of the model system gets its own plant Context.
        return RobotState(self.model)

    def set_state(self, x: np.ndarray) -> None:
        """Sets q and ν from the plant state vector x = [q; ν] and clears the cache."""
        model = self.model
        if x.shape != (model.nq + model.nv,):
            raise InvalidInputError(
                f"state input has size {x.shape[0]}, expected nq + nv = {model.nq + model.nv}"
            )
        if not np.all(np.isfinite(x)):
            raise InvalidInputError(f"state input contains NaN or inf: {x!r}")
        model.plant.SetPositionsAndVelocities(self.context, x)
        self.q = x[: model.nq].copy()
        self.v = x[model.nq :].copy()
        self.tick += 1
        self._cache.clear()

    def precompute(self) -> None:
        """Computes every term the registered tasks and constraints will ask for.

        Calling it is optional (everything is computed lazily); the
        controller calls it first so that its timing separates the model
        update from the task terms.
        """
        self.nonlinear_terms()
        self.mass_matrix()
        self.com()
        for frame_name, points in self.model._point_sets.items():
            if points.points:
                self.point_kinematics((frame_name, 0))
        for frame_name in self.model._frames:
            self.frame_kinematics(frame_name)
        for frame_name in self.model._motion_frames:
            self.frame_motion(frame_name)

    # ----- dynamics ---------------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        """M(q), (nv, nv)."""
        M = self._cache.get("M")
        if M is None:
            M = self._cache["M"] = self.model.plant.CalcMassMatrix(self.context)
        return M

    def coriolis(self) -> np.ndarray:
        """C(q, ν)ν, (nv,) (no gravity)."""
        c = self._cache.get("Cv")
        if c is None:
            c = self._cache["Cv"] = self.model.plant.CalcBiasTerm(self.context)
        return c

    def gravity_force(self) -> np.ndarray:
        """τ_g(q), the generalized gravity force, (nv,) (Drake sign: M ν̇ + Cν = τ_g + ...)."""
        g = self._cache.get("tau_g")
        if g is None:
            g = self._cache["tau_g"] = self.model.plant.CalcGravityGeneralizedForces(self.context)
        return g

    def nonlinear_terms(self) -> np.ndarray:
        """n(q, ν) = C(q, ν)ν − τ_g(q) + D ν, so that M ν̇ + n = B τ + Σ Jᵀ f.

        D is the joints' viscous damping (:attr:`RobotModel.damping`).
        """
        n = self._cache.get("n")
        if n is None:
            n = self._cache["n"] = (
                self.coriolis() - self.gravity_force() + self.model.damping * self.v
            )
        return n

    # ----- kinematics -------------------------------------------------------------------------
    def com(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (p_WCom (3,), J_WCom (3, nv), J̇ν (3,)) of the whole robot."""
        cached = self._cache.get("com")
        if cached is not None:
            return cached
        model, plant, ctx = self.model, self.model.plant, self.context
        p_WCom = plant.CalcCenterOfMassPositionInWorld(ctx)
        rows = model._com_rows
        if rows is not None:
            J = self.mass_matrix()[rows, :] / model.total_mass
            Jdot_v = self.coriolis()[rows] / model.total_mass
        else:
            W = model.world_frame
            J = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, _KV, W, W)
            Jdot_v = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, _KV, W, W)
        cached = self._cache["com"] = (p_WCom, J, Jdot_v)
        return cached

    def point_kinematics(self, key: tuple[str, int]) -> PointKinematics:
        """Kinematics of a point registered with :meth:`RobotModel.register_point`."""
        frame_name, i = key
        per_frame = self._cache.get(("points", frame_name))
        if per_frame is None:
            per_frame = self._cache[("points", frame_name)] = self._calc_points(frame_name)
        return per_frame[i]

    def _calc_points(self, frame_name: str) -> list[PointKinematics]:
        model, plant, ctx = self.model, self.model.plant, self.context
        frame = plant.GetFrameByName(frame_name)
        W = model.world_frame
        p_FP = np.array(model._point_sets[frame_name].points).T  # (3, n)
        n = p_FP.shape[1]
        X_WF = frame.CalcPoseInWorld(ctx)
        p_WP = X_WF.multiply(p_FP)
        J = plant.CalcJacobianTranslationalVelocity(ctx, _KV, frame, p_FP, W, W)
        Jdot_v = plant.CalcBiasTranslationalAcceleration(ctx, _KV, frame, p_FP, W, W)
        v = J @ self.v
        return [
            PointKinematics(
                p_WP=p_WP[:, k].copy(),
                v_WP=v[3 * k : 3 * k + 3],
                J_WP=J[3 * k : 3 * k + 3],
                Jdot_v=Jdot_v[:, k].copy(),
            )
            for k in range(n)
        ]

    def frame_motion(self, frame_name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_WF (3, 3), p_WFo (3,), ω_WF (3,)) of a frame, cached per tick."""
        cached = self._cache.get(("motion", frame_name))
        if cached is None:
            frame = self.model.plant.GetFrameByName(frame_name)
            X_WF = frame.CalcPoseInWorld(self.context)
            w_WF = frame.CalcSpatialVelocityInWorld(self.context).rotational()
            cached = (X_WF.rotation().matrix(), X_WF.translation(), w_WF)
            self._cache[("motion", frame_name)] = cached
        return cached

    def frame_kinematics(self, frame_name: str) -> FrameKinematics:
        """Orientation kinematics of a frame (cached per tick)."""
        cached = self._cache.get(("frame", frame_name))
        if cached is not None:
            return cached
        model, plant, ctx = self.model, self.model.plant, self.context
        frame = plant.GetFrameByName(frame_name)
        W = model.world_frame
        R_WF = frame.CalcRotationMatrixInWorld(ctx).matrix()
        J_w = plant.CalcJacobianAngularVelocity(ctx, _KV, frame, W, W)
        bias = plant.CalcBiasSpatialAcceleration(ctx, _KV, frame, np.zeros(3), W, W)
        cached = FrameKinematics(
            R_WF=R_WF, w_WF=J_w @ self.v, J_w=J_w, Jdot_v=np.asarray(bias.rotational())
        )
        self._cache[("frame", frame_name)] = cached
        return cached

    @property
    def actuated_q(self) -> np.ndarray:
        """Positions of the actuated joints, τ order, rad."""
        return self.q[self.model.actuated_position_indices]

    @property
    def actuated_v(self) -> np.ndarray:
        """Velocities of the actuated joints, τ order, rad/s."""
        return self.v[self.model.actuated_velocity_indices]


class RobotModelSystem(LeafSystem):
    """Sets the control plant's Context from the measured state, once per tick.

    .. pydrake_system::

        name: RobotModelSystem
        input_ports:
        - state
        output_ports:
        - robot_state

    ``state`` is the plant state vector [q; ν] (size nq + nv of the control
    plant). ``robot_state`` is an abstract :class:`RobotState` that every
    task and constraint reads; it is recomputed only when ``state`` changes.

    Args:
        model: The robot model.
    """

    def __init__(self, *, model: RobotModel):
        super().__init__()
        self.model = model
        self.state_input = self.DeclareVectorInputPort("state", model.nq + model.nv)
        self.robot_state_output = self.DeclareAbstractOutputPort(
            "robot_state",
            alloc=lambda: AbstractValue.Make(RobotState(model)),
            calc=self._calc_robot_state,
            prerequisites_of_calc={self.input_port_ticket(self.state_input.get_index())},
        )

    def _calc_robot_state(self, context, output) -> None:
        robot_state = output.get_mutable_value()
        robot_state.set_state(self.state_input.Eval(context))

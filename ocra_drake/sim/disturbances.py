"""Disturbances of the simulated robot: pushes, solver outages, joint friction, sensor noise.

Each is a small system that :func:`ocra_drake.sim.run.build_simulation` wires
between the plant and the controller when its :class:`~ocra_drake.sim.SimScenario`
field asks for it (the masses are scaled in the plant itself, and the actuator
delay is Drake's ``DiscreteTimeDelay``).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from ocra_drake.exceptions import InvalidInputError


class PushSource(LeafSystem):
    """Pushes: constant forces on bodies of a plant during time windows.

    .. pydrake_system::

        name: PushSource
        output_ports:
        - spatial_forces

    ``spatial_forces`` is a list of ``ExternallyAppliedSpatialForce`` for the
    plant's ``applied_spatial_force`` input: each push acting at the current
    time, at its body's origin, in world axes.

    Args:
        plant: The simulated plant.
        pushes: (body name, force (3,) N in world axes, start s, duration s), each.

    Raises:
        InvalidInputError: naming a bad push (unknown body, non-finite force,
            negative time).
    """

    def __init__(self, *, plant, pushes):
        super().__init__()
        self._pushes = []
        for body_name, force, start, duration in pushes:
            if not plant.HasBodyNamed(body_name):
                raise InvalidInputError(f"push: no body {body_name!r} in the simulated plant")
            force = np.asarray(force, dtype=float).reshape(-1)
            if force.shape != (3,) or not np.all(np.isfinite(force)):
                raise InvalidInputError(f"push on {body_name!r}: force={force!r}: expected 3 N")
            if not (np.isfinite(start) and start >= 0 and np.isfinite(duration) and duration > 0):
                raise InvalidInputError(
                    f"push on {body_name!r}: start={start!r}, duration={duration!r}: expected "
                    "start >= 0 and duration > 0 s"
                )
            body = plant.GetBodyByName(body_name)
            self._pushes.append((body.index(), force, float(start), float(start + duration)))
        self.spatial_forces_output = self.DeclareAbstractOutputPort(
            "spatial_forces",
            alloc=lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            calc=self._calc_forces,
        )

    def _calc_forces(self, context, output) -> None:
        t = context.get_time()
        forces = []
        for body_index, force, start, stop in self._pushes:
            if start <= t < stop:
                applied = ExternallyAppliedSpatialForce()
                applied.body_index = body_index
                applied.p_BoBq_B = np.zeros(3)
                applied.F_Bq_W = SpatialForce(np.zeros(3), force)
                forces.append(applied)
        output.set_value(forces)


def in_outage_of(window, t: float) -> bool:
    """Whether a tick at ``t`` falls in the outage ``window`` (start, stop) (None: no
    outage). Ticks land on multiples of the period, which a window's ends computed in
    floating point miss by round-off (0.2 + 0.4 = 0.6000000000000001): a tolerance of
    1 ns keeps a 400 ms outage 400 ticks long."""
    return window is not None and window[0] - 1e-9 <= t < window[1] - 1e-9


class QpOutage(LeafSystem):
    """A solver outage on purpose: 0 on the ``qp_enabled`` output during a time window.

    .. pydrake_system::

        name: QpOutage
        output_ports:
        - qp_enabled

    Args:
        start: When the outage starts, s (≥ 0).
        duration: How long it lasts, s (> 0).
    """

    def __init__(self, *, start: float, duration: float):
        super().__init__()
        if not (np.isfinite(start) and start >= 0 and np.isfinite(duration) and duration > 0):
            raise InvalidInputError(
                f"solver outage: start={start!r}, duration={duration!r}: expected start >= 0 "
                "and duration > 0 s"
            )
        self._window = (float(start), float(start + duration))
        self.qp_enabled_output = self.DeclareVectorOutputPort("qp_enabled", 1, self._calc)

    def _calc(self, context, output) -> None:
        output.SetAtIndex(0, 0.0 if in_outage_of(self._window, context.get_time()) else 1.0)


#: The velocity scale v0 of :class:`JointFriction`'s smooth Coulomb law, rad/s: the
#: friction reaches 76 % of its level at |v| = v0 (tanh(1)) and 96 % at 2 v0.
FRICTION_VELOCITY = 0.01


class JointFriction(LeafSystem):
    """Coulomb friction on every one-degree-of-freedom joint, smoothed: τ_f = −F tanh(v/v0).

    .. pydrake_system::

        name: JointFriction
        input_ports:
        - state
        output_ports:
        - generalized_force

    ``state`` is the plant's state [q; ν] (its ``state`` output, whole plant);
    ``generalized_force`` (nv,) N·m goes to the plant's
    ``applied_generalized_force`` input: −F tanh(ν_j / v0) on every revolute or
    prismatic joint's velocity ν_j, 0 on the floating base. The controller's
    model knows only the joints' viscous damping, not this friction.

    Args:
        plant: The simulated plant (finalized).
        friction: F, the Coulomb friction level, N·m, in [0, 100].
        velocity_scale: v0, rad/s, > 0 (default :data:`FRICTION_VELOCITY`).

    Raises:
        InvalidInputError: for a friction level or velocity scale out of range.
    """

    def __init__(self, *, plant, friction: float, velocity_scale: float = FRICTION_VELOCITY):
        super().__init__()
        if not (np.isfinite(friction) and 0.0 <= friction <= 100.0):
            raise InvalidInputError(
                f"joint friction: friction={friction!r}: expected a level in [0, 100] N·m"
            )
        if not (np.isfinite(velocity_scale) and velocity_scale > 0.0):
            raise InvalidInputError(
                f"joint friction: velocity_scale={velocity_scale!r}: expected > 0 rad/s"
            )
        self._friction = float(friction)
        self._v0 = float(velocity_scale)
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
        self._dofs = np.array(
            [j.velocity_start() for j in joints if j.num_velocities() == 1], dtype=int
        )
        self.state_input = self.DeclareVectorInputPort("state", self._nq + self._nv)
        self.generalized_force_output = self.DeclareVectorOutputPort(
            "generalized_force", self._nv, self._calc
        )

    def _calc(self, context, output) -> None:
        v = self.state_input.Eval(context)[self._nq :]
        tau = np.zeros(self._nv)
        tau[self._dofs] = -self._friction * np.tanh(v[self._dofs] / self._v0)
        output.SetFromVector(tau)


def check_state_noise(noise) -> tuple[float, float, int]:
    """The (σ_q rad, σ_v rad/s, seed) of a ``state_noise`` setting, checked.

    Raises:
        InvalidInputError: for a setting that is not 3 numbers σ_q ≥ 0, σ_v ≥ 0
            and an integer seed ≥ 0.
    """
    values = list(noise)
    if len(values) != 3:
        raise InvalidInputError(
            f"state_noise={noise!r}: expected [sigma_q rad, sigma_v rad/s, seed]"
        )
    sigma_q, sigma_v, seed = values
    for name, sigma in (("sigma_q", sigma_q), ("sigma_v", sigma_v)):
        if not (isinstance(sigma, (int, float)) and np.isfinite(sigma) and 0 <= sigma <= 1.0):
            raise InvalidInputError(
                f"state_noise: {name}={sigma!r}: expected a standard deviation in [0, 1]"
            )
    if not (float(seed).is_integer() and seed >= 0):
        raise InvalidInputError(f"state_noise: seed={seed!r}: expected an integer >= 0")
    return float(sigma_q), float(sigma_v), int(seed)


class StateNoise(LeafSystem):
    """Gaussian noise on the measured joint positions and velocities (the encoders).

    .. pydrake_system::

        name: StateNoise
        input_ports:
        - state
        output_ports:
        - noisy_state

    ``noisy_state`` is ``state`` ([q; ν] of one robot, the controller's layout)
    plus independent zero-mean Gaussian noise of standard deviation σ_q (rad)
    on every one-degree-of-freedom joint's position and σ_v (rad/s) on its
    velocity. The floating base (a state estimator's output, not an encoder)
    is passed through exact. The noise is drawn once per sample period
    (k = floor(t / period)) from a generator seeded with (seed, k): the same
    seed gives the same noise in every run, whatever the simulator's steps.

    Args:
        plant: A finalized plant with the robot (the layout of ``state``).
        model_instance: The robot's model instance in ``plant``.
        sigma_q: σ_q, rad, in [0, 1].
        sigma_v: σ_v, rad/s, in [0, 1].
        seed: Integer ≥ 0.
        period: How often a new sample is drawn, s (the control period).

    Raises:
        InvalidInputError: for a bad σ, seed or period.
    """

    def __init__(self, *, plant, model_instance, sigma_q, sigma_v, seed, period):
        super().__init__()
        sigma_q, sigma_v, seed = check_state_noise([sigma_q, sigma_v, seed])
        if not (np.isfinite(period) and period > 0):
            raise InvalidInputError(f"state noise: period={period!r}: expected > 0 s")
        self._sigma_q, self._sigma_v, self._seed = sigma_q, sigma_v, seed
        self._period = float(period)
        nq = plant.num_positions(model_instance)
        nv = plant.num_velocities(model_instance)
        self._nq = nq
        # Positions/velocities of the instance's 1-dof joints, in the instance's layout.
        q_start = min(
            (plant.get_joint(j).position_start() for j in plant.GetJointIndices(model_instance)),
            default=0,
        )
        v_start = min(
            (plant.get_joint(j).velocity_start() for j in plant.GetJointIndices(model_instance)),
            default=0,
        )
        joints = [
            plant.get_joint(j)
            for j in plant.GetJointIndices(model_instance)
            if plant.get_joint(j).num_velocities() == 1
        ]
        self._q_dofs = np.array([j.position_start() - q_start for j in joints], dtype=int)
        self._v_dofs = np.array([j.velocity_start() - v_start for j in joints], dtype=int)
        self._cache: tuple[int, np.ndarray] | None = None
        self.state_input = self.DeclareVectorInputPort("state", nq + nv)
        self.noisy_state_output = self.DeclareVectorOutputPort("noisy_state", nq + nv, self._calc)

    def noise(self, k: int) -> np.ndarray:
        """The noise added during sample period ``k`` ((nq + nv,) rad and rad/s)."""
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        rng = np.random.default_rng([self._seed, k])
        n = np.zeros(self.state_input.size())
        n[self._q_dofs] = self._sigma_q * rng.standard_normal(self._q_dofs.size)
        n[self._nq + self._v_dofs] = self._sigma_v * rng.standard_normal(self._v_dofs.size)
        self._cache = (k, n)
        return n

    def _calc(self, context, output) -> None:
        k = int(np.floor(context.get_time() / self._period + 1e-9))
        output.SetFromVector(self.state_input.Eval(context) + self.noise(k))

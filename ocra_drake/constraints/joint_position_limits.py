"""Joint position limits as bounds on the actuated joints' accelerations (on by default).

The QP chooses the accelerations once per control period, so a position limit
q_min ≤ q ≤ q_max is enforced as a bound on each actuated joint's acceleration
(one row on the ``DV`` block per joint with a finite limit). Two methods:
``"viability"`` (the default; Del Prete, IEEE RA-L 3(1), 2018: the next sample
is inside the limits and the joint can still stop, braking at a deceleration
derived from the torque limits, :func:`braking_decelerations`) and ``"ocra"``
(OCRA's horizon formula), each for an ``"exact"`` or ``"semi_implicit"``
integration model (``"both"``, the default, takes the smaller bound), with a
fallback that keeps lower ≤ upper and the QP feasible after a push.

The derivation of every bound, and why viability is the default, is in
``docs/joint_limits.md``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.base import ConstraintConfig, ConstraintSystem, ConstraintTerm
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, ParamKind, XmlParam, XmlRules
from ocra_drake.terms import DV, ConstraintSet, KernelEntry, LinearConstraint, RowBlock

#: The methods of :class:`JointPositionLimitsConfig`.
POSITION_LIMIT_METHODS = ("viability", "ocra")
#: How the next sample is predicted from the acceleration held over a period.
INTEGRATION_MODELS = ("both", "exact", "semi_implicit")
#: OCRA's default horizon, in control periods.
DEFAULT_HORIZON_PERIODS = 10
#: Default fraction s of the torque left after the bias that braking may use.
DEFAULT_BRAKING_FRACTION = 0.5
#: Default floor of the deceleration bounds A, rad/s².
DEFAULT_MIN_DECELERATION = 1.0


def check_scalar_field(config, field_name: str, **limits) -> None:
    """Stores a scalar field as a float checked by ``normalize_rows``; refuses sequences."""
    value = getattr(config, field_name)
    if value is not None and np.ndim(value) != 0:
        raise config.fail(field_name, f"{field_name}={value!r}: expected one number")
    config.normalize_rows(field_name, **limits)


def predicted_joint_state(state, q_index, v_index, period: float):
    """Where the joints will be when the command computed at this tick starts to act.

    In a loop with a command delay of D control periods, the D commands
    already sent (``state.accelerations_in_flight``, oldest first; a failed
    QP's row, NaN, counts as 0) act before this tick's does. Each moves
    every joint by one period,

        v⁺ = v + Δt a,    q⁺ = q + Δt v + c Δt² a,

    with c = ½ for a held acceleration ("exact") and c = 1 for Drake's
    semi-implicit step (q⁺ = q + Δt v⁺). Bounds computed from the predicted
    state are those of the state the new command acts on. With D = 0 (a
    Drake Diagram whose controller feeds a discrete MultibodyPlant directly:
    the plant's step from the measured state uses the command computed from
    it) this is the measured state.

    Args:
        state: The :class:`~ocra_drake.model.RobotState`.
        q_index, v_index: The joints' position and velocity indices.
        period: The control period Δt, s.

    Returns:
        (q_exact, q_semi_implicit, v⁺): the positions predicted by each
        integration model and the predicted velocities.
    """
    q, v = state.q[q_index], state.v[v_index]
    q_exact = q_semi = q
    dt = period
    for a in state.accelerations_in_flight[:, v_index]:
        a = np.where(np.isfinite(a), a, 0.0)
        q_exact = q_exact + dt * v + 0.5 * dt * dt * a
        v = v + dt * a
        q_semi = q_semi + dt * v
    return q_exact, q_semi, v


@dataclass(frozen=True, kw_only=True)
class JointPositionLimitsConfig(ConstraintConfig):
    """Joint position limits as acceleration bounds.

    Attributes:
        method: "viability" (Del Prete 2018, the default) or "ocra" (OCRA's
            horizon formula with its braking tightening).
        horizon: OCRA's prediction horizon h, s (≥ the control period);
            None: :data:`DEFAULT_HORIZON_PERIODS` control periods. Only
            used by "ocra".
        integration: How the next sample follows from the acceleration:
            "exact" (constant acceleration over the period, Del Prete's
            model, a torque-controlled robot), "semi_implicit" (q⁺ = q +
            Δt q̇⁺, Drake's discrete plants) or "both" (the default: bounds
            safe for either).
        margin: Distance kept from each limit, rad (≥ 0).
        braking_fraction: Fraction s ∈ (0, 1] of the torque left after the
            bias n(q, ν) that a joint's deceleration bound A may count on.
        min_deceleration: Floor of the deceleration bounds A, rad/s² (> 0).

    The bounds are taken at the state the command will act on
    (:func:`predicted_joint_state`): the measured one in a loop without command
    delay (a Drake Diagram with a discrete MultibodyPlant), else the state the
    commands in flight lead to.
    """

    #: Left out by ``WholeBodyController(joint_limits=False)``.
    joint_limit: ClassVar[bool] = True

    method: str = "viability"
    horizon: float | None = None
    integration: str = "both"
    margin: float = 0.0
    braking_fraction: float = DEFAULT_BRAKING_FRACTION
    min_deceleration: float = DEFAULT_MIN_DECELERATION

    def validate(self) -> None:
        super().validate()
        if self.method not in POSITION_LIMIT_METHODS:
            raise self.fail(
                "method",
                f"method={self.method!r}: valid choices are {', '.join(POSITION_LIMIT_METHODS)}",
            )
        if self.integration not in INTEGRATION_MODELS:
            raise self.fail(
                "integration",
                f"integration={self.integration!r}: valid choices are "
                f"{', '.join(INTEGRATION_MODELS)}",
            )
        check_scalar_field(self, "horizon", minimum=0.0, strict=True, allow_none=True, unit="s")
        check_scalar_field(self, "margin", minimum=0.0, unit="rad")
        check_scalar_field(self, "braking_fraction", minimum=0.0, strict=True, maximum=1.0)
        check_scalar_field(self, "min_deceleration", minimum=0.0, strict=True, unit="rad/s²")


def outboard_joints(model) -> np.ndarray:
    """out[i, k]: whether actuated joint k is outboard of (carried by) actuated joint i.

    Args:
        model: The robot model (τ order).
    """
    plant = model.plant
    joints = [plant.get_joint_actuator(a).joint() for a in plant.GetJointActuatorIndices()]
    out = np.zeros((len(joints), len(joints)), dtype=bool)
    for i, joint in enumerate(joints):
        bodies = set(plant.GetBodiesKinematicallyAffectedBy([joint.index()]))
        for k, other in enumerate(joints):
            out[i, k] = k != i and other.child_body().index() in bodies
    return out


class BrakingDecelerations(NamedTuple):
    """Deceleration bounds of the actuated joints, τ order, rad/s² (see the module doc).

    Attributes:
        planned_plus, planned_minus: A⁺, A⁻, braking with every motor of the
            chain within its limits, for a joint moving toward positive (+) or
            negative (−) positions.
        maximal_plus, maximal_minus: Ā⁺, Ā⁻, braking with the joint's own
            motor while its ancestors hold (≥ the planned ones).
    """

    planned_plus: np.ndarray
    planned_minus: np.ndarray
    maximal_plus: np.ndarray
    maximal_minus: np.ndarray

    def select(self, joints) -> BrakingDecelerations:
        """The bounds of some joints (τ indices)."""
        return BrakingDecelerations(*(x[joints] for x in self))


class JointChains:
    """Which actuated joints brake together: the (k, i) pairs of one chain (built once).

    Args:
        model: The robot model.

    Attributes:
        outboard: :func:`outboard_joints` of the model.
    """

    def __init__(self, model):
        self.outboard = outboard_joints(model)
        na = len(self.outboard)
        itself = np.eye(na, dtype=bool)
        self.velocity_indices = model.actuated_velocity_indices
        #: For the planned bounds: k = i, its ancestors and its descendants.
        self.chain = self._pairs(self.outboard | self.outboard.T | itself)
        #: For the maximal bounds: k = i and its ancestors.
        self.carriers = self._pairs(self.outboard | itself)
        #: Both, concatenated (the carriers' starts shifted), for one pass over M.
        count = len(self.chain[0])
        self.pairs = (
            *(
                np.concatenate([a, b])
                for a, b in zip(self.chain[:3], self.carriers[:3], strict=True)
            ),
            np.concatenate([self.chain[3], count + self.carriers[3]]),
        )
        #: (state, arguments, result) of the last :meth:`decelerations`.
        self._last = None

    def decelerations(
        self, state, tau_min, tau_max, fraction: float, minimum: float
    ) -> BrakingDecelerations:
        """:func:`braking_decelerations` at ``state``, computed once per state.

        The position and velocity limits both read the decelerations of one
        tick's state: the last result is kept with the state object it was
        computed from (a :class:`~ocra_drake.model.RobotState` is read-only
        and new at every tick, so the same object means the same numbers) and
        the arguments, and returned while both are the same.
        """
        key = (float(fraction), float(minimum), tau_min.tobytes(), tau_max.tobytes())
        last = self._last
        if last is not None and last[0] is state and last[1] == key:
            return last[2]
        result = braking_decelerations(state, self, tau_min, tau_max, fraction, minimum)
        self._last = (state, key, result)
        return result

    def _pairs(self, mask):
        """(k, velocity index of k, velocity index of i, start of each i) with pairs sorted by i."""
        i, k = np.nonzero(mask.T)  # mask[k, i]; sorted by i
        starts = np.searchsorted(i, np.arange(len(mask)))
        v = self.velocity_indices
        return k, v[k], v[i], starts


#: Robot model → its :class:`JointChains` (one per model, shared by its limits).
_CHAINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def joint_chains(model) -> JointChains:
    """The model's :class:`JointChains`, built once and shared by every joint-limit term
    (so that they also share :meth:`JointChains.decelerations` at each tick)."""
    chains = _CHAINS.get(model)
    if chains is None:
        chains = _CHAINS[model] = JointChains(model)
    return chains


def braking_decelerations(
    state, chains: JointChains, tau_min, tau_max, fraction: float, minimum: float
) -> BrakingDecelerations:
    """Conservative deceleration bounds of the actuated joints at ``state``.

    Args:
        state: A :class:`~ocra_drake.model.RobotState` with dynamics.
        chains: The model's :class:`JointChains`.
        tau_min, tau_max: (na,) the (scaled) torque limits, τ order, N·m.
        fraction: The safety factor s in (0, 1].
        minimum: Floor of the bounds, rad/s².
    """
    M = state.mass_matrix
    n = state.nonlinear_terms[chains.velocity_indices]
    down, up = n - tau_min, tau_max - n  # room to lower, to raise each torque
    tiny = 1e-12 * float(np.max(np.abs(M)))
    # Both pair sets at once (the chain's, then the carriers'), both directions stacked.
    k, vk, vi, starts = chains.pairs
    m = M[vk, vi]  # torque on k per unit acceleration of i
    magnitude = np.abs(m)
    coupled = magnitude > tiny
    safe = np.where(coupled, magnitude, 1.0)
    raising = m < 0  # braking a positive velocity (Δτ_k = −m A) raises τ_k
    up_k, down_k = up[k], down[k]
    rooms = np.stack([np.where(raising, up_k, down_k), np.where(raising, down_k, up_k)])
    ratio = np.where(coupled, rooms / safe, np.inf)
    bounds = np.maximum(fraction * np.minimum.reduceat(ratio, starts, axis=1), minimum)
    na = len(chains.outboard)
    planned_plus, maximal_plus = bounds[0, :na], bounds[0, na:]
    planned_minus, maximal_minus = bounds[1, :na], bounds[1, na:]
    return BrakingDecelerations(planned_plus, planned_minus, maximal_plus, maximal_minus)


def inertia_scaled_rows_key(velocity_indices) -> tuple:
    """The :attr:`~ocra_drake.terms.RowBlock.shared_rows` key of :func:`inertia_scaled_rows`
    on these joints: the position and velocity limits of the same joints have the same
    rows, so the QP keeps one copy of them with both bounds (32 rows fewer on iCub)."""
    return ("inertia_scaled_rows", tuple(int(i) for i in velocity_indices))


def inertia_scaled_rows(state, velocity_indices, lower, upper):
    """Acceleration bounds as rows M_jj ν̇_j ∈ M_jj [lower_j, upper_j] on the ``DV`` block.

    The same constraint as lower ≤ ν̇_j ≤ upper, written as the torque each
    joint spends on its own acceleration (N·m), so that its coefficients have
    the size of the equation of motion's in the same columns. Unit rows on
    the light joints (wrists, M_jj ≈ 0.01 kg·m²) dominate those columns and
    skew OSQP's equilibration: on a controller test's QP, inactive unit rows
    took OSQP from 2.2k to 10.8k iterations, inertia-scaled ones to 3.5k.

    Returns:
        (A, lower, upper): A (m, nv) and the scaled bounds (±inf stay ±inf).
    """
    inertia = state.mass_matrix[velocity_indices, velocity_indices]
    A = np.zeros((len(velocity_indices), state.model.nv))
    A[np.arange(len(velocity_indices)), velocity_indices] = inertia
    return A, inertia * lower, inertia * upper


def joint_limits_entry(term, kind: str, fields: dict) -> KernelEntry:
    """The compiled assembly's entry of a joint-limit term: the joints' q, ν and the
    commands in flight packed each tick; the kernel computes the bounds as
    :meth:`JointPositionLimitsTerm.bounds` (or the velocity limits') does, with the
    braking decelerations of :func:`braking_decelerations`, and writes the rows
    M_jj ν̇_j ∈ M_jj [lower, upper] (:func:`inertia_scaled_rows`)."""
    m = len(term.v_index)
    delay = term.command_delay_periods
    q_index, v_index = term.q_index, term.v_index
    chains = term.chains
    k, vk, vi, starts = chains.pairs

    def pack(state, params, views):
        views["q"][:] = state.q[q_index]
        views["v"][:] = state.v[v_index]
        if delay:
            flight = state.accelerations_in_flight
            views["flight"][...] = flight[:, v_index] if flight.shape[0] == delay else np.nan

    c = term.config
    return KernelEntry(
        kind,
        {"q": m, "v": m, "flight": (delay, m)},
        {
            "vidx": [int(i) for i in v_index],
            "joints": [int(i) for i in term.joints],
            "flight_rows": delay,
            "dt": float(term.period),
            "pair_k": [int(i) for i in k],
            "pair_vk": [int(i) for i in vk],
            "pair_vi": [int(i) for i in vi],
            "pair_starts": [int(i) for i in starts],
            "velocity_indices": [int(i) for i in chains.velocity_indices],
            "tau_min": [float(x) for x in term.tau_min],
            "tau_max": [float(x) for x in term.tau_max],
            "fraction": float(c.braking_fraction),
            "minimum": float(c.min_deceleration),
            "v_lower": [float(x) for x in term.v_lower],
            "v_upper": [float(x) for x in term.v_upper],
            **fields,
        },
        pack,
        ("where",),
    )


def stopping_deceleration(d, v) -> np.ndarray:
    """v² / (2d): the constant deceleration that stops a joint at its limit (rad/s²).

    0 when it moves away (v ≤ 0), +inf when it moves toward a limit it has
    reached (d ≤ 0 < v).
    """
    d, v = np.asarray(d, dtype=float), np.asarray(v, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(d > 0.0, v * v / (2.0 * np.where(d > 0.0, d, 1.0)), np.inf)
    return np.where(v > 0.0, need, 0.0)


def position_acceleration_bound(d, v, dt: float, integration: str = "exact") -> np.ndarray:
    """Largest a keeping the next sample inside the limit (rad/s²).

    "exact": 2 (d − Δt v) / Δt²; "semi_implicit": (d − Δt v) / Δt²; "both":
    the smaller of the two.

    Args:
        d: Distance to the (upper) limit, rad. v: Velocity toward it, rad/s.
        dt: The control period, s.
        integration: One of :data:`INTEGRATION_MODELS`.
    """
    room = np.asarray(d, dtype=float) - dt * np.asarray(v, dtype=float)
    if integration == "exact":
        return 2.0 * room / dt**2
    if integration == "semi_implicit":
        return room / dt**2
    return np.minimum(2.0 * room, room) / dt**2


def viability_acceleration_bound(d, v, dt: float, A, integration: str = "exact") -> np.ndarray:
    """Largest a after which the joint can still stop before its limit braking at A.

    "exact" (Del Prete 2018): the smaller of the position bound and
    [−2Δt v − AΔt² + Δt √(A²Δt² − 4AΔt v + 8Ad)] / (2Δt²), the latter only
    while the joint can come to rest within the step (d − ½Δt v > 0).
    "semi_implicit": (w − v)/Δt with w = −AΔt + √(A²Δt² + 2Ad) the largest
    viable next velocity (d ≥ 0), else the position bound. "both": the smaller
    of the two (see the module doc).

    Args:
        d: Distance to the (upper) limit, rad (negative past it).
        v: Velocity toward it, rad/s.
        dt: The control period, s.
        A: Deceleration the joint can brake with, rad/s² (> 0).
        integration: One of :data:`INTEGRATION_MODELS`.

    Returns:
        The bound, rad/s² (+inf where d is +inf).
    """
    d, v, A = (np.asarray(x, dtype=float) for x in (d, v, A))
    bounds = []
    with np.errstate(invalid="ignore"):
        if integration in ("exact", "both"):
            position = position_acceleration_bound(d, v, dt, "exact")
            disc = A * A * dt * dt - 4.0 * A * dt * v + 8.0 * A * d
            root = (-2.0 * dt * v - A * dt * dt + dt * np.sqrt(np.maximum(disc, 0.0))) / (
                2.0 * dt**2
            )
            can_rest = d - 0.5 * dt * v > 0.0
            bounds.append(np.where(can_rest, np.minimum(position, root), position))
        if integration in ("semi_implicit", "both"):
            position = position_acceleration_bound(d, v, dt, "semi_implicit")
            w = -A * dt + np.sqrt(A * A * dt * dt + 2.0 * A * np.maximum(d, 0.0))
            bounds.append(np.where(d >= 0.0, np.minimum(position, (w - v) / dt), position))
    return bounds[0] if len(bounds) == 1 else np.minimum(*bounds)


def ocra_acceleration_bound(d, v, horizon: float) -> np.ndarray:
    """OCRA's bound: 2 (d − h v) / h², or −v² / (2d) when 0 < d < h v / 2 (rad/s²).

    Args:
        d: Distance to the (upper) limit, rad. v: Velocity toward it, rad/s.
        horizon: The horizon h, s.
    """
    d, v = np.asarray(d, dtype=float), np.asarray(v, dtype=float)
    h = float(horizon)
    over_horizon = 2.0 * (d - h * v) / h**2
    stops_inside = (v > 0.0) & (d > 0.0) & (d < 0.5 * h * v)
    with np.errstate(divide="ignore", invalid="ignore"):
        braking = -(v * v) / (2.0 * d)
    return np.where(stops_inside, braking, over_horizon)


class JointBoundsTerm(ConstraintTerm):
    """A term of per-joint acceleration bounds: a subclass gives ``v_index`` (the bounded
    joints' velocity indices) and ``bounds(state)`` (their lower and upper accelerations)."""

    def constraints(self, state, params) -> ConstraintSet:
        """The bounds as rows M_jj ν̇_j ∈ M_jj [lower, upper] (see :func:`inertia_scaled_rows`)."""
        lower, upper = self.bounds(state)
        name = self.config.name
        A, lower, upper = inertia_scaled_rows(state, self.v_index, lower, upper)
        return ConstraintSet(name, [LinearConstraint(name, {DV: A}, lower, upper)])


class JointPositionLimitsTerm(JointBoundsTerm):
    """lower(q, ν) ≤ ν̇_j ≤ upper(q, ν) for every actuated joint j with a finite position limit."""

    requirements = Requirements(dynamics=True)

    def __init__(self, config: JointPositionLimitsConfig, model, build=None):
        super().__init__(config, model, build)
        build = registry.BuildContext() if build is None else build
        self.period = float(build.period)
        #: The loop's command delay (the rows of the commands in flight it packs).
        self.command_delay_periods = int(build.command_delay_periods)
        self.horizon = (
            DEFAULT_HORIZON_PERIODS * self.period if config.horizon is None else config.horizon
        )
        if config.method == "ocra" and self.horizon < self.period * (1.0 - 1e-9):
            raise config.fail(
                "horizon",
                f"horizon={config.horizon!r}: must be at least the control period "
                f"({self.period:g} s)",
            )
        q_index = model.actuated_position_indices
        lower = model.position_lower[q_index] + config.margin
        upper = model.position_upper[q_index] - config.margin
        limited = np.isfinite(lower) | np.isfinite(upper)
        #: τ indices of the constrained joints (one row each).
        self.joints = np.flatnonzero(limited)
        names = [model.actuated_joint_names[j] for j in self.joints]
        narrow = [
            n for n, lo, hi in zip(names, lower[limited], upper[limited], strict=True) if lo >= hi
        ]
        if narrow:
            raise config.fail(
                "margin",
                f"margin={config.margin!r} rad leaves no range to joints {narrow!r}",
            )
        self.q_index = q_index[self.joints]
        self.v_index = model.actuated_velocity_indices[self.joints]
        self.q_lower, self.q_upper = lower[self.joints], upper[self.joints]
        # The velocity limits of JointVelocityLimits (its ``scale`` included), so that
        # this row's fallback never asks to come back faster than that row allows.
        scale_v = float(build.velocity_limit_scale)
        self.v_lower = scale_v * model.velocity_lower[self.v_index]
        self.v_upper = scale_v * model.velocity_upper[self.v_index]
        # The velocity limit away from each limit, mirrored like the lower side.
        self._w_limit = np.concatenate([self.v_lower, -self.v_upper])
        scale = float(build.torque_limit_scale)
        #: The scaled torque limits of every actuated joint, N·m.
        self.tau_min, self.tau_max = scale * model.torque_min, scale * model.torque_max
        self.chains = joint_chains(model)
        m = len(self.joints)
        self.shape = (
            RowBlock(config.name, m, (DV,), shared_rows=inertia_scaled_rows_key(self.v_index)),
        )
        # The mirrored layout of :meth:`bounds` (upper side, then lower side), built once.
        self._sides = np.concatenate([np.ones(m), -np.ones(m)])
        self._mirrored_limits = np.concatenate([self.q_upper, -self.q_lower])
        self._q_both = np.concatenate([self.q_index, self.q_index])
        self._v_both = np.concatenate([self.v_index, self.v_index])
        self._both = np.concatenate([self.joints, model.na + self.joints])

    def decelerations(self, state) -> BrakingDecelerations:
        """The deceleration bounds of the constrained joints at ``state``."""
        c = self.config
        return self.chains.decelerations(
            state, self.tau_min, self.tau_max, c.braking_fraction, c.min_deceleration
        ).select(self.joints)

    def bounds(self, state) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) acceleration bounds of the constrained joints, rad/s²."""
        dt, integration, c = self.period, self.config.integration, self.config
        m = len(self.joints)
        # Where the joints will be when this tick's command acts (predicted_joint_state).
        q_exact, q_semi, v = predicted_joint_state(state, self.q_index, self.v_index, dt)
        # Both sides at once, the lower limit mirrored (q → −q): distance d and
        # velocity w toward the limit, its bounds on −a for the lower side; with
        # both integration models the nearer of the two predicted positions.
        if integration == "exact":
            q_side = np.concatenate([q_exact, q_exact])
        elif integration == "semi_implicit":
            q_side = np.concatenate([q_semi, q_semi])
        else:
            q_side = np.concatenate([np.maximum(q_exact, q_semi), np.minimum(q_exact, q_semi)])
        d = self._mirrored_limits - self._sides * q_side
        w = self._sides * np.concatenate([v, v])
        A = self.chains.decelerations(
            state, self.tau_min, self.tau_max, c.braking_fraction, c.min_deceleration
        )
        maximal = np.concatenate([A.maximal_plus, A.maximal_minus])[self._both]
        if self.config.method == "viability":
            planned = np.concatenate([A.planned_plus, A.planned_minus])[self._both]
            braking = np.minimum(np.maximum(planned, stopping_deceleration(d, w)), maximal)
            bound = viability_acceleration_bound(d, w, dt, braking, integration)
        else:
            bound = np.minimum(
                ocra_acceleration_bound(d, w, self.horizon),
                position_acceleration_bound(d, w, dt, integration),
            )
        bound = np.maximum(bound, np.maximum(-maximal, (self._w_limit - w) / dt))
        upper, lower = bound[:m], -bound[m:]
        crossed = lower > upper
        if np.any(crossed):
            upward = w[:m] >= 0.0
            lower, upper = (
                np.where(crossed & upward, upper, lower),
                np.where(crossed & ~upward, lower, upper),
            )
        return lower, upper

    def kernel_entry(self):
        """The kernel's "joint_position_limits" (the same bounds, computed in C++)."""
        return joint_limits_entry(
            self,
            "joint_position_limits",
            {
                "q_upper": [float(x) for x in self.q_upper],
                "q_lower": [float(x) for x in self.q_lower],
                "integration": INTEGRATION_MODELS.index(self.config.integration),
                "viability": self.config.method == "viability",
                "horizon": float(self.horizon),
            },
        )


class JointPositionLimits(ConstraintSystem):
    """Keeps every actuated joint within its position limits through acceleration bounds.

    Ports: those of every constraint (:class:`~ocra_drake.constraints.base.ConstraintSystem`).
    """

    Config = JointPositionLimitsConfig
    Term = JointPositionLimitsTerm


INFO = registry.register(
    registry.TypeInfo(
        name="JointPositionLimits",
        kind=Kind.CONSTRAINT,
        config=JointPositionLimitsConfig,
        system=JointPositionLimits,
        summary=(
            "joint position limits as acceleration bounds: Del Prete's viability with braking "
            "from the torque limits, or OCRA's horizon formula (on by default)"
        ),
        xml=XmlRules(
            params={
                "method": XmlParam(ParamKind.CHOICE, choices=POSITION_LIMIT_METHODS),
                "integration": XmlParam(ParamKind.CHOICE, choices=INTEGRATION_MODELS),
                "horizon": XmlParam(ParamKind.POSITIVE, unit="s"),
                "margin": XmlParam(ParamKind.NONNEGATIVE, unit="rad"),
                "brakingFraction": XmlParam(ParamKind.POSITIVE, field="braking_fraction"),
                "minDeceleration": XmlParam(
                    ParamKind.POSITIVE, field="min_deceleration", unit="rad/s²"
                ),
                "enabled": XmlParam(ParamKind.BOOL),
            }
        ),
        default=True,
        example=(
            '<constraint type="{type}"><params method="viability" margin="0.01"/></constraint>'
        ),
    )
)

"""The safe command the controller sends when its QP fails.

HOLD (the last good torques for ``hold_ticks`` ticks), then BALANCE (the
smallest torques that hold the robot at rest on its active contacts with forces
inside their friction cones, :func:`cone_balance`, plus a PD toward the last good
posture), until a QP solves again. The sequence, its small QP and its costs are
described in docs/controller.md ("When the QP fails").
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import daqp
import numpy as np

from ocra_drake.exceptions import InvalidInputError


class ControlMode(enum.IntEnum):
    """Which command the controller sends."""

    #: Not yet ticked.
    NONE = 0
    #: The QP's torques.
    QP = 1
    #: The QP failed: the last good torques, held for a few ticks.
    HOLD = 2
    #: The QP kept failing: static balance on the active contacts plus a PD
    #: toward the last good posture.
    BALANCE = 3
    #: The solver proved the QP infeasible with the joint position and velocity
    #: limits: the command is the QP's without their rows (every other
    #: constraint kept).
    RELAXED = 4


@dataclass(frozen=True)
class FallbackPolicy:
    """The documented safe command used when the QP fails (see the module doc).

    Attributes:
        hold_ticks: Ticks the last good torques are held, ≥ 0.
        stiffness: PD stiffness toward the last good posture, as a fraction of
            each joint's torque limit per rad (1/rad), ≥ 0.
        damping: PD damping, as a fraction of each joint's torque limit per
            rad/s (s/rad), ≥ 0.
        force_regularization: ε of the static balance's min ‖τ‖² + ε‖f‖², ≥ 0.
    """

    hold_ticks: int = 10
    stiffness: float = 2.0
    damping: float = 0.1
    force_regularization: float = 1e-6

    def __post_init__(self):
        for name in ("hold_ticks", "stiffness", "damping", "force_regularization"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"FallbackPolicy.{name}={value!r}: expected >= 0")
        if int(self.hold_ticks) != self.hold_ticks:
            raise InvalidInputError(f"FallbackPolicy.hold_ticks={self.hold_ticks!r}: an integer")


def static_balance_torques(
    gravity: np.ndarray,
    jacobian_T: np.ndarray,
    actuated: np.ndarray,
    unactuated: np.ndarray,
    force_regularization: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm torques (and forces) that hold the robot still on its contacts,
    without unilateral or friction constraints: the closed form behind
    :func:`cone_balance` (used only if DAQP fails).

    Solves min ‖τ‖² + ε‖f‖² s.t. the equation of motion at rest,
    τ_a rows: τ = −τ_g,a − Jᵀ_a f and floating-base rows: Jᵀ_u f = −τ_g,u
    (written −τ_g for the generalized gravity force τ_g of M ν̇ + Cν = τ_g + …).

    Args:
        gravity: (nv,) τ_g(q).
        jacobian_T: (nv, nf) Σ_k J_kᵀ of the active contacts' forces (nf may be 0).
        actuated, unactuated: Velocity indices of the actuated joints (τ order)
            and of the rest (the floating base).
        force_regularization: ε.

    Returns:
        (τ (na,), f (nf,)); with no contacts or no floating base, τ = −τ_g,a
        and f empty.
    """
    tau0 = -gravity[actuated]
    n_f = jacobian_T.shape[1]
    if n_f == 0 or unactuated.size == 0:
        return tau0, np.zeros(n_f)
    C = jacobian_T[unactuated]  # (nu, nf): the contact wrench on the base
    Ja = jacobian_T[actuated]  # (na, nf)
    d = -gravity[unactuated]
    # f = f_p + N w: f_p the min-norm solution of C f = d, N a basis of null(C).
    U, sigma, Vt = np.linalg.svd(C, full_matrices=True)
    rank = int(np.sum(sigma > 1e-9 * max(sigma[0], 1e-300))) if sigma.size else 0
    f_p = Vt[:rank].T @ ((U[:, :rank].T @ d) / sigma[:rank])
    N = Vt[rank:].T
    # τ(w) = tau0 − Ja f_p − Ja N w: least squares in w with ε ‖f_p + N w‖².
    tau_p = tau0 - Ja @ f_p
    G = Ja @ N
    eps = force_regularization
    lhs = G.T @ G + eps * np.eye(N.shape[1])
    rhs = G.T @ tau_p - eps * (N.T @ f_p)
    try:
        w = np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:  # ε = 0 and forces that change no torque
        w = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    f = f_p + N @ w
    return tau_p - G @ w, f


#: Facets of the pyramid the balance QP inscribes in an exact (second-order)
#: friction cone: every vertex on the cone, so the tangential force stays within
#: μ cos(π/8) ≈ 0.92 μ times the normal force along each facet's direction.
PYRAMID_FACETS = 8
#: DAQP's stand-in for an infinite bound.
_DAQP_INF = 1e30
#: The pyramid's facets on z = (z₀, z₁, z₂) of a Lorentz cone z₀ ≥ ‖(z₁, z₂)‖:
#: cos θ_i z₁ + sin θ_i z₂ − cos(π/N) z₀ ≤ 0, θ_i = 2πi/N.
_THETA = 2.0 * np.pi * np.arange(PYRAMID_FACETS) / PYRAMID_FACETS
_PYRAMID = np.column_stack(
    [np.full(PYRAMID_FACETS, -np.cos(np.pi / PYRAMID_FACETS)), np.cos(_THETA), np.sin(_THETA)]
)


@dataclass(frozen=True)
class ForceRows:
    """The rows of one tick's QP that constrain the active contacts' forces alone.

    Attributes:
        columns: (k,) indices in the QP's variables z of those forces, in the
            order of the balance QP's f.
        A: (m, k) rows on f: lower ≤ A f ≤ upper.
        lower, upper: (m,) their bounds (±inf where one side is free), N.
        var_lower, var_upper: (k,) bounds of the forces themselves, N.
    """

    columns: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    var_lower: np.ndarray
    var_upper: np.ndarray

    def without_margins(self) -> ForceRows:
        """The same rows with every bound widened to admit f = 0 (a cone's margin, a
        least normal force, dropped; the cones and caps themselves kept)."""
        return dataclasses.replace(
            self,
            lower=np.minimum(self.lower, 0.0),
            upper=np.maximum(self.upper, 0.0),
            var_lower=np.minimum(self.var_lower, 0.0),
            var_upper=np.maximum(self.var_upper, 0.0),
        )


def contact_force_rows(qp, active: list[slice], forces: list[slice]) -> ForceRows:
    """The constraints of this tick's QP on the active contacts' forces alone.

    Every row of ``qp.A`` whose coefficients are zero outside the force
    variables and that bounds at least one active force: the contacts'
    linearized friction cones (G f ≤ −margin, which also make each force
    unilateral) and normal-force caps, and any other constraint written on
    forces alone. Rows that touch another variable are left out: the
    equation of motion, the no-motion rows, torque limits (in the "reduced"
    formulation, z = [τ; f], the no-motion and joint-limit rows are ν̇ rows
    rewritten through M⁻¹(B τ + Jᵀ f − n) and mix τ with f); the balance is
    static, and those rows are about motion. An inactive contact's forces are
    fixed at zero (its bounds), so its columns are dropped from every row.

    An exact cone (``qp.cone_A``, ``qp.cone_c``: A f + c in the Lorentz cone
    z₀ ≥ ‖(z₁, z₂)‖) becomes the :data:`PYRAMID_FACETS` facets of a pyramid
    inscribed in it, cos θ_i z₁ + sin θ_i z₂ ≤ cos(π/N) z₀ (a regular polygon
    whose vertices lie on the circle of radius z₀; it also implies z₀ ≥ 0).

    Args:
        qp: This tick's :class:`~ocra_drake.controllers.qp.QpMatrices`.
        active: Where each active contact's forces sit in z, in order.
        forces: Where every contact's forces (active or not) sit in z.

    Returns:
        The rows, in the variables of the active forces (concatenated in order).
    """
    columns = np.concatenate(
        [np.zeros(0, dtype=int)] + [np.arange(s.start, s.stop) for s in active]
    )
    others = np.ones(qp.A.shape[1], dtype=bool)
    for s in forces:
        others[s] = False
    A = qp.A[:, columns]
    keep = (
        ~qp.A[:, others].any(axis=1)
        & A.any(axis=1)
        & (np.isfinite(qp.lower) | np.isfinite(qp.upper))
    )
    rows, lower, upper = [A[keep]], [qp.lower[keep]], [qp.upper[keep]]
    if qp.cone_A and columns.size:
        cone_A = np.stack(qp.cone_A)  # (cones, 3, n_z)
        on_active = cone_A[:, :, columns]
        # Cones on the active forces alone (an inactive contact's cone is A = 0).
        keep = ~cone_A[:, :, others].any(axis=(1, 2)) & on_active.any(axis=(1, 2))
        # Facet i: _PYRAMID[i] · z ≤ 0 for z = A f + c.
        rows.append((_PYRAMID @ on_active[keep]).reshape(-1, columns.size))
        upper.append(-(np.stack(qp.cone_c)[keep] @ _PYRAMID.T).ravel())
        lower.append(np.full(upper[-1].size, -np.inf))
    return ForceRows(
        columns=columns,
        A=np.concatenate(rows),
        lower=np.concatenate(lower),
        upper=np.concatenate(upper),
        var_lower=qp.var_lower[columns],
        var_upper=qp.var_upper[columns],
    )


@dataclass(frozen=True)
class BalanceSolution:
    """The static balance's torques and forces.

    Attributes:
        tau: (na,) torques, N·m: −τ_g,a − J_aᵀ f.
        forces: (nf,) the contact forces, in the order of ``jacobian_T``'s columns, N.
        base_residual: (nu,) J_uᵀ f + τ_g,u, the floating-base generalized force
            left unbalanced (N and N·m; zero when the cones can hold the posture).
        solved: Whether the balance QP solved (False: the closed form
            :func:`static_balance_torques`, which ignores the cones, was used).
    """

    tau: np.ndarray
    forces: np.ndarray
    base_residual: np.ndarray
    solved: bool


def cone_balance(
    gravity: np.ndarray,
    jacobian_T: np.ndarray,
    actuated: np.ndarray,
    unactuated: np.ndarray,
    rows: ForceRows,
    force_regularization: float = 1e-6,
) -> BalanceSolution:
    """The smallest torques that hold the robot at rest with forces inside their cones.

    With τ = −τ_g,a − J_aᵀ f (the actuated rows of the static equation of
    motion), C = J_uᵀ and d = −τ_g,u (its floating-base rows), solves with
    fresh, stateless ``daqp.solve`` calls:

    1. min ‖τ‖² + ε‖f‖² s.t. C f = d and the force rows (lower ≤ A f ≤ upper,
       var_lower ≤ f ≤ var_upper; :func:`contact_force_rows`): the balance,
       exact in the floating-base rows.
    2. Only when 1 fails: 1 again with each bound of the force rows widened to
       admit f = 0 (:meth:`ForceRows.without_margins`: the cones themselves, a
       margin being the QP's preference, and maybe what made it fail).
    3. Only when 2 fails (DAQP finds it infeasible when the cones cannot hold
       this posture, e.g. its centre of mass past the support polygon): f* = argmin
       ‖C f − d‖² + ε‖f‖² s.t. the force rows, the nearest floating-base force
       (N and N·m, Euclidean norm) the cones allow; then 2 again with C f = C f*
       in place of C f = d (f* itself if that fails).
    4. Only if DAQP fails on those (it should not: their constraints always
       hold somewhere, since the cones are not empty), the closed form
       :func:`static_balance_torques`, which ignores the cones (``solved`` False).

    ε is floored at 1e-9 so that both QPs are strictly convex (forces internal
    to one sole change neither τ nor the base's wrench).

    Args:
        gravity: (nv,) τ_g(q), N and N·m.
        jacobian_T: (nv, nf) Σ_k J_kᵀ of the active contacts' forces, in the
            order of ``rows.columns``.
        actuated, unactuated: Velocity indices of the actuated joints (τ order)
            and of the rest (the floating base).
        rows: The constraints on those forces.
        force_regularization: ε, ≥ 0.

    Raises:
        InvalidInputError: for a negative ε, or rows on another number of
            forces than ``jacobian_T``'s columns.
    """
    if not (np.isfinite(force_regularization) and force_regularization >= 0):
        raise InvalidInputError(f"force_regularization={force_regularization!r}: expected >= 0")
    n_f = jacobian_T.shape[1]
    if rows.A.shape[1] != n_f or rows.columns.size != n_f:
        raise InvalidInputError(
            f"rows on {rows.A.shape[1]!r} forces for a jacobian_T of {n_f!r} columns"
        )
    tau0 = -gravity[actuated]
    if n_f == 0 or unactuated.size == 0:
        return BalanceSolution(tau0, np.zeros(n_f), gravity[unactuated].copy(), True)
    K = jacobian_T[actuated]  # (na, nf): τ = tau0 − K f
    C = jacobian_T[unactuated]  # (nu, nf): the contact wrench on the base
    d = -gravity[unactuated]
    eps = max(force_regularization, 1e-9)
    H = K.T @ K
    H[np.diag_indices(n_f)] += eps
    g = -K.T @ tau0
    f = _solve_force_qp(H, g, rows, C, d)
    if f is None:  # the cones without their margins (a margin may be what failed the QP)
        rows = rows.without_margins()
        f = _solve_force_qp(H, g, rows, C, d)
    if f is None:
        H_wrench = C.T @ C
        H_wrench[np.diag_indices(n_f)] += eps
        nearest = _solve_force_qp(H_wrench, -C.T @ d, rows)
        if nearest is not None:
            f = _solve_force_qp(H, g, rows, C, C @ nearest)
            if f is None:
                f = nearest
    if f is None:
        tau, f = static_balance_torques(
            gravity, jacobian_T, actuated, unactuated, force_regularization
        )
        return BalanceSolution(tau, f, C @ f - d, False)
    return BalanceSolution(tau0 - K @ f, f, C @ f - d, True)


def _solve_force_qp(H, g, rows: ForceRows, E=None, e=None) -> np.ndarray | None:
    """argmin ½ fᵀHf + gᵀf s.t. the force rows (and E f = e), by DAQP; None if it fails."""
    n_eq = 0 if E is None else E.shape[0]
    A = rows.A if E is None else np.vstack([E, rows.A])
    eq = np.zeros(0) if e is None else e
    # DAQP: the first n bounds are the variables'.
    upper = np.concatenate([rows.var_upper, eq, rows.upper])
    lower = np.concatenate([rows.var_lower, eq, rows.lower])
    np.clip(upper, -_DAQP_INF, _DAQP_INF, out=upper)
    np.clip(lower, -_DAQP_INF, _DAQP_INF, out=lower)
    sense = np.zeros(upper.size, dtype=np.int32)
    n = H.shape[0]
    sense[n : n + n_eq] = 5  # equalities
    x, _, flag, _ = daqp.solve(H, g, A, upper, lower, sense, iter_limit=1000)
    x = np.asarray(x)
    return x if flag == 1 and np.all(np.isfinite(x)) else None

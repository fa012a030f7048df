"""The safe command the controller sends when its QP fails.

Sequence (documented in the README):

1. **HOLD**: the last good torques, for ``hold_ticks`` ticks (a one-tick
   hiccup costs nothing).
2. **BALANCE**: then, until a QP solves again, the minimum-norm torques that
   hold the robot's weight on its active contacts, plus a joint-space PD
   toward the last good posture (the posture of the last solved tick). It is
   closed form (a few small least-squares solves), so it cannot fail and takes
   microseconds:

   - static balance: with ν̇ = 0 the equation of motion is B τ + Σ J_kᵀ f_k =
     −τ_g(q). Its floating-base rows fix the total contact wrench; among the
     forces that produce it, the one with the smallest torques
     τ = −τ_g,a − J_aᵀ f is taken (min ‖τ‖² + ε‖f‖²). Friction cones and
     unilaterality are not enforced: the balance torques are those of the
     robot's current stance, which is what a QP that just failed still had.
   - PD: τ += kp ⊙ (q_good − q) − kd ⊙ q̇ on the actuated joints, with gains
     scaled to each joint's torque limit (``stiffness`` and ``damping`` are in
     "torque limits per rad" and "per rad/s"), so that wrists and knees get
     gains of their own size.
   - A robot without active contacts (or a fixed base) gets the plain
     gravity compensation −τ_g,a plus the PD.

3. **Recovery**: the first tick whose QP solves sends the QP's torques again.

Torques are always clipped to the configured (scaled) limits.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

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
    """Minimum-norm torques (and forces) that hold the robot still on its contacts.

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
    w = np.linalg.solve(lhs, rhs)
    f = f_p + N @ w
    return tau_p - G @ w, f

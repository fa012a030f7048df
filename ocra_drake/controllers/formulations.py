"""Formulations: which variables the solver sees, and how the full ones follow from them.

Every term is written in the full variables x = [ν̇; τ; f]; a formulation picks
the solver's variables z and writes each block of x as x_b = S_b z + s_b, the
equation of motion solved exactly for the eliminated block: ``full`` (z = x),
``acc-force`` (z = [ν̇; f], τ eliminated, as TSID) or ``reduced`` (z = [τ; f],
ν̇ eliminated). The three give the same solution; ``docs/formulations.md``
derives them and compares their cost.
"""

from __future__ import annotations

import numpy as np

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.terms import DV, TAU, BlockKind, LinearConstraint

#: Formulations accepted by the controller and the commands.
FORMULATIONS = ("full", "acc-force", "reduced")
#: The default: the same solution as the full problem with 32 fewer variables
#: and 32 fewer equality rows, and better conditioned for OSQP (on standing
#: with a hard posture request the full problem hits OSQP's iteration limit
#: where acc-force solves; see docs/formulations.md).
DEFAULT_FORMULATION = "acc-force"


class Formulation:
    """The change of variables x = S z + s for one controller (per-Context state).

    Args:
        name: One of :data:`FORMULATIONS`.
        layout: The full variables' :class:`~ocra_drake.controllers.qp.VariableLayout`.
        model: The robot model (its actuation matrix B).

    Attributes:
        z_sizes: The solver variables' blocks (block → size), in order.
        z_slices: Where each solver block sits in z.
        num_z: Size of z.
    """

    def __init__(self, name: str, layout, model):
        if name not in FORMULATIONS:
            raise InvalidInputError(f"formulation={name!r}: valid choices are {FORMULATIONS}")
        self.name = name
        self.layout = layout
        self.nv, self.na = model.nv, model.na
        forces = layout.force_blocks()
        if name == "full":
            eliminated = None
        elif name == "acc-force":
            eliminated = TAU
            B = np.asarray(model.B)
            a = np.asarray(model.actuated_velocity_indices)
            u = np.setdiff1d(np.arange(self.nv), a)
            selection = np.zeros_like(B)
            selection[a, np.arange(self.na)] = 1.0
            if not np.array_equal(B, selection):
                raise InvalidInputError(
                    "formulation='acc-force' needs an actuation matrix that selects one "
                    "velocity per actuator with unit gain; this robot's does not: use 'full' "
                    "or 'reduced'"
                )
            self.actuated_rows, self.unactuated_rows = a, u
        else:
            eliminated = DV
        self.eliminated = eliminated
        self.z_sizes = {b: s for b, s in layout.sizes.items() if b != eliminated}
        self.z_slices = {}
        start = 0
        for block, size in self.z_sizes.items():
            self.z_slices[block] = slice(start, start + size)
            start += size
        self.num_z = start
        self.force_blocks = forces
        n_elim = 0 if eliminated is None else layout.sizes[eliminated]
        #: S and s of the eliminated block, updated by :meth:`update`.
        self.S = np.zeros((n_elim, self.num_z))
        self.s = np.zeros(n_elim)

    # ----- shape ---------------------------------------------------------------------------
    def kept_dynamics_rows(self) -> np.ndarray:
        """Rows of the equation of motion that stay equality constraints in z."""
        if self.name == "full":
            return np.arange(self.nv)
        if self.name == "acc-force":
            return self.unactuated_rows
        return np.arange(0)

    def is_identity(self, block) -> bool:
        return block != self.eliminated

    # ----- per tick --------------------------------------------------------------------------
    def update(self, dynamics: LinearConstraint) -> None:
        """Computes S and s of the eliminated block from this tick's equation of motion
        A_ν̇ ν̇ + A_τ τ + Σ A_f f = l (A_ν̇ = M, A_τ = −B, A_f = −Jᵀ, l = −n)."""
        if self.eliminated is None:
            return
        A, lower = dynamics.A, dynamics.lower
        if self.eliminated == TAU:
            # Actuated rows: −τ + M_a ν̇ + Σ A_f,a f = l_a.
            a = self.actuated_rows
            S = self.S
            S[:, self.z_slices[DV]] = A[DV][a]
            for block in self.force_blocks:
                S[:, self.z_slices[block]] = A[block][a]
            self.s[:] = -lower[a]
        else:
            # M ν̇ = l − A_τ τ − Σ A_f f.
            columns = [-A[TAU]] + [-A[b] for b in self.force_blocks] + [lower[:, None]]
            solved = np.linalg.solve(A[DV], np.hstack(columns))
            self.S[:] = solved[:, :-1]
            self.s[:] = solved[:, -1]

    def recover(self, z: np.ndarray) -> np.ndarray:
        """The full x = [ν̇; τ; f] of the solver's solution z."""
        x = np.empty(self.layout.num_variables)
        for block, sl in self.z_slices.items():
            x[self.layout[block]] = z[sl]
        if self.eliminated is not None:
            x[self.layout[self.eliminated]] = self.S @ z + self.s
        return x

    def guess(self, x: np.ndarray) -> np.ndarray:
        """The solver's z of a full x (for warm starts)."""
        z = np.empty(self.num_z)
        for block, sl in self.z_slices.items():
            z[sl] = x[self.layout[block]]
        return z


def is_force_block(block) -> bool:
    return block.kind == BlockKind.FORCE

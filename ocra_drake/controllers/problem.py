"""One tick's problem: the seam between the assembly of the terms and the strategies.

As TSID's ``HQPData`` goes to any ``SolverHQPBase::solve``, a
:class:`TickProblem` goes to any strategy
(:mod:`ocra_drake.controllers.strategies`): every task's weighted rows in the
solver's variables (:class:`TaskRows`, each task with its hierarchy level) and
the constraints with the regularization (a
:class:`~ocra_drake.controllers.qp.QpMatrices` whose H and g hold the
regularization only). Both assemblies fill it: the Python terms
(:class:`~ocra_drake.controllers.qp.QpAssembler`) and the compiled kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ocra_drake.controllers.qp import QpMatrices


@dataclass
class TaskRows:
    """Every task's rows of one tick, weighted: ‖A_i z − b_i‖² = ‖W^½(A x − b)‖² of task i.

    The arrays are the assembly's (overwritten at the next tick); the rows of
    an inactive task, and the rows of weight 0, are zero.

    Attributes:
        A: (m, n_z) the stacked rows W^½ A_z of every task, in task order.
        b: (m,) their targets W^½ b_z.
        names: The task names, in order.
        slices: Each task's rows in ``A``.
        levels: Each task's hierarchy level (0 the highest).
        active: Whether each task counts this tick (active with a positive weight).
    """

    A: np.ndarray
    b: np.ndarray
    names: tuple[str, ...]
    slices: tuple[slice, ...]
    levels: tuple[int, ...]
    active: np.ndarray = field(default=None)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rows(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Task i's (A_i, b_i) (views)."""
        sl = self.slices[i]
        return self.A[sl], self.b[sl]

    def by_level(self) -> list[tuple[int, list[int]]]:
        """(level, [task indices]) of the tasks that count this tick, highest level first."""
        levels: dict[int, list[int]] = {}
        for i, level in enumerate(self.levels):
            if self.active[i]:
                levels.setdefault(level, []).append(i)
        return sorted(levels.items())


@dataclass
class TickProblem:
    """What a strategy solves at one tick.

    Attributes:
        qp: The constraints (linear rows, variable bounds, cones) and the
            regularization ½ zᵀHz + gᵀz, in the solver's variables z.
        tasks: The tasks' weighted rows.
        relaxable_rows: The rows of ``qp.A`` the controller may drop when the
            solver proves the problem infeasible (the joint limits), or None.
    """

    qp: QpMatrices
    tasks: TaskRows
    relaxable_rows: np.ndarray | None = None

    def weighted_cost(self, H: np.ndarray, g: np.ndarray, weights=None) -> None:
        """Writes the regularization plus Σ_i w_i ‖A_i z − b_i‖² into H and g (½ zᵀHz + gᵀz
        up to a constant: H = H_reg + Σ w_i A_iᵀA_i, g = g_reg − Σ w_i A_iᵀ b_i).

        Args:
            H, g: Output arrays of the QP's shape.
            weights: One factor per task (None: 1 for every task that counts).
        """
        A, b = self.tasks.A, self.tasks.b
        if weights is None:
            np.matmul(A.T, A, out=H)
            np.matmul(A.T, b, out=g)
        else:
            scale = np.zeros(A.shape[0])
            for i, sl in enumerate(self.tasks.slices):
                scale[sl] = weights[i]
            WA = A * scale[:, None]
            np.matmul(A.T, WA, out=H)
            np.matmul(WA.T, b, out=g)
        H += self.qp.H
        np.subtract(self.qp.g, g, out=g)

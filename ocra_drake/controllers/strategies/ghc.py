"""Generalized hierarchical control (GHC; Liu, Tan & Padois, Autonomous Robots 40, 2016).

Pairwise priorities α_ij ∈ [0, 1] (how much task i is projected into the null
space of task j), which may change at run time without jumps: one strictly
convex QP per tick whose metric comes from the tasks' generalized projectors.
The construction, its limits (α = 0: the weighted QP; strict α: the
hierarchy when no inequality binds) and OCRA's conventions are in
``docs/strategies.md`` ("Generalized hierarchy").
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import SolutionResult

from ocra_drake.controllers.problem import TickProblem
from ocra_drake.controllers.solvers import make_backend
from ocra_drake.controllers.strategies.base import (
    Strategy,
    StrategySetup,
    StrategySolution,
    register_strategy,
)
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.parameters import DEFAULT_TRANSITION_TIME, ParameterSpec, check_flag


def priorities_from_levels(task_names: Sequence[str], levels: Mapping[str, int]) -> np.ndarray:
    """The priority matrix of a strict hierarchy by levels: α_ij = 1 if level_j < level_i.

    Raises:
        InvalidInputError: for a task without a level.
    """
    missing = [name for name in task_names if name not in levels]
    if missing:
        raise InvalidInputError(f"no level for tasks {missing!r}")
    lv = np.array([levels[name] for name in task_names])
    return (lv[None, :] < lv[:, None]).astype(float)


@dataclass
class GhcSolution:
    """What :meth:`GeneralizedHierarchy.solve` returns.

    Attributes:
        z: (n_z,) the solution (NaN when the solve failed).
        success: Whether the backend found a solution.
        status: The backend's status string.
        values: Task name → weighted residual norm ‖W^½(A x − b)‖ at z.
        active: The active set (the next tick's warm start), or None.
        metric_deviation: max |M − I|, 0 for the weighted sum (α = 0).
        solve_time: Wall time of the solver call, s.
        update_time: Wall time of the projectors, the metric and the loading, s.
        timed_out: Whether the solve ran out of its wall-clock budget.
        status_code: ``int`` of Drake's ``SolutionResult``.
    """

    z: np.ndarray
    success: bool
    status: str
    values: dict[str, float]
    active: np.ndarray | None
    metric_deviation: float
    solve_time: float
    update_time: float
    timed_out: bool = False
    status_code: int = 0


class GeneralizedHierarchy:
    """GHC with a priority matrix that may change every tick, as one QP per tick.

    Args:
        task_names: The tasks, in the order of the priority matrix's rows and columns
            (and of the problems' task rows).
        solver: The QP backend (one of :data:`~ocra_drake.controllers.solvers.SOLVERS`),
            built once and updated in place.
        solver_options: Its extra options.
        rank_tolerance: Directions whose singular value is below this
            fraction of the largest are dropped (dependent rows, in the
            projectors and in (Z Y)⁺).
        time_limit: Wall-clock budget of each solve, s, or None (the default:
            iteration limits only).
        cones: Whether the problems have second-order cones.

    Raises:
        InvalidInputError: for repeated task names, an unknown solver or
            option, or a bad tolerance.
    """

    def __init__(
        self,
        task_names: Sequence[str],
        solver: str = "daqp",
        solver_options: dict | None = None,
        *,
        rank_tolerance: float = 1e-10,
        time_limit: float | None = None,
        cones: bool = False,
    ):
        self.task_names = list(task_names)
        if len(set(self.task_names)) != len(self.task_names):
            raise InvalidInputError(f"task_names={self.task_names!r}: repeated names")
        if not (np.isfinite(rank_tolerance) and 0 < rank_tolerance < 1):
            raise InvalidInputError(
                f"rank_tolerance={rank_tolerance!r}: expected a number in (0, 1)"
            )
        self.rank_tolerance = float(rank_tolerance)
        self._index = {name: i for i, name in enumerate(self.task_names)}
        self.backend = make_backend(solver, solver_options, cones=cones, time_limit=time_limit)

    def check_priorities(self, priorities) -> np.ndarray:
        """The priority matrix as an array, its diagonal set to 0.

        Raises:
            InvalidInputError: for a wrong shape or entries outside [0, 1].
        """
        alpha = np.array(priorities, dtype=float)
        n = len(self.task_names)
        if alpha.shape != (n, n):
            raise InvalidInputError(
                f"priorities of shape {alpha.shape!r}: expected ({n}, {n}) for tasks "
                f"{self.task_names!r}"
            )
        off = ~np.eye(n, dtype=bool)
        bad = off & ~((alpha >= 0.0) & (alpha <= 1.0))
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise InvalidInputError(
                f"priority of {self.task_names[i]!r} with respect to {self.task_names[j]!r} "
                f"is {float(alpha[i, j])!r}: expected a number in [0, 1]"
            )
        np.fill_diagonal(alpha, 0.0)
        return alpha

    def solve(
        self,
        problem: TickProblem,
        priorities,
        z_guess: np.ndarray | None = None,
        active_guess: np.ndarray | None = None,
    ) -> GhcSolution:
        """Solves this tick's GHC problem.

        Args:
            problem: This tick's problem (its tasks in :attr:`task_names` order).
            priorities: (n_tasks, n_tasks) priority matrix α (see docs/strategies.md).
            z_guess, active_guess: The previous tick's solution and active set
                (from the Context), or None.

        Raises:
            InvalidInputError: for a bad priority matrix, other tasks than
                :attr:`task_names`, or no task that counts.
        """
        start = time.perf_counter()
        alpha = self.check_priorities(priorities)
        rows = self._rows(problem)
        base = problem.qp
        A = np.vstack([a for a, _ in rows.values()])
        b = np.concatenate([b for _, b in rows.values()])
        M = self.metric(rows, alpha, base)
        MA = M @ A
        qp = base.with_cost(base.H + A.T @ MA, base.g - MA.T @ b)
        loaded = time.perf_counter()
        solution = self.backend.solve(qp, z_guess, active_guess)
        if not solution.success and active_guess is not None:  # a stale active set: retry cold
            solution = self.backend.solve(qp, z_guess, None)
        z = solution.x
        values = {
            self.task_names[i]: float(np.linalg.norm(a @ z - bi)) for i, (a, bi) in rows.items()
        }
        return GhcSolution(
            z=z,
            success=solution.success,
            status=solution.status,
            values=values,
            active=solution.active,
            metric_deviation=float(np.abs(M - np.eye(M.shape[0])).max()),
            solve_time=solution.solve_time,
            update_time=loaded - start + solution.update_time,
            timed_out=solution.timed_out,
            status_code=solution.status_code,
        )

    def _rows(self, problem: TickProblem) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Task index → its weighted rows (W^½ A_z, W^½ b_z), for the tasks that count."""
        tasks = problem.tasks
        if list(tasks.names) != self.task_names:
            raise InvalidInputError(
                f"the problem's tasks {list(tasks.names)!r} are not {self.task_names!r}"
            )
        rows = {i: tasks.rows(i) for i in range(len(tasks.names)) if tasks.active[i]}
        if not rows:
            raise InvalidInputError("no active objective with a positive weight to solve for")
        return rows

    def metric(self, rows: dict, alpha: np.ndarray, qp) -> np.ndarray:
        """The task-space metric M = ΠᵀΠ + (I − Π)ᵀ(I − Π) of the stacked rows (see above).

        Π = U (Z U)⁺ Z, with U an orthonormal basis of range(Y): the
        projector onto range(Y) along null(Z) (the same as Y (Z Y)⁺ Z, in the
        tasks' dimension).
        """
        V = self.equality_basis(qp)
        reduced = {i: a - (a @ V.T) @ V if V.size else a for i, (a, _) in rows.items()}
        Y = np.vstack(list(reduced.values()))
        Z = np.hstack([self._projected_transpose(i, alpha, reduced) for i in reduced])
        U, sigma, _ = np.linalg.svd(Y, full_matrices=False)
        U = U[:, sigma > self.rank_tolerance * max(sigma[0] if sigma.size else 0.0, 1e-300)]
        ZU = Z @ U
        coefficients = np.linalg.lstsq(ZU, Z, rcond=self.rank_tolerance)[0]
        Pi = U @ coefficients
        Q = np.eye(Y.shape[0]) - Pi
        M = Pi.T @ Pi + Q.T @ Q
        return 0.5 * (M + M.T)

    def _projected_transpose(self, i: int, alpha: np.ndarray, reduced: dict) -> np.ndarray:
        """P_i Ã_iᵀ with task i's generalized projector (in the null-space coordinates)."""
        At = reduced[i].T.copy()
        for weight, U in self.projector_terms(i, alpha, reduced):
            At -= weight * (U.T @ (U @ At))
        return At

    def projector_terms(self, i: int, alpha: np.ndarray, reduced: dict) -> list:
        """Task i's generalized projector P_i = I − Σ α_g U_gᵀU_g, as the (α_g, U_g) pairs.

        ``reduced``: task index → its weighted rows in the null-space
        coordinates. Tasks are taken by decreasing α_ij, those of equal α
        together; U_g are the orthonormal directions a group adds.
        """
        others = [j for j in reduced if j != i and alpha[i, j] > 0.0]
        if not others:
            return []
        p = reduced[i].shape[1]
        basis = np.zeros((0, p))
        terms = []
        for value in sorted({alpha[i, j] for j in others}, reverse=True):
            group = np.vstack([reduced[j] for j in others if alpha[i, j] == value])
            scale = np.linalg.norm(group, 2)
            if scale == 0.0:
                continue
            R = group - (group @ basis.T) @ basis if basis.size else group
            _, sigma, Vt = np.linalg.svd(R, full_matrices=False)
            U = Vt[sigma > self.rank_tolerance * scale]
            if U.shape[0]:
                terms.append((value, U))
                basis = np.vstack([basis, U])
        return terms

    def projector(self, problem: TickProblem, priorities, task: str) -> np.ndarray:
        """Task ``task``'s (n_z, n_z) generalized projector, on the null space of the
        problem's equality rows (for checks)."""
        alpha = self.check_priorities(priorities)
        V = self.equality_basis(problem.qp)
        reduced = {
            i: a - (a @ V.T) @ V if V.size else a for i, (a, _) in self._rows(problem).items()
        }
        n = V.shape[1]
        P = np.eye(n) - V.T @ V
        for weight, U in self.projector_terms(self._index[task], alpha, reduced):
            P -= weight * (U.T @ U)
        return P

    @staticmethod
    def equality_basis(qp) -> np.ndarray:
        """(r, n_z) orthonormal rows spanning this tick's equality rows of ``qp`` (rows
        with lower == upper, and variables with equal bounds)."""
        n = qp.H.shape[0]
        eq = (qp.lower == qp.upper) & np.isfinite(qp.lower)
        fixed = np.flatnonzero(qp.var_lower == qp.var_upper)
        C = qp.A[eq]
        if fixed.size:
            C = np.vstack([C, np.eye(n)[fixed]])
        if not C.shape[0]:
            return np.zeros((0, n))
        _, sigma, Vt = np.linalg.svd(C, full_matrices=False)
        return Vt[sigma > 1e-12 * max(sigma[0], 1e-300)]


@dataclass(frozen=True)
class GhcStatus:
    """GHC's part of the controller's status.

    Attributes:
        task_residuals: Each task's weighted residual at the command, in the
            controller's task order (NaN for a task that did not count).
    """

    task_residuals: tuple[float, ...]


@register_strategy
class Ghc(Strategy):
    """Generalized hierarchy: the run-time parameter ``priorities`` (row-major α, also
    an input port) ramps over ``priority_transition_time`` whenever it changes, so
    that swapping or raising priorities is continuous.

    Settings:
        priorities: The initial (n_tasks, n_tasks) α (None: strict by levels,
            :func:`priorities_from_levels`).
        priority_transition_time: Ramp time of α's changes, s (0: at once).
    """

    name = "ghc"
    default_solver = "daqp"
    settings = ("priorities", "priority_transition_time")

    def __init__(
        self,
        setup: StrategySetup,
        priorities=None,
        priority_transition_time: float = DEFAULT_TRANSITION_TIME,
    ):
        super().__init__(setup)
        self.ghc = GeneralizedHierarchy(
            setup.task_names,
            setup.solver,
            setup.solver_options,
            time_limit=setup.time_limit,
            cones=setup.cones,
        )
        levels = dict(zip(setup.task_names, setup.task_levels, strict=True))
        if priorities is None:
            priorities = priorities_from_levels(setup.task_names, levels)
        self.initial_priorities = self.ghc.check_priorities(priorities)
        #: Ramp time of the priorities' changes, s.
        self.transition_time = float(priority_transition_time)

    def parameter_specs(self) -> list[ParameterSpec]:
        n = len(self.setup.task_names)
        return [
            ParameterSpec(
                "priorities",
                self.initial_priorities.reshape(-1),
                "1",
                check_flag,
                port=True,
                doc=f"α, row-major ({n}×{n}): α_ij, how much task i yields to task j",
                ramp=True,
            )
        ]

    def state(self) -> dict[str, np.ndarray]:
        n, m = self.setup.num_z, self.setup.num_rows
        return {
            "z": np.full(n, np.nan),
            "active": np.zeros(n + m),
            "values": np.full(len(self.setup.task_names), np.nan),
        }

    def solve(self, problem, guess, state, params) -> StrategySolution:
        n = len(self.setup.task_names)
        z = state["z"]
        warm = z.copy() if np.all(np.isfinite(z)) else None
        result = self.ghc.solve(
            problem,
            params["priorities"].reshape(n, n),
            warm,
            state["active"].copy() if warm is not None else None,
        )
        kept = {}
        if result.success:
            kept["z"] = result.z
            if result.active is not None:
                kept["active"] = result.active
            kept["values"] = np.array(
                [result.values.get(name, np.nan) for name in self.setup.task_names]
            )
        return StrategySolution(
            z=result.z,
            success=result.success,
            status=result.status,
            status_code=int(
                SolutionResult.kSolutionFound
                if result.success
                else SolutionResult.kSolverSpecificError
            ),
            solve_time=result.solve_time,
            update_time=result.update_time,
            timed_out=result.timed_out,
            state=kept,
        )

    def status(self, state) -> GhcStatus:
        return GhcStatus(task_residuals=tuple(float(v) for v in state["values"]))

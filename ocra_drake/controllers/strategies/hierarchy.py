"""OCRA's strict hierarchy (HOCRA): one QP per priority level, each keeping what the levels
above achieved (their optimal residual vector, compressed and relaxed).

The derivation, OCRA's cascade and the measurements behind the defaults are in
``docs/strategies.md`` ("Strict hierarchy").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import SolutionResult

from ocra_drake.controllers.problem import TickProblem
from ocra_drake.controllers.qp import QpMatrices
from ocra_drake.controllers.solvers import SOLVERS, QpBackend, make_backend
from ocra_drake.controllers.strategies.base import (
    Strategy,
    StrategySetup,
    StrategySolution,
    register_strategy,
)
from ocra_drake.exceptions import InvalidInputError

#: A level whose program fails (numerically: the level above's solution is
#: feasible for it) is solved once more with its kept rows' relaxation this
#: many times wider (still far below the task units: 1e-6 relative for DAQP).
RETRY_WIDENING = 1e3
#: The hierarchy's default solver: exact active sets, and the fastest for a
#: sequence of small QPs (see docs/strategies.md).
DEFAULT_HIERARCHY_SOLVER = "daqp"
#: Relaxation of the kept residual rows, relative to (1 + their magnitude), per solver.
DEFAULT_RELAXATION = {"daqp": 1e-9, "clarabel": 1e-9, "osqp": 1e-6}
#: Solver options of every level's program, merged under the caller's.
_LEVEL_OPTIONS = {"daqp": {}, "clarabel": {"static_regularization_constant": 1e-7}, "osqp": {}}


@dataclass
class LevelRows:
    """One level's task rows in the solver's variables, weighted.

    Attributes:
        level: The hierarchy level (0 the highest).
        A: (m, n_z) rows W^½ A of its tasks.
        b: (m,) targets W^½ b.
        tasks: The names of the level's tasks, in row order.
    """

    level: int
    A: np.ndarray
    b: np.ndarray
    tasks: list[str]

    def value(self, z: np.ndarray) -> float:
        """‖Ā z − b̄‖, the weighted residual norm of the level at z."""
        return float(np.linalg.norm(self.A @ z - self.b))


def level_rows(problem: TickProblem) -> list[LevelRows]:
    """The rows of the tasks that count this tick, grouped by level, highest first."""
    tasks = problem.tasks
    levels = []
    for level, indices in tasks.by_level():
        levels.append(
            LevelRows(
                level=level,
                A=np.vstack([tasks.rows(i)[0] for i in indices]),
                b=np.concatenate([tasks.rows(i)[1] for i in indices]),
                tasks=[tasks.names[i] for i in indices],
            )
        )
    return levels


@dataclass
class HierarchySolution:
    """What :meth:`HierarchicalSolver.solve` returns.

    Attributes:
        z: (n_z,) the solution (the last solved level's), NaN if the first level failed.
        success: Whether z is usable: at least the highest level solved (the
            lower levels that failed are then left out, see ``failed_level``).
        complete: Whether every level solved.
        failed_level: The first level that failed, or None.
        levels: The levels solved this tick, highest first.
        values: Each level's weighted residual norm ‖Ā_k z − b̄_k‖ at the final z.
        own_values: The same at each level's own solution z*_k.
        level_z: Each level's solution z*_k (the next tick's warm start).
        active: Each level's active set (None when the backend reports none).
        status: Each level's solver status.
        solve_time: Wall time of all the solver calls, s.
        update_time: Wall time spent building the levels' programs, s.
        timed_out: Whether the level that failed ran out of its wall-clock budget.
    """

    z: np.ndarray
    success: bool
    complete: bool
    failed_level: int | None
    levels: list[int]
    values: list[float]
    own_values: list[float]
    level_z: list[np.ndarray]
    active: list[np.ndarray | None]
    status: list[str]
    solve_time: float
    update_time: float
    timed_out: bool = False


class _LevelProgram:
    """One level's QP of fixed shape (the base rows, then ``capacity`` kept rows) and
    its backend."""

    def __init__(self, base: QpMatrices, capacity: int, backend: QpBackend):
        n = base.H.shape[0]
        m = base.A.shape[0]
        self.capacity = capacity
        self.num_base = m
        self.backend = backend
        self.qp = QpMatrices(
            H=np.zeros((n, n)),
            g=np.zeros(n),
            A=np.zeros((m + capacity, n)),
            lower=np.zeros(m + capacity),
            upper=np.zeros(m + capacity),
            constraint_names=[*base.constraint_names, "kept_residuals"],
            constraint_rows=[*base.constraint_rows, slice(m, m + capacity)],
            var_lower=np.zeros(n),
            var_upper=np.zeros(n),
            cone_A=base.cone_A,
            cone_c=base.cone_c,
            cone_names=base.cone_names,
            bounded_variables=base.bounded_variables,
        )
        # Unused kept rows: unit rows with free bounds (never active; a zero row
        # would have no norm for the solvers' row scaling).
        pad = np.arange(capacity) % n
        self._pad = (np.arange(capacity), pad)

    def load(self, base: QpMatrices, H, g, kept_A, kept_lower, kept_upper) -> QpMatrices:
        qp, m = self.qp, self.num_base
        qp.H[:] = H
        qp.g[:] = g
        qp.A[:m] = base.A
        qp.lower[:m] = base.lower
        qp.upper[:m] = base.upper
        qp.var_lower[:] = base.var_lower
        qp.var_upper[:] = base.var_upper
        k = kept_A.shape[0]
        tail = qp.A[m:]
        tail[:] = 0.0
        tail[self._pad] = 1.0
        tail[:k] = kept_A
        qp.lower[m:] = -np.inf
        qp.upper[m:] = np.inf
        qp.lower[m : m + k] = kept_lower
        qp.upper[m : m + k] = kept_upper
        return qp


class HierarchicalSolver:
    """Strict hierarchy of any number of levels (HOCRA), one QP per level.

    Args:
        solver: Backend of every level: one of
            :data:`~ocra_drake.controllers.solvers.SOLVERS`.
        solver_options: Extra options of every level's backend.
        relaxation: Relative relaxation of the kept residual rows (see
            docs/strategies.md); None: :data:`DEFAULT_RELAXATION` of the solver.
        rank_tolerance: Singular values of a level's rows below this fraction
            of its largest are not kept (directions the level hardly sees).
        time_limit: Wall-clock budget of each level's solve, s, or None (the
            default: iteration limits only).
        cones: Whether the problems have second-order cones.

    Raises:
        InvalidInputError: for an unknown solver, a bad option, or a
            relaxation or tolerance that is not a small positive number.
    """

    def __init__(
        self,
        solver: str = DEFAULT_HIERARCHY_SOLVER,
        solver_options: dict | None = None,
        *,
        relaxation: float | None = None,
        rank_tolerance: float = 1e-10,
        time_limit: float | None = None,
        cones: bool = False,
    ):
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver={solver!r}: valid choices are {SOLVERS}")
        if relaxation is None:
            relaxation = DEFAULT_RELAXATION[solver]
        if not (np.isfinite(relaxation) and 0 <= relaxation < 1):
            raise InvalidInputError(f"relaxation={relaxation!r}: expected a number in [0, 1)")
        if not (np.isfinite(rank_tolerance) and 0 < rank_tolerance < 1):
            raise InvalidInputError(
                f"rank_tolerance={rank_tolerance!r}: expected a number in (0, 1)"
            )
        self.solver = solver
        self.relaxation = float(relaxation)
        self.rank_tolerance = float(rank_tolerance)
        self._options = {**_LEVEL_OPTIONS[solver], **(solver_options or {})}
        self._cones = cones
        self.time_limit = time_limit
        # A bad option or budget fails here.
        make_backend(solver, self._options, cones=cones, time_limit=time_limit)
        self._programs: list[_LevelProgram | None] = []
        #: How many times a level's program had to be rebuilt (more kept rows than allocated).
        self.rebuilds = 0
        #: How many level solves were retried with the kept rows' band widened.
        self.retries = 0

    def _program(self, base: QpMatrices, position: int, needed: int, capacity: int):
        while len(self._programs) <= position:
            self._programs.append(None)
        program = self._programs[position]
        if program is None or program.capacity < needed:
            if program is not None:
                self.rebuilds += 1
            backend = make_backend(
                self.solver, self._options, cones=self._cones, time_limit=self.time_limit
            )
            program = _LevelProgram(base, max(capacity, needed), backend)
            self._programs[position] = program
        return program

    def solve(
        self,
        problem: TickProblem,
        level_z: list | None = None,
        level_active: list | None = None,
    ) -> HierarchySolution:
        """Solves this tick's hierarchy.

        Args:
            problem: This tick's problem (each task's level is its priority).
            level_z, level_active: The previous tick's solution and active set
                of each level solved now (highest first; None entries or None:
                cold, each level then starting from the one above's solution).

        Raises:
            InvalidInputError: when no task counts this tick.
        """
        start = time.perf_counter()
        base = problem.qp
        H_reg, g_reg = base.H, base.g
        levels = level_rows(problem)
        if not levels:
            raise InvalidInputError("no active objective with a positive weight to solve for")
        n = H_reg.shape[0]
        rows_above = np.cumsum([0] + [lv.A.shape[0] for lv in levels])
        kept_A = np.zeros((0, n))
        kept_lower = kept_upper = kept_center = kept_eps = np.zeros(0)
        basis = np.zeros((0, n))  # orthonormal rows: the directions fixed so far
        z_prev = None
        out_z, out_active, status, own = [], [], [], []
        solve_time = 0.0
        failed = None
        timed_out = False
        for position, lv in enumerate(levels):
            program = self._program(base, position, kept_A.shape[0], int(rows_above[position]))
            H = H_reg + lv.A.T @ lv.A
            g = g_reg - lv.A.T @ lv.b
            qp = program.load(base, H, g, kept_A, kept_lower, kept_upper)
            guess, active = _warm(level_z, level_active, position, qp, z_prev)
            solution = program.backend.solve(qp, guess, active)
            if not solution.success and active is not None:  # a stale active set: retry cold
                solve_time += solution.solve_time
                solution = program.backend.solve(qp, guess, None)
            if not solution.success and position > 0:
                # The level above's solution satisfies this program, so its failure is
                # numerical (an active-set solver's infeasibility next to a kept row
                # and a binding inequality): retry once with the kept rows' band widened.
                solve_time += solution.solve_time
                rows = slice(program.num_base, program.num_base + kept_A.shape[0])
                qp.lower[rows] = kept_center - RETRY_WIDENING * kept_eps
                qp.upper[rows] = kept_center + RETRY_WIDENING * kept_eps
                solution = program.backend.solve(qp, z_prev, None)
                self.retries += 1
            solve_time += solution.solve_time
            status.append(solution.status)
            if not solution.success:
                failed = lv.level
                timed_out = solution.timed_out
                break
            z = solution.x
            out_z.append(z)
            out_active.append(solution.active)
            own.append(lv.value(z))
            z_prev = z
            if position + 1 < len(levels):
                F, basis = self._kept_rows(lv.A, basis)
                center = F @ z
                eps = self.relaxation * (1.0 + (np.abs(center).max() if center.size else 0.0))
                kept_A = np.vstack([kept_A, F])
                kept_lower = np.concatenate([kept_lower, center - eps])
                kept_upper = np.concatenate([kept_upper, center + eps])
                kept_center = np.concatenate([kept_center, center])
                kept_eps = np.concatenate([kept_eps, np.full(center.size, eps)])
        solved = levels[: len(out_z)]
        z_final = z_prev if z_prev is not None else np.full(n, np.nan)
        total = time.perf_counter() - start
        return HierarchySolution(
            z=z_final,
            success=z_prev is not None,
            complete=failed is None,
            failed_level=failed,
            levels=[lv.level for lv in levels],
            values=[lv.value(z_final) for lv in solved],
            own_values=own,
            level_z=out_z,
            active=out_active,
            status=status,
            solve_time=solve_time,
            update_time=total - solve_time,
            timed_out=timed_out,
        )

    def _kept_rows(self, A: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows F that fix a level's new directions, and the grown orthonormal basis.

        F = Σ_r V_rᵀ from the SVD of A projected off ``basis``, the directions
        above ``rank_tolerance`` × σ_max(A) only.
        """
        scale = np.linalg.norm(A, 2) if A.size else 0.0
        if scale == 0.0:
            return np.zeros((0, A.shape[1])), basis
        projected = A - (A @ basis.T) @ basis if basis.size else A
        _, sigma, Vt = np.linalg.svd(projected, full_matrices=False)
        keep = sigma > self.rank_tolerance * scale
        Vt = Vt[keep]
        return sigma[keep, None] * Vt, np.vstack([basis, Vt])


def _warm(level_z, level_active, position: int, qp: QpMatrices, z_prev):
    """The guess and active set of one level: the previous tick's when they fit,
    else the level above's solution (feasible for this level)."""
    n = qp.H.shape[0]
    guess, active = z_prev, None
    if level_z is not None and position < len(level_z):
        z = level_z[position]
        if z is not None and z.shape == (n,) and np.all(np.isfinite(z)):
            guess = z
    if level_active is not None and position < len(level_active):
        a = level_active[position]
        if a is not None and a.shape == (n + qp.A.shape[0],):
            active = a
    return guess, active


@dataclass(frozen=True)
class HierarchyStatus:
    """The hierarchy's part of the controller's status.

    Attributes:
        level_residuals: Each priority level's weighted task residual
            ‖W^½(A x − b)‖ at the command, highest level first (NaN for a
            level not solved).
        failed_level: The first level whose QP failed at the last tick (the
            command then serves the levels above it), or None.
        level_failures: Ticks at which a lower level failed (the higher ones solved).
    """

    level_residuals: tuple[float, ...]
    failed_level: int | None
    level_failures: int


@register_strategy
class Hierarchy(Strategy):
    """The strict hierarchy by the tasks' levels (0 the highest; a level's tasks weighted).

    When a lower level's QP fails the command is the solution of the levels above
    (it satisfies every constraint and serves the higher tasks); the status says
    so (:class:`HierarchyStatus`). The per-level warm starts are Context state.

    Settings:
        relaxation: Relative relaxation of the kept residuals (None: the
            solver's :data:`DEFAULT_RELAXATION`).
    """

    name = "hocra"
    default_solver = DEFAULT_HIERARCHY_SOLVER
    settings = ("relaxation",)

    def __init__(self, setup: StrategySetup, relaxation: float | None = None):
        super().__init__(setup)
        self.solver = HierarchicalSolver(
            setup.solver,
            setup.solver_options,
            relaxation=relaxation,
            time_limit=setup.time_limit,
            cones=setup.cones,
        )
        self.levels = sorted(set(setup.task_levels))
        n, m = setup.num_z, setup.num_rows
        # Each level's program has the base rows plus the rows kept from the levels above.
        self._active_sizes = []
        above = 0
        for level in self.levels:
            self._active_sizes.append(n + m + above)
            above += sum(
                size
                for size, lv in zip(setup.task_sizes, setup.task_levels, strict=True)
                if lv == level
            )

    def state(self) -> dict[str, np.ndarray]:
        n = self.setup.num_z
        entries = {}
        for position, size in enumerate(self._active_sizes):
            entries[f"level_{position}_z"] = np.full(n, np.nan)
            # [length; flags…] of the level program's active set (padded).
            entries[f"level_{position}_active"] = np.zeros(1 + size)
        # Each level's residual at the command (NaN: not solved), then
        # [failed level (−1: none); ticks with a failed lower level].
        entries["level_values"] = np.full(len(self.levels), np.nan)
        entries["level_info"] = np.array([-1.0, 0.0])
        return entries

    def solve(self, problem, guess, state, params) -> StrategySolution:
        solved = [level for level, _ in problem.tasks.by_level()]
        level_z, level_active = [], []
        for level in solved:
            position = self.levels.index(level)
            z = state[f"level_{position}_z"]
            level_z.append(z.copy() if np.all(np.isfinite(z)) else None)
            a = state[f"level_{position}_active"]
            length = int(a[0])
            level_active.append(a[1 : 1 + length].copy() if length else None)
        result = self.solver.solve(problem, level_z, level_active)
        kept = {}
        if result.success:
            for lv, z, active in zip(result.levels, result.level_z, result.active, strict=False):
                position = self.levels.index(lv)
                kept[f"level_{position}_z"] = z
                size = self._active_sizes[position] + 1
                if active is not None and active.size < size:
                    padded = np.zeros(size)
                    padded[0] = active.size
                    padded[1 : 1 + active.size] = active
                    kept[f"level_{position}_active"] = padded
            values = np.full(len(self.levels), np.nan)
            for lv, value in zip(result.levels, result.values, strict=False):
                values[self.levels.index(lv)] = value
            kept["level_values"] = values
            info = state["level_info"].copy()
            info[0] = -1 if result.failed_level is None else result.failed_level
            info[1] += 0 if result.complete else 1
            kept["level_info"] = info
        return StrategySolution(
            z=result.z,
            success=result.success,
            status="; ".join(
                f"level {lv}: {s}" for lv, s in zip(result.levels, result.status, strict=False)
            ),
            status_code=int(
                SolutionResult.kSolutionFound
                if result.success
                else SolutionResult.kSolverSpecificError
            ),
            solve_time=result.solve_time,
            update_time=result.update_time,
            timed_out=result.timed_out and not result.success,
            state=kept,
        )

    def status(self, state) -> HierarchyStatus:
        failed, count = state["level_info"]
        return HierarchyStatus(
            level_residuals=tuple(float(v) for v in state["level_values"]),
            failed_level=None if failed < 0 else int(failed),
            level_failures=int(count),
        )

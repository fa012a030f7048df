"""Strict task hierarchy (OCRA's HOCRA) as a sequence of QPs, one per priority level.

Each :class:`~ocra_drake.terms.Objective` carries a hierarchy ``level``
(0 the highest). Tasks of one level are weighted among themselves; level k
may not degrade what the levels above achieved. With Ā_k, b̄_k the rows of
level k's tasks in the solver's variables z, scaled by the square roots of
their weights (W^½ A, W^½ b), level k solves

    minimize    ‖Ā_k z − b̄_k‖² + R(z)
    subject to  every constraint of the controller (equation of motion,
                contacts, limits: equalities and inequalities alike, hard),
                |F_j z − F_j z*_j| ≤ ε_j   for every level j < k,

with R the controller's regularization, z*_j level j's solution and F_j the
rows that fix what level j achieved (below). The programs are QPs of fixed
shape, each kept by its own backend (built at the first tick, updated in
place afterwards).

**What is kept from the levels above: the optimal residual vector.** Level
j's objective ‖r_j‖² is strictly convex in its residual r_j = Ā_j z − b̄_j,
so over the (convex) set that the constraints and the levels above leave,
its optimal residual *vector* r_j* is unique, and the points where level j
is optimal are exactly those with Ā_j z − b̄_j = r_j*: keeping the residual
vector is exact for any active set of inequalities, it never asks for
Ā_j z = b̄_j (infeasible when level j could not be met), and it pins only
the row space of Ā_j, the directions the lower levels may not use. (OCRA's
``CascadeQPSolver`` does the same in its ``updateHierarchicalContraints``: each
higher task's rows become equalities A_task x = A_task x* at that task's
optimum, regularization excluded; one commit of April 2016 fixed P x = P x*
with the whole level Hessian P instead, and was replaced four days later.
Here the kept rows are compressed and relaxed, below.) Those rows are
rank-deficient in general (more task rows than directions, e.g. two tasks on
one body, or rows that repeat a higher level's), which active-set solvers
do not accept as equalities. So the fixed rows are compressed, level by
level: F_j are the directions of row(Ā_j) not already fixed by the levels
above (the singular vectors of Ā_j projected off the earlier directions,
scaled by their singular values, i.e. in the weighted task units of level
j), dropping those below ``rank_tolerance`` × ‖Ā_j‖; F_j has full row rank,
and together the F_j span the row spaces of all the levels above.

**Relaxation.** A solver returns z*_j to its tolerance only, so each fixed
row is a two-sided inequality |F_j z − F_j z*_j| ≤ ε_j with
ε_j = ``relaxation`` × (1 + ‖F_j z*_j‖∞) (weighted task units); z*_{k−1}
satisfies all of them, so every level is feasible whenever the first is.
Every kept row then moves by at most its ε on the way down (plus DAQP's
primal tolerance, 1e-6, for a kept row it leaves inactive), so what level j
achieved changes only by the order of the ε of the levels down to j.
Defaults (:data:`DEFAULT_RELAXATION`): 1e-9 for DAQP and Clarabel, 1e-6 for
OSQP (its ε_abs = ε_rel). Tightening DAQP's ``primal_tol`` to 1e-10
made it report false infeasibilities on a third of the synthetic test
problems (a band of 2e-9 next to binding inequalities); Clarabel's level
programs need ``static_regularization_constant`` 1e-7 (at its default 1e-8
it returned NumericalError on iCub's balance-only level).

**Inequalities and rank** need nothing more: every level program holds all
the constraints, and the kept rows are independent by construction.

**DAQP's own hierarchy** (``daqp`` ``break_points``; :class:`DaqpNativeHierarchy`,
kept for comparison) is not used. It softens each level's rows with slacks
weighted 1/ρ = 1e8 against the Hessian given (here the regularization) and
fixes them before the next level; measured, on the synthetic test problems
its level-0 value was 0.15 above the lexicographic one, and on iCub's reach
its levels were 3.2e-4, 5.4e-3 and 2.898 against 3.2e-6, 4.8e-5 and 2.344
for this sequence (it stopped optimizing after level 1), in more time
(median 4.2 ms against 2.9 ms, single-threaded BLAS).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import SolutionResult

from ocra_drake.controllers.formulations import Formulation
from ocra_drake.controllers.qp import QpAssembler, QpMatrices
from ocra_drake.controllers.solvers import SOLVERS, QpBackend, QpSolution, make_backend
from ocra_drake.controllers.weighted import WeightedController
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.terms import ConstraintSet, Objective

#: A level whose program fails (numerically: the level above's solution is
#: feasible for it) is solved once more with its kept rows' relaxation this
#: many times wider (still far below the task units: 1e-6 relative for DAQP).
RETRY_WIDENING = 1e3
#: The hierarchical controllers' default solver: exact active sets, and the
#: fastest for a sequence of small QPs (see the module docstring).
DEFAULT_HIERARCHY_SOLVER = "daqp"
#: Relaxation of the kept residual rows, relative to (1 + their magnitude), per solver.
DEFAULT_RELAXATION = {"daqp": 1e-9, "clarabel": 1e-9, "osqp": 1e-6}
#: Solver options of every level's program, merged under the caller's.
_LEVEL_OPTIONS = {"daqp": {}, "clarabel": {"static_regularization_constant": 1e-7}, "osqp": {}}


@dataclass
class LevelRows:
    """One level's task rows in the solver's variables, weighted: ‖Ā z − b̄‖² = Σ ‖A x − b‖²_W.

    Attributes:
        level: The hierarchy level (0 the highest).
        A: (m, n_z) rows W^½ A (rows of zero weight left out).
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


def level_rows(assembler: QpAssembler, objectives: list[Objective]) -> list[LevelRows]:
    """The active objectives' weighted rows grouped by level, highest level first.

    Call after ``assembler.assemble`` for this tick (the formulation's change
    of variables must be up to date). Inactive objectives, and rows of zero
    weight, are left out; a level with no row left is dropped.

    Raises:
        InvalidInputError: for a negative or non-integer level, or a negative weight.
    """
    by_level: dict[int, list] = {}
    for obj in objectives:
        if not obj.active:
            continue
        level = obj.level
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level < 0:
            raise InvalidInputError(f"task {obj.name!r}: level={level!r}: expected an integer >= 0")
        weighted = assembler.weighted_objective_rows(obj)
        if weighted is not None:
            by_level.setdefault(int(level), []).append((obj.name, *weighted))
    levels = []
    for level in sorted(by_level):
        parts = by_level[level]
        levels.append(
            LevelRows(
                level=level,
                A=np.vstack([p[1] for p in parts]),
                b=np.concatenate([p[2] for p in parts]),
                tasks=[p[0] for p in parts],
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
        active: Each level's active set (the next tick's warm start; None
            when the backend reports none).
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


@dataclass
class HierarchyWarmStart:
    """The previous tick's per-level solutions and active sets (kept in the Context).

    Attributes:
        level_z: Per level position (highest first), the previous z*_k or None.
        active: Per level position, the previous active set or None.
    """

    level_z: list = field(default_factory=list)
    active: list = field(default_factory=list)

    @staticmethod
    def of(solution: HierarchySolution) -> HierarchyWarmStart:
        return HierarchyWarmStart(list(solution.level_z), list(solution.active))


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
        assembler: The controller's QP assembler (its formulation and
            regularization, and the constraint systems' declared rows).
        solver: Backend of every level: one of
            :data:`~ocra_drake.controllers.solvers.SOLVERS`.
        solver_options: Extra options of every level's backend.
        relaxation: Relative relaxation of the kept residual rows (see the
            module docstring); None: :data:`DEFAULT_RELAXATION` of the solver.
        rank_tolerance: Singular values of a level's rows below this fraction
            of its largest are not kept (directions the level hardly sees).
        time_limit: Wall-clock budget of each level's solve, s, or None (the
            default: iteration limits only).

    Raises:
        InvalidInputError: for an unknown solver, a bad option, or a
            relaxation or tolerance that is not a small positive number.
    """

    def __init__(
        self,
        assembler: QpAssembler,
        solver: str = "daqp",
        solver_options: dict | None = None,
        *,
        relaxation: float | None = None,
        rank_tolerance: float = 1e-10,
        time_limit: float | None = None,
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
        self.assembler = assembler
        self.solver = solver
        self.relaxation = float(relaxation)
        self.rank_tolerance = float(rank_tolerance)
        self._options = {**_LEVEL_OPTIONS[solver], **(solver_options or {})}
        self._cones = bool(assembler.qp.cone_A)
        self.time_limit = time_limit
        # A bad option or budget fails here.
        make_backend(solver, self._options, cones=self._cones, time_limit=time_limit)
        self._programs: list[_LevelProgram] = []
        #: How many times a level's program had to be rebuilt (more kept rows than allocated).
        self.rebuilds = 0
        #: How many level solves were retried with the kept rows' band widened.
        self.retries = 0

    def _program(self, position: int, needed: int, capacity: int) -> _LevelProgram:
        base = self.assembler.qp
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
        objectives: list[Objective],
        constraint_sets: list[ConstraintSet],
        warm_start: HierarchyWarmStart | None = None,
    ) -> HierarchySolution:
        """Solves this tick's hierarchy.

        Args:
            objectives: Every task's objective (inactive ones are skipped);
                each one's ``level`` sets its priority.
            constraint_sets: The constraint systems' contributions, in the
                assembler's declared order.
            warm_start: The previous tick's per-level solutions and active
                sets (None: cold start; each level then starts from the one
                above's solution).

        Raises:
            InvalidInputError: for bad levels or weights, or NaN terms.
            OcraDrakeError: for constraint rows other than declared.
        """
        start = time.perf_counter()
        assembler = self.assembler
        base = assembler.assemble([], constraint_sets)  # constraints and regularization
        H_reg, g_reg = base.H.copy(), base.g.copy()
        levels = level_rows(assembler, objectives)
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
            program = self._program(position, kept_A.shape[0], int(rows_above[position]))
            H = H_reg + lv.A.T @ lv.A
            g = g_reg - lv.A.T @ lv.b
            qp = program.load(base, H, g, kept_A, kept_lower, kept_upper)
            guess, active = _warm(warm_start, position, qp, z_prev)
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


def _warm(warm: HierarchyWarmStart | None, position: int, qp: QpMatrices, z_prev):
    """The guess and active set of one level: the previous tick's when they fit,
    else the level above's solution (feasible for this level)."""
    n = qp.H.shape[0]
    guess, active = z_prev, None
    if warm is not None:
        if position < len(warm.level_z):
            z = warm.level_z[position]
            if z is not None and z.shape == (n,) and np.all(np.isfinite(z)):
                guess = z
        if position < len(warm.active):
            a = warm.active[position]
            if a is not None and a.shape == (n + qp.A.shape[0],):
                active = a
    return guess, active


class DaqpNativeHierarchy:
    """The same hierarchy solved by DAQP's own hierarchical mode (for comparison).

    DAQP (``break_points``) takes the constraints as its first level and
    each task level's weighted rows as soft equalities of the next ones; at
    each level it minimizes the slacks (weighted 1/ρ, ρ = 1e-8, against the
    Hessian given), then fixes them and moves down. The Hessian given is the
    controller's regularization, scaled by ``hessian_scale`` (DAQP's level
    solutions balance the slacks against it).

    Args:
        assembler: The controller's QP assembler.
        options: DAQP settings.
        hessian_scale: Factor on the regularization Hessian handed to DAQP.
    """

    def __init__(
        self, assembler: QpAssembler, options: dict | None = None, *, hessian_scale: float = 1.0
    ):
        import daqp

        self._daqp = daqp
        self.assembler = assembler
        self._options = {"iter_limit": 10000, **(options or {})}
        self.hessian_scale = float(hessian_scale)
        self._model = None
        self._shape = None

    def solve(
        self, objectives: list[Objective], constraint_sets: list[ConstraintSet]
    ) -> HierarchySolution:
        start = time.perf_counter()
        base = self.assembler.assemble([], constraint_sets)
        levels = level_rows(self.assembler, objectives)
        n = base.H.shape[0]
        A = np.vstack([base.A, *[lv.A for lv in levels]])
        lower = np.concatenate([base.var_lower, base.lower, *[lv.b for lv in levels]])
        upper = np.concatenate([base.var_upper, base.upper, *[lv.b for lv in levels]])
        lower = np.where(np.isfinite(lower), lower, -1e30)
        upper = np.where(np.isfinite(upper), upper, 1e30)
        sense = np.where(lower == upper, 5, 0).astype(np.int32)
        breaks = np.cumsum([n + base.A.shape[0]] + [lv.A.shape[0] for lv in levels])
        breaks = breaks.astype(np.int32)
        H = self.hessian_scale * base.H
        f = self.hessian_scale * base.g
        loaded = time.perf_counter()
        if self._model is None or self._shape != A.shape:
            self._model = self._daqp.Model()
            self._model.settings = self._options
            self._model.setup(H, f, A, upper, lower, sense, break_points=breaks)
            self._shape = A.shape
        else:
            self._model.update(
                H=H, f=f, A=A, bupper=upper, blower=lower, sense=sense, break_points=breaks
            )
        x, _, flag, _ = self._model.solve()
        solved = time.perf_counter()
        x = np.asarray(x)
        success = int(flag) >= 1 and bool(np.all(np.isfinite(x)))
        if not success:
            x = np.full(n, np.nan)
        return HierarchySolution(
            z=x,
            success=success,
            complete=success,
            failed_level=None if success else levels[0].level,
            levels=[lv.level for lv in levels],
            values=[lv.value(x) for lv in levels],
            own_values=[lv.value(x) for lv in levels],
            level_z=[x],
            active=[None],
            status=[str(int(flag))],
            solve_time=solved - loaded,
            update_time=loaded - start,
        )


def weighted_solution(
    assembler: QpAssembler,
    backend: QpBackend,
    objectives: list[Objective],
    constraint_sets: list[ConstraintSet],
    x_guess: np.ndarray | None = None,
) -> QpSolution:
    """The weighted sum (WOCRA) of the same objectives, every level summed (for comparisons).

    Raises:
        OcraDrakeError: when the solve fails.
    """
    qp = assembler.assemble(objectives, constraint_sets)
    solution = backend.solve(qp, x_guess)
    if not solution.success:
        raise OcraDrakeError(f"the weighted QP failed: {solution.status}")
    return solution


class HierarchicalController(WeightedController):
    """Strict-hierarchy whole-body controller (OCRA's HOCRA), periodic, as a Drake system.

    The ports, the state, the fallback and the outputs are the weighted
    controller's (:class:`~ocra_drake.controllers.weighted.WeightedController`);
    the tick solves the levels of :class:`HierarchicalSolver` instead of one
    weighted QP: each task's ``hierarchy_level`` is its priority (0 highest),
    tasks of one level are weighted among themselves.

    .. pydrake_system::

        name: HierarchicalController
        input_ports:
        - robot_state
        - objective_<task> (one per task)
        - constraints_<constraint> (one per constraint system)
        - qp_enabled
        output_ports:
        - torques
        - accelerations
        - contact_forces
        - status
        - solve_time

    When a lower level's QP fails, the command is the solution of the
    levels above (it satisfies every constraint and serves the higher
    tasks); ``status`` reports it (``failed_level``, ``level_failures``).
    When the first level fails, the fallback takes over as in the weighted
    controller. The per-level warm starts (solutions and active sets) are
    discrete state: a Context's result depends on the Context alone.

    Args:
        task_levels: Task name → its hierarchy level (0 the highest).
        task_rows: Task name → its number of objective rows (sizes the
            per-level warm starts).
        relaxation: Relative relaxation of the kept residuals (None: the
            solver's :data:`DEFAULT_RELAXATION`).
        solver: "daqp" by default (exact and fastest for the level
            sequence; OSQP's tolerance makes it unreliable there).
        **kwargs: As :class:`WeightedController` (model, constraints,
            period, solver_options, regularization, fallback,
            torque_limit_scale, formulation).

    Raises:
        InvalidInputError: for a task without a level or row count, or any
            bad argument of the weighted controller.
    """

    def __init__(
        self,
        *,
        task_levels,
        task_rows,
        solver: str = DEFAULT_HIERARCHY_SOLVER,
        relaxation: float | None = None,
        **kwargs,
    ):
        task_levels = dict(task_levels)
        task_rows = dict(task_rows)
        missing = [n for n in task_levels if n not in task_rows] + [
            n for n in task_rows if n not in task_levels
        ]
        if missing:
            raise InvalidInputError(f"tasks {missing!r} need both a level and a row count")
        for name, level in task_levels.items():
            if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level < 0:
                raise InvalidInputError(f"task {name!r}: level={level!r}: expected an integer >= 0")
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver={solver!r}: valid choices are {SOLVERS}")
        self.task_levels = task_levels
        self.relaxation = relaxation
        super().__init__(task_names=list(task_levels), solver=solver, **kwargs)
        self.set_name("HierarchicalController")
        # A bad relaxation fails here, not at the first tick.
        probe = HierarchicalSolver(
            QpAssembler(
                self.layout,
                self._shapes,
                self._regularization,
                Formulation(self.formulation, self.layout, self.model),
            ),
            solver,
            self._solver_options,
            relaxation=relaxation,
        )
        n_z = probe.assembler.formulation.num_z
        m = probe.assembler.qp.A.shape[0]
        levels = sorted(set(task_levels.values()))
        #: The distinct levels, highest first (a tick solves those with an active task).
        self.levels = levels
        rows_above = 0
        self._level_z_index = []
        self._level_active_index = []
        for level in levels:
            self._level_z_index.append(self.DeclareDiscreteState(np.full(n_z, np.nan)))
            # [length; flags…] of the level program's active set (padded).
            self._level_active_index.append(
                self.DeclareDiscreteState(np.zeros(1 + n_z + m + rows_above))
            )
            rows_above += sum(task_rows[t] for t, lv in task_levels.items() if lv == level)
        # Each level's residual at the command (NaN: not solved), then
        # [failed level (−1: none); ticks with a failed lower level].
        self._level_values_index = self.DeclareDiscreteState(np.full(len(levels), np.nan))
        self._level_info_index = self.DeclareDiscreteState(np.array([-1.0, 0.0]))

    def _extend_workspace(self, ws) -> None:
        ws.hierarchy = HierarchicalSolver(
            ws.assembler,
            self.solver,
            self._solver_options,
            relaxation=self.relaxation,
            time_limit=self.solver_time_limit,
        )
        ws.hierarchy_solution = None

    def _warm_start(self, context, objectives) -> HierarchyWarmStart:
        """The stored warm starts of the levels this tick solves, in the solver's order."""
        solved = sorted(
            {o.level for o in objectives if o.active and np.any(np.asarray(o.weight) > 0)}
        )
        level_z, active = [], []
        for level in solved:
            if level not in self.levels:
                level_z.append(None)
                active.append(None)
                continue
            position = self.levels.index(level)
            z = context.get_discrete_state(self._level_z_index[position]).get_value()
            level_z.append(z.copy() if np.all(np.isfinite(z)) else None)
            a = context.get_discrete_state(self._level_active_index[position]).get_value()
            length = int(a[0])
            active.append(a[1 : 1 + length].copy() if length else None)
        return HierarchyWarmStart(level_z, active)

    def _solve(self, context, ws, objectives, constraint_sets) -> QpSolution:
        solution = ws.hierarchy.solve(
            objectives, constraint_sets, self._warm_start(context, objectives)
        )
        ws.hierarchy_solution = solution
        return QpSolution(
            x=solution.z,
            success=solution.success,
            status="; ".join(
                f"level {lv}: {s}" for lv, s in zip(solution.levels, solution.status, strict=False)
            ),
            solve_time=solution.solve_time,
            update_time=solution.update_time,
            status_code=int(
                SolutionResult.kSolutionFound
                if solution.success
                else SolutionResult.kSolverSpecificError
            ),
            timed_out=solution.timed_out and not solution.success,
        )

    def _store_warm_start(self, context, discrete_state, ws, solution) -> None:
        hierarchy = ws.hierarchy_solution
        positions = [self.levels.index(lv) for lv in hierarchy.levels[: len(hierarchy.level_z)]]
        for position, z, active in zip(positions, hierarchy.level_z, hierarchy.active, strict=True):
            discrete_state.get_mutable_vector(self._level_z_index[position]).SetFromVector(z)
            vector = discrete_state.get_mutable_vector(self._level_active_index[position])
            if active is not None and active.size < vector.size():
                padded = np.zeros(vector.size())
                padded[0] = active.size
                padded[1 : 1 + active.size] = active
                vector.SetFromVector(padded)
        values = np.full(len(self.levels), np.nan)
        for lv, value in zip(hierarchy.levels, hierarchy.values, strict=False):
            values[self.levels.index(lv)] = value
        discrete_state.get_mutable_vector(self._level_values_index).SetFromVector(values)
        info = context.get_discrete_state(self._level_info_index).get_value().copy()
        info[0] = -1 if hierarchy.failed_level is None else hierarchy.failed_level
        info[1] += 0 if hierarchy.complete else 1
        discrete_state.get_mutable_vector(self._level_info_index).SetFromVector(info)

    def _status_extras(self, context) -> dict:
        values = context.get_discrete_state(self._level_values_index).get_value()
        failed, count = context.get_discrete_state(self._level_info_index).get_value()
        return {
            "level_residuals": tuple(float(v) for v in values),
            "failed_level": None if failed < 0 else int(failed),
            "level_failures": int(count),
        }

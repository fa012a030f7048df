"""Generalized hierarchical control (GHC; Liu, Tan & Padois, Autonomous Robots 40, 2016).

**Priority matrix.** Between tasks i and j, α_ij ∈ [0, 1] is how much task
i is projected into the null space of task j (Liu et al.'s convention, as in
OCRA's ``GHCJTController::setTaskProjectors``: row i of the matrix holds
task i's priorities): α_ij = 1 and α_ji = 0, j is strictly above i;
α_ij = α_ji = 0, the two are weighted against each other; values in between
are partial priorities, and ramping α_ij from 1 to 0 while α_ji goes from 0
to 1 swaps the two tasks continuously. The diagonal is ignored (α_ii = 0).
:func:`priorities_from_levels` gives the matrix of a strict hierarchy by
levels (α_ij = 1 when level_j < level_i, else 0). Proposed task-set format:
the default matrix follows each task's ``hierarchy_level``, and a
``<priorities>`` element overrides pairs,
``<priority task="LeftHandFarReach" under="ComTask" alpha="1.0"/>``
(α_{task, under}), each a run-time parameter the controller may ramp over a
transition time.

**Generalized projector** (Liu et al., section 3; OCRA's
``GHCJTController::computeProjector``): for task i, the rows of all the
other tasks, sorted by decreasing α_ij, are orthonormalized in that order
(tasks of equal α together), each new direction u taking the α of the task
it comes from; then P_i = I − Σ_u α_u u uᵀ. With α ∈ {0, 1} it is the
projector onto the null space of the tasks above i; it is symmetric with
eigenvalues in [0, 1], and continuous in α (tasks whose α cross have equal α
at the crossing, where their order does not matter). Here the rows are the
tasks' rows in the solver's variables z, weighted (Ā_i = W_i^½ A_i), and
projected onto the null space of the controller's equality constraints
(equation of motion, contacts' no-motion rows): Ã_i = Ā_i (I − VᵀV), V an
orthonormal basis of their rows, so that the projectors act on the motions
the constraints allow (in the ``reduced`` formulation, Liu et al.'s
dynamically consistent rows).

**GHC's solution and the QP that has it.** GHC sums the tasks' generalized
forces, each projected by its task's projector (τ = Σ_i P_i J_iᵀ f_i in
OCRA's ``GHCJTController``). With the tasks' forces taken as the gradients
of their squared errors, its solution without inequalities is the z (on the
constraints' affine set) where Σ_i P_i Ã_iᵀ r_i = 0, r_i = Ā_i z − b̄_i.
That operator is not symmetric: solved as a variational inequality with the
inequality constraints (DAQP's ``is_avi``), it is not monotone, and on
iCub's reach problems it had several solutions (jumps of 10³ in z along an
α ramp) and DAQP failed on some α. So this module solves a strictly convex
QP with the same solution whenever no inequality binds: with
Y = [Ã_1; …; Ã_n] and Z = [P_1Ã_1ᵀ … P_nÃ_nᵀ], the residuals GHC reaches are
split by the projector Π = Y (Z Y)⁺ Z onto range(Y) (what the tasks can
achieve together) along null(Z) (what the priorities give up), and the tasks
are weighted in the metric in which that split is orthogonal,

    minimize ½ ‖r‖²_M + regularization,   M = ΠᵀΠ + (I − Π)ᵀ(I − Π),

subject to every constraint (r the stacked r_i; M is positive definite).
Its optimality on the constraints' affine set, Yᵀ M r = 0, holds exactly
when r lies in null(Z): GHC's condition. Its limits:

- α = 0 everywhere: P_i = I, Z = Yᵀ, Π is the orthogonal projector onto
  range(Y) and M = I (to round-off, checked ≤ 1e-9): the QP is the weighted
  QP (WOCRA: same Hessian, gradient, regularization and constraints), so it
  has the weighted solution, with any backend.
- α_ij = 1 exactly when level_j < level_i: the projected-force condition is,
  level by level, the optimality of level k in the null space of the levels
  above (the levels above have no force along level k's new directions, the
  ones below are projected out), so the solution is the strict hierarchy
  (HOCRA's residuals) when every constraint is an equality or the
  inequalities do not bind; the regularization biases both (differently) by
  its own small order. When inequalities bind, the QP trades the tasks in
  the metric M: the higher tasks are favoured (on iCub's 45 cm reach, the
  CoM error falls from 0.33 weighted to 0.12 m/s² at α = 1), not kept:
  :class:`~ocra_drake.controllers.hierarchy.HierarchicalSolver` is the exact
  strict hierarchy.

In between, M depends continuously on α wherever rank(Z Y) = rank(Y) (the
condition for GHC's solution to be unique, as at both limits), and so does
the solution of the strictly convex QP.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import SolutionResult

from ocra_drake.controllers.formulations import Formulation
from ocra_drake.controllers.qp import QpAssembler
from ocra_drake.controllers.solvers import SOLVERS, QpSolution, make_backend
from ocra_drake.controllers.weighted import WeightedController
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.parameters import (
    DEFAULT_TRANSITION_TIME,
    ParameterSpec,
    RuntimeParameters,
    check_flag,
)
from ocra_drake.terms import ConstraintSet, Objective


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
        update_time: Wall time of the assembly, projectors and metric, s.
        timed_out: Whether the solve ran out of its wall-clock budget.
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


class GeneralizedHierarchy:
    """GHC with a priority matrix that may change every tick, as one QP per tick.

    Args:
        assembler: The controller's QP assembler.
        task_names: The tasks, in the order of the priority matrix's rows and columns.
        solver: The QP backend (one of :data:`~ocra_drake.controllers.solvers.SOLVERS`),
            built once and updated in place.
        solver_options: Its extra options.
        rank_tolerance: Directions whose singular value is below this
            fraction of the largest are dropped (dependent rows, in the
            projectors and in (Z Y)⁺).
        time_limit: Wall-clock budget of each solve, s, or None (the default:
            iteration limits only).

    Raises:
        InvalidInputError: for repeated task names, an unknown solver or
            option, or a bad tolerance.
    """

    def __init__(
        self,
        assembler: QpAssembler,
        task_names: Sequence[str],
        solver: str = "daqp",
        solver_options: dict | None = None,
        *,
        rank_tolerance: float = 1e-10,
        time_limit: float | None = None,
    ):
        self.task_names = list(task_names)
        if len(set(self.task_names)) != len(self.task_names):
            raise InvalidInputError(f"task_names={self.task_names!r}: repeated names")
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver={solver!r}: valid choices are {SOLVERS}")
        if not (np.isfinite(rank_tolerance) and 0 < rank_tolerance < 1):
            raise InvalidInputError(
                f"rank_tolerance={rank_tolerance!r}: expected a number in (0, 1)"
            )
        self.assembler = assembler
        self.rank_tolerance = float(rank_tolerance)
        self._index = {name: i for i, name in enumerate(self.task_names)}
        self.backend = make_backend(
            solver, solver_options, cones=bool(assembler.qp.cone_A), time_limit=time_limit
        )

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
        objectives: list[Objective],
        constraint_sets: list[ConstraintSet],
        priorities,
        z_guess: np.ndarray | None = None,
        active_guess: np.ndarray | None = None,
    ) -> GhcSolution:
        """Solves this tick's GHC problem.

        Args:
            objectives: The tasks' objectives (inactive ones are left out).
            constraint_sets: The constraint systems' contributions.
            priorities: (n_tasks, n_tasks) priority matrix α (see the module docstring).
            z_guess, active_guess: The previous tick's solution and active set
                (from the Context), or None.

        Raises:
            InvalidInputError: for a bad priority matrix, an objective of an
                unknown task, or NaN terms.
        """
        start = time.perf_counter()
        alpha = self.check_priorities(priorities)
        qp = self.assembler.assemble([], constraint_sets)
        rows = self._rows(objectives)
        A = np.vstack([a for a, _ in rows.values()])
        b = np.concatenate([b for _, b in rows.values()])
        M = self.metric(rows, alpha)
        MA = M @ A
        qp.H += A.T @ MA
        qp.g -= MA.T @ b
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
        )

    def _rows(self, objectives: list[Objective]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Task index → its weighted rows (W^½ A_z, W^½ b_z), in task order (after assemble)."""
        rows = {}
        for obj in objectives:
            if not obj.active:
                continue
            i = self._index.get(obj.name)
            if i is None:
                raise InvalidInputError(
                    f"objective of task {obj.name!r}, not among {self.task_names!r}"
                )
            weighted = self.assembler.weighted_objective_rows(obj)
            if weighted is not None:
                rows[i] = weighted
        if not rows:
            raise InvalidInputError("no active objective with a positive weight to solve for")
        return dict(sorted(rows.items()))

    def metric(self, rows: dict, alpha: np.ndarray) -> np.ndarray:
        """The task-space metric M = ΠᵀΠ + (I − Π)ᵀ(I − Π) of the stacked rows (see above).

        Π = U (Z U)⁺ Z, with U an orthonormal basis of range(Y): the
        projector onto range(Y) along null(Z) (the same as Y (Z Y)⁺ Z, in the
        tasks' dimension).
        """
        V = self.equality_basis()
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

    def projector(self, objectives: list[Objective], priorities, task: str) -> np.ndarray:
        """Task ``task``'s (n_z, n_z) generalized projector, on the null space of the
        equality rows (after ``assembler.assemble``; for checks)."""
        alpha = self.check_priorities(priorities)
        V = self.equality_basis()
        reduced = {
            i: a - (a @ V.T) @ V if V.size else a for i, (a, _) in self._rows(objectives).items()
        }
        n = V.shape[1]
        P = np.eye(n) - V.T @ V
        for weight, U in self.projector_terms(self._index[task], alpha, reduced):
            P -= weight * (U.T @ U)
        return P

    def equality_basis(self) -> np.ndarray:
        """(r, n_z) orthonormal rows spanning this tick's equality rows (rows with
        lower == upper, and variables with equal bounds)."""
        qp = self.assembler.qp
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


class GhcController(WeightedController):
    """Generalized-hierarchical whole-body controller (GHC), periodic, as a Drake system.

    The ports, the state, the fallback and the outputs are the weighted
    controller's (:class:`~ocra_drake.controllers.weighted.WeightedController`);
    the tick solves :class:`GeneralizedHierarchy`'s QP with this Context's
    priority matrix α, a run-time parameter (and an input port) that ramps
    over the transition time whenever it changes: swapping two tasks'
    priorities, or raising one, is continuous.

    .. pydrake_system::

        name: GhcController
        input_ports:
        - robot_state
        - objective_<task> (one per task)
        - constraints_<constraint> (one per constraint system)
        - qp_enabled
        - priorities (optional: n_tasks², row-major α, overrides the parameter)
        output_ports:
        - torques
        - accelerations
        - contact_forces
        - status
        - solve_time

    Args:
        task_names: The tasks, in the order of α's rows and columns.
        priorities: The initial (n_tasks, n_tasks) α (α_ij: how much task i
            is projected into task j's null space); see :func:`priorities_from_levels`.
        transition_time: Ramp time of α's changes, s (0: they apply at once).
        solver: "daqp" by default.
        **kwargs: As :class:`WeightedController`.

    Raises:
        InvalidInputError: for a priority matrix of the wrong shape or with
            entries outside [0, 1], or any bad argument of the weighted controller.
    """

    def __init__(
        self,
        *,
        task_names,
        priorities,
        transition_time: float = DEFAULT_TRANSITION_TIME,
        solver: str = "daqp",
        **kwargs,
    ):
        task_names = list(task_names)
        super().__init__(task_names=task_names, solver=solver, **kwargs)
        self.set_name("GhcController")
        probe = GeneralizedHierarchy(
            QpAssembler(
                self.layout,
                self._shapes,
                self._regularization,
                Formulation(self.formulation, self.layout, self.model),
            ),
            task_names,
            solver,
            self._solver_options,
        )
        alpha = probe.check_priorities(priorities)
        n = len(task_names)
        self.parameters = RuntimeParameters(
            self,
            [
                ParameterSpec(
                    "priorities",
                    alpha.reshape(-1),
                    "1",
                    check_flag,
                    port=True,
                    doc=f"α, row-major ({n}×{n}): α_ij, how much task i yields to task j",
                    ramp=True,
                )
            ],
            "GHC controller",
            transition_time=transition_time,
            period=self.period,
        )
        self.priorities_input = self.parameters.ports["priorities"]
        num_z = probe.assembler.formulation.num_z
        self._ghc_z_index = self.DeclareDiscreteState(np.full(num_z, np.nan))
        self._ghc_active_index = self.DeclareDiscreteState(
            np.zeros(num_z + probe.assembler.qp.A.shape[0])
        )
        self._ghc_values_index = self.DeclareDiscreteState(np.full(n, np.nan))

    def priorities(self, context) -> np.ndarray:
        """The priority matrix in effect in ``context`` (where its ramp is)."""
        n = len(self.task_names)
        return self.parameters.get(context, "priorities").reshape(n, n)

    def set_priorities(self, context, priorities) -> None:
        """Sets the priority matrix (it ramps there over the transition time)."""
        n = len(self.task_names)
        alpha = np.asarray(priorities, dtype=float)
        if alpha.shape != (n, n):
            raise InvalidInputError(
                f"priorities of shape {alpha.shape!r}: expected ({n}, {n}) for tasks "
                f"{self.task_names!r}"
            )
        self.parameters.set(context, "priorities", alpha.reshape(-1))

    def _extend_workspace(self, ws) -> None:
        ws.ghc = GeneralizedHierarchy(
            ws.assembler,
            self.task_names,
            self.solver,
            self._solver_options,
            time_limit=self.solver_time_limit,
        )
        ws.ghc_solution = None

    def _solve(self, context, ws, objectives, constraint_sets) -> QpSolution:
        z = context.get_discrete_state(self._ghc_z_index).get_value()
        guess = z.copy() if np.all(np.isfinite(z)) else None
        active = context.get_discrete_state(self._ghc_active_index).get_value()
        solution = ws.ghc.solve(
            objectives,
            constraint_sets,
            self.priorities(context),
            guess,
            active.copy() if guess is not None else None,
        )
        ws.ghc_solution = solution
        return QpSolution(
            x=solution.z,
            success=solution.success,
            status=solution.status,
            solve_time=solution.solve_time,
            update_time=solution.update_time,
            status_code=int(
                SolutionResult.kSolutionFound
                if solution.success
                else SolutionResult.kSolverSpecificError
            ),
            timed_out=solution.timed_out,
        )

    def _store_warm_start(self, context, discrete_state, ws, solution) -> None:
        ghc = ws.ghc_solution
        discrete_state.get_mutable_vector(self._ghc_z_index).SetFromVector(ghc.z)
        if ghc.active is not None:
            discrete_state.get_mutable_vector(self._ghc_active_index).SetFromVector(ghc.active)
        values = np.array([ghc.values.get(name, np.nan) for name in self.task_names])
        discrete_state.get_mutable_vector(self._ghc_values_index).SetFromVector(values)

    def _status_extras(self, context) -> dict:
        values = context.get_discrete_state(self._ghc_values_index).get_value()
        return {"task_residuals": tuple(float(v) for v in values)}

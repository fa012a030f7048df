"""QP solver backends: take :class:`~ocra_drake.controllers.qp.QpMatrices`, return x.

- :class:`DrakeProgramBackend` keeps one ``MathematicalProgram`` per backend
  instance, built at the first solve and updated in place afterwards
  (``UpdateCoefficients``), and solves it with Drake's OSQP (warm-started
  from the previous solution) or Clarabel (interior point, cones).
- :class:`DaqpBackend` keeps a persistent DAQP workspace (``daqp.Model``:
  set up once, updated in place each tick; a dense dual active-set method,
  Arnström, Bemporad & Axehill, IEEE TAC 2022) warm-started from the previous
  tick's active set, which the controller keeps in its Context state.

Each backend's warm start comes from the Context (the previous solution and
active set), never from a solver's hidden memory, so that two Contexts with
the same state give the same torques.

**Determinism.** By default a solve stops on the solver's iteration limit
only, so its result does not depend on the machine's load. A wall-clock
budget (``time_limit``) is for real-time deployments that ask for one; a solve
that runs out of it returns ``timed_out`` (and the controller counts it).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    MathematicalProgram,
    OsqpSolver,
    SolutionResult,
    SolverOptions,
)

from ocra_drake.controllers.qp import QpMatrices
from ocra_drake.exceptions import InvalidInputError

#: Solvers accepted by the ``solver`` options of the controller and CLIs.
SOLVERS = ("osqp", "clarabel", "daqp")
#: The default solver: a Drake solver interface, chosen by measurement
#: (robustness first, then speed; see docs/formulations.md, "Solvers").
DEFAULT_SOLVER = "osqp"
#: The shortest wall-clock budget of a cold solve (no previous solution: the
#: first tick, or the first after a failure) when a budget is set, s: a cold
#: OSQP solve of a hard problem took 8 ms, and a real-time loop's first tick
#: happens before the robot moves.
COLD_TIME_LIMIT = 50e-3
#: Solvers that take second-order cone constraints (the exact friction cone).
CONE_SOLVERS = ("clarabel",)


@dataclass(frozen=True)
class QpSolution:
    """What a backend returns.

    Attributes:
        x: (n,) solution (NaN when the solve failed).
        success: Whether the solver reported an optimal solution.
        status: The solver's status string.
        solve_time: Wall time of the solve call, s.
        update_time: Wall time spent loading this tick's coefficients into
            the solver's problem, s.
    """

    x: np.ndarray
    success: bool
    status: str
    solve_time: float
    update_time: float = 0.0
    #: ``int`` of Drake's ``SolutionResult`` (0 = kSolutionFound).
    status_code: int = 0
    #: The active set at the solution (one flag per variable bound, then one
    #: per row of A; None if the backend does not report one), for the next
    #: tick's warm start.
    active: np.ndarray | None = None
    #: Iterations the solver took, when it reports them.
    iterations: int = -1
    #: Whether the solve stopped on its wall-clock budget (only with a ``time_limit``).
    timed_out: bool = False

    @property
    def infeasible(self) -> bool:
        """Whether the solver proved the constraints infeasible."""
        return self.status_code == int(SolutionResult.kInfeasibleConstraints)


class QpBackend:
    """Interface of a QP backend. ``solve`` must not keep references to ``qp``'s arrays.

    ``x_guess`` is the previous solution and ``active_guess`` the previous
    active set (a 0/1 flag per variable bound, then per row of A), both from
    the Context state, or None.
    """

    name = "none"
    #: The wall-clock budget of a warm solve, s, or None (iteration limits only).
    time_limit: float | None = None

    def solve(
        self, qp: QpMatrices, x_guess: np.ndarray | None, active_guess: np.ndarray | None = None
    ) -> QpSolution:
        raise NotImplementedError


class DrakeProgramBackend(QpBackend):
    """Solves the QP through a Drake ``MathematicalProgram`` built once.

    Args:
        solver: "osqp" (default) or "clarabel".
        options: Extra solver options, name → value (e.g. ``{"eps_abs": 1e-6}``).
        cones: Whether the problem has second-order cone constraints.
        time_limit: Wall-clock budget of each warm solve, s (a cold one gets at
            least :data:`COLD_TIME_LIMIT`), or None: none, the solve stops on its
            iteration limit only (deterministic).

    Raises:
        InvalidInputError: for an unknown or unavailable solver.
    """

    def __init__(
        self,
        solver: str = "osqp",
        options: dict | None = None,
        *,
        cones: bool = False,
        time_limit: float | None = None,
    ):
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver={solver!r}: valid choices are {SOLVERS}")
        if cones and solver not in CONE_SOLVERS:
            raise InvalidInputError(
                f"solver={solver!r} cannot take second-order cones (a contact with "
                f"friction_cone='exact'); use a solver among {CONE_SOLVERS} or "
                "friction_cone='linear'"
            )
        self.name = solver
        self._solver = OsqpSolver() if solver == "osqp" else ClarabelSolver()
        if not self._solver.available():
            raise InvalidInputError(f"solver={solver!r} is not available in this Drake build")
        defaults = _OSQP_DEFAULTS if solver == "osqp" else _CLARABEL_DEFAULTS
        options, self.time_limit = _split_time_limit(options, time_limit)
        if solver == "clarabel":
            silence_clarabel_timeouts()
        warm, cold = dict(defaults), dict(defaults)
        if self.time_limit is not None:
            warm["time_limit"] = self.time_limit
            cold["time_limit"] = max(self.time_limit, COLD_TIME_LIMIT)
        self._options = self._solver_options({**warm, **options})
        self._cold_options = self._solver_options({**cold, **options})
        self._prog = None
        if options:
            self._check_options(options)

    def _solver_options(self, values: dict) -> SolverOptions:
        options = SolverOptions()
        for key, value in values.items():
            options.SetOption(self._solver.solver_id(), key, value)
        return options

    def _check_options(self, options: dict) -> None:
        """Solves a one-variable QP so that a bad option fails here, not at the first tick."""
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(1)
        prog.AddQuadraticCost([[1.0]], [0.0], x, is_convex=True)
        prog.AddLinearConstraint([[1.0]], [1.0], [2.0], x)  # active: no polish notice
        try:
            self._solver.Solve(prog, None, self._options)
        except RuntimeError as e:
            raise InvalidInputError(f"solver_options={options!r} for {self.name}: {e}") from None

    def _build(self, qp: QpMatrices) -> None:
        prog = MathematicalProgram()
        n = qp.H.shape[0]
        self._x = prog.NewContinuousVariables(n, "x")
        self._cost = prog.AddQuadraticCost(qp.H, qp.g, self._x, is_convex=True)
        self._constraint = prog.AddLinearConstraint(qp.A, qp.lower, qp.upper, self._x)
        # Only the variables that may be bounded get bound rows: OSQP takes each
        # bound as a row of A, and ~60 rows with infinite bounds cost ~8 % of a solve.
        bounded = self._bounded = _bounded_variables(qp)
        self._unbounded = np.setdiff1d(np.arange(n), bounded)
        self._bounds = None
        if bounded.size:
            self._bounds = prog.AddBoundingBoxConstraint(
                qp.var_lower[bounded], qp.var_upper[bounded], self._x[bounded]
            )
        self._cones = [
            prog.AddLorentzConeConstraint(A, c, self._x)
            for A, c in zip(qp.cone_A, qp.cone_c, strict=True)
        ]
        if self.name == "osqp":
            # OSQP prints "Polishing not needed" on every solve whose optimum has no
            # active constraint (a fixed-base arm), whatever its verbosity: a spare
            # variable held at its bound by a linear cost keeps one always active.
            spare = prog.NewContinuousVariables(1, "spare")
            prog.AddLinearCost([1e-3], 0.0, spare)
            prog.AddBoundingBoxConstraint(0.0, 1.0, spare)
        self._prog = prog

    def solve(
        self, qp: QpMatrices, x_guess: np.ndarray | None, active_guess: np.ndarray | None = None
    ) -> QpSolution:
        start = time.perf_counter()
        if self._prog is not None and self._unbounded.size:
            free = self._unbounded
            if np.isfinite(qp.var_lower[free]).any() or np.isfinite(qp.var_upper[free]).any():
                self._prog = None  # a variable bounded for the first time: a new program
        if self._prog is None:
            self._build(qp)
        else:
            self._cost.evaluator().UpdateCoefficients(qp.H, qp.g, 0.0, True)
            self._constraint.evaluator().UpdateCoefficients(qp.A, qp.lower, qp.upper)
            if self._bounds is not None:
                bounded = self._bounded
                self._bounds.evaluator().set_bounds(qp.var_lower[bounded], qp.var_upper[bounded])
            for binding, A, c in zip(self._cones, qp.cone_A, qp.cone_c, strict=True):
                binding.evaluator().UpdateCoefficients(A, c)
        guess = None
        if self.name == "osqp" and x_guess is not None:
            guess = np.append(x_guess, 0.0)  # and the spare variable at its bound
        loaded = time.perf_counter()
        options = self._options if x_guess is not None else self._cold_options
        result = self._solver.Solve(self._prog, guess, options)
        solved = time.perf_counter()
        success = bool(result.is_success())
        x = result.GetSolution(self._x) if success else np.full(qp.H.shape[0], np.nan)
        details = result.get_solver_details()
        if self.name == "osqp":
            timed_out = details.status_val == _OSQP_TIME_LIMIT_REACHED
            iterations = int(details.iter)
        else:
            timed_out = details.status == "MaxTime"
            iterations = int(details.iterations)
        return QpSolution(
            x=x,
            success=success and bool(np.all(np.isfinite(x))),
            status=result.get_solution_result().name,
            status_code=int(result.get_solution_result()),
            solve_time=solved - loaded,
            update_time=loaded - start,
            iterations=iterations,
            timed_out=bool(timed_out) and not success,
        )


class _ClarabelTimeoutFilter(logging.Filter):
    """Drops Drake's "Clarabel returns MaxTime" INFO line: a solve that stops on its
    ``time_limit`` is an expected outcome the controller counts (``QpSolution.timed_out``,
    the status's timeouts), and the line came once per timed-out tick (543 in a 1 s run)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Clarabel returns MaxTime")


_CLARABEL_TIMEOUT_FILTER = _ClarabelTimeoutFilter()


def silence_clarabel_timeouts() -> None:
    """Installs the filter of Drake's per-solve Clarabel timeout line on the ``drake``
    logger (once; other Drake messages pass)."""
    drake_logger = logging.getLogger("drake")
    if _CLARABEL_TIMEOUT_FILTER not in drake_logger.filters:
        drake_logger.addFilter(_CLARABEL_TIMEOUT_FILTER)


def _split_time_limit(options: dict | None, time_limit: float | None):
    """(the options without "time_limit", the budget): a "time_limit" option is the budget.

    Raises:
        InvalidInputError: for a budget that is not a positive number of seconds,
            or two different budgets.
    """
    options = dict(options or {})
    if "time_limit" in options:
        given = options.pop("time_limit")
        if time_limit is not None and given != time_limit:
            raise InvalidInputError(
                f"solver_options time_limit={given!r} and solver_time_limit={time_limit!r}: "
                "give the budget once"
            )
        time_limit = given
    if time_limit is not None and not (
        isinstance(time_limit, (int, float)) and np.isfinite(time_limit) and time_limit > 0
    ):
        raise InvalidInputError(
            f"solver_time_limit={time_limit!r}: expected a positive number of seconds, or None "
            "for no wall-clock budget"
        )
    return options, None if time_limit is None else float(time_limit)


#: OSQP's status value for a solve stopped by its time limit (OSQP 1.x).
_OSQP_TIME_LIMIT_REACHED = 8


def _bounded_variables(qp: QpMatrices) -> np.ndarray:
    """The variables the solver must bound: the declared ones and any finite now."""
    if qp.bounded_variables is None:
        return np.arange(qp.H.shape[0])
    finite = np.flatnonzero(np.isfinite(qp.var_lower) | np.isfinite(qp.var_upper))
    return np.union1d(qp.bounded_variables, finite).astype(int)


# eps 1e-6 with polishing keeps the equation of motion to ~1e-9; adapting rho
# every 25 iterations cut the median solve by ~25 % on the standing task set
# (ocra_drake.bench, interleaved runs: 1080 -> 811 µs).
_OSQP_DEFAULTS = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "adaptive_rho_interval": 25,
    "polishing": 1,
    # Polishing regularizes its KKT system by delta (default 1e-6), which is larger
    # than the QP's own smallest weights (1e-9): with 1e-9 it succeeds on the
    # reduced problem, where 1e-6 leaves OSQP's 1e-5-accurate iterate unpolished.
    "delta": 1e-9,
    "polish_refine_iter": 10,
    # Warm solves take 25-250 iterations, a cold first one ~650 and one with
    # many binding torque limits over 2000; one tick of the 45 cm reach
    # (tasksets/reach_far.xml) needs between 4000 and 8000 (35 ms). With no
    # wall-clock budget by default the limit is what bounds a tick: an
    # infeasible QP spends ~40 ms reaching 10000 before the fallback takes over.
    "max_iter": 10000,
    "verbose": 0,
}
# Clarabel's default gap tolerances (1e-8) leave the torques 1e-3 to 4e-3 N·m
# from the exact solution on iCub's problems (the internal forces have a 1e-5
# curvature); 1e-10 brings every formulation within 1e-5 N·m.
_CLARABEL_DEFAULTS = {
    "verbose": False,
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
}


#: DAQP exit flags → Drake's SolutionResult names.
_DAQP_RESULTS = {
    1: SolutionResult.kSolutionFound,
    2: SolutionResult.kSolutionFound,  # soft optimal
    -1: SolutionResult.kInfeasibleConstraints,
    -2: SolutionResult.kSolverSpecificError,  # cycling
    -3: SolutionResult.kUnbounded,
    -4: SolutionResult.kIterationLimit,
    -5: SolutionResult.kSolverSpecificError,  # non-convex
    -6: SolutionResult.kSolverSpecificError,  # initial active set infeasible
    -7: SolutionResult.kSolverSpecificError,  # time limit
}
#: DAQP's exit flag for a solve stopped by its time limit.
_DAQP_TIME_LIMIT = -7
#: Bound DAQP reads as "no bound".
_DAQP_INF = 1e30
#: DAQP's constraint flags (its ``sense``): an equality is active and immutable; an
#: immutable inactive constraint is never added to the working set.
_DAQP_IMMUTABLE = 4
_DAQP_EQUALITY = 5


class DaqpBackend(QpBackend):
    """A persistent DAQP workspace, updated in place and warm-started from the Context.

    DAQP is a dense dual active-set solver: exact up to round-off at its
    solution (no tolerance-limited first-order iterations), cheap when warm
    started from the previous active set. Setup happens at the first solve;
    afterwards every tick's matrices are loaded with ``Model.update``, and the
    initial working set is the active set of the previous tick (kept in the
    controller's state), so the result depends only on the Context.

    Args:
        options: DAQP settings (``iter_limit``, ``primal_tol``, ...).
        time_limit: Wall-clock budget of each warm solve, s (a cold one gets at
            least :data:`COLD_TIME_LIMIT`), or None: iteration limit only.

    Raises:
        InvalidInputError: for an unknown setting or a missing ``daqp`` package.
    """

    name = "daqp"

    def __init__(self, options: dict | None = None, *, time_limit: float | None = None):
        try:
            import daqp
        except ImportError:  # pragma: no cover - a dependency of ocra_drake
            raise InvalidInputError(
                "solver='daqp' needs the daqp package (pip install daqp)"
            ) from None
        self._daqp = daqp
        options, self.time_limit = _split_time_limit(options, time_limit)
        self._options = {**_DAQP_DEFAULTS, **options}
        self._cold_options = dict(self._options)
        if self.time_limit is not None:  # DAQP reads 0 as "no limit"
            self._options["time_limit"] = self.time_limit
            self._cold_options["time_limit"] = max(self.time_limit, COLD_TIME_LIMIT)
        probe = daqp.Model()
        unknown = set(self._options) - set(probe.settings)
        if unknown:
            raise InvalidInputError(
                f"solver_options={options!r} for daqp: unknown settings {sorted(unknown)}; "
                f"valid: {sorted(probe.settings)}"
            )
        self._model = None
        self._cold = True
        self._lower = self._upper = self._sense = None

    def solve(
        self, qp: QpMatrices, x_guess: np.ndarray | None, active_guess: np.ndarray | None = None
    ) -> QpSolution:
        start = time.perf_counter()
        # DAQP takes the variable bounds as the first n entries of its bounds.
        n = qp.H.shape[0]
        size = n + qp.A.shape[0]
        if self._lower is None or self._lower.size != size:
            self._lower, self._upper = np.empty(size), np.empty(size)
            self._sense = np.empty(size, dtype=np.int32)
        lower, upper, sense = self._lower, self._upper, self._sense
        lower[:n], lower[n:] = qp.var_lower, qp.lower
        upper[:n], upper[n:] = qp.var_upper, qp.upper
        # Equalities: active and immutable (5). A free row or variable (both bounds
        # infinite: an inactive contact's no-motion rows, a full normal-force cap, every
        # unbounded variable) is inactive and immutable (4): DAQP never considers it.
        free = np.isinf(lower) & np.isinf(upper)
        np.copyto(sense, _DAQP_IMMUTABLE * free)
        sense[lower == upper] = _DAQP_EQUALITY
        if active_guess is not None:
            sense |= (active_guess > 0.5).astype(np.int32) & (sense == 0)
        np.clip(lower, -_DAQP_INF, _DAQP_INF, out=lower)
        np.clip(upper, -_DAQP_INF, _DAQP_INF, out=upper)
        cold = x_guess is None
        if self._model is None:
            self._model = self._daqp.Model()
            self._model.settings = self._cold_options if cold else self._options
            self._cold = cold
            self._model.setup(qp.H, qp.g, qp.A, upper, lower, sense)
        else:
            if cold != self._cold:  # the time budget of a cold or a warm solve
                self._model.settings = self._cold_options if cold else self._options
                self._cold = cold
            self._model.update(H=qp.H, f=qp.g, A=qp.A, bupper=upper, blower=lower, sense=sense)
        loaded = time.perf_counter()
        x, _, flag, info = self._model.solve()
        solved = time.perf_counter()
        result = _DAQP_RESULTS.get(int(flag), SolutionResult.kSolverSpecificError)
        success = result == SolutionResult.kSolutionFound and bool(np.all(np.isfinite(x)))
        lam = np.asarray(info["lam"]) if success else None
        return QpSolution(
            x=np.asarray(x) if success else np.full(qp.H.shape[0], np.nan),
            success=success,
            status=result.name,
            status_code=int(result),
            solve_time=solved - loaded,
            update_time=loaded - start,
            active=None if lam is None else (lam != 0.0).astype(float),
            iterations=int(info.get("iterations", -1)),
            timed_out=int(flag) == _DAQP_TIME_LIMIT,
        )


# DAQP: iter_limit bounds a failing tick; its default tolerances are those of the
# docs (primal 1e-6 on constraint rows).
_DAQP_DEFAULTS = {"iter_limit": 1000, "eq_reduction": 1}


def make_backend(
    solver: str = "osqp",
    options: dict | None = None,
    *,
    cones: bool = False,
    time_limit: float | None = None,
) -> QpBackend:
    """The backend for a solver name (one of :data:`SOLVERS`).

    Args:
        solver: The solver name.
        options: Extra solver options (a "time_limit" among them is the budget).
        cones: Whether the problem has second-order cone constraints.
        time_limit: Wall-clock budget per solve, s, or None (the default: the
            solver stops on its iteration limit only, so that a result does not
            depend on the machine's load).

    Raises:
        InvalidInputError: for an unknown solver, a bad option or budget, or
            cones with a solver that cannot take them.
    """
    if solver == "daqp":
        if cones:
            DrakeProgramBackend(solver, options, cones=cones)  # raises the cone message
        return DaqpBackend(options, time_limit=time_limit)
    return DrakeProgramBackend(solver, options, cones=cones, time_limit=time_limit)

"""QP solver backends: take :class:`~ocra_drake.controllers.qp.QpMatrices`, return x.

:class:`DrakeProgramBackend` keeps one ``MathematicalProgram`` per backend
instance, built at the first solve and updated in place afterwards
(``UpdateCoefficients``), and solves it with Drake's OSQP (warm-started from
the previous solution) or Clarabel. A backend with a persistent solver
workspace can be added by implementing :class:`QpBackend`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from ocra_drake.controllers.qp import QpMatrices
from ocra_drake.exceptions import InvalidInputError

#: Solvers accepted by the ``solver`` options of the controller and CLIs.
SOLVERS = ("osqp", "clarabel")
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


class QpBackend:
    """Interface of a QP backend. ``solve`` must not keep references to ``qp``'s arrays."""

    name = "none"

    def solve(self, qp: QpMatrices, x_guess: np.ndarray | None) -> QpSolution:
        raise NotImplementedError


class DrakeProgramBackend(QpBackend):
    """Solves the QP through a Drake ``MathematicalProgram`` built once.

    Args:
        solver: "osqp" (default) or "clarabel".
        options: Extra solver options, name → value (e.g. ``{"eps_abs": 1e-6}``).

    Raises:
        InvalidInputError: for an unknown or unavailable solver.
    """

    def __init__(self, solver: str = "osqp", options: dict | None = None, *, cones: bool = False):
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
        self._options = SolverOptions()
        defaults = _OSQP_DEFAULTS if solver == "osqp" else _CLARABEL_DEFAULTS
        for key, value in {**defaults, **(options or {})}.items():
            self._options.SetOption(self._solver.solver_id(), key, value)
        self._prog = None
        if options:
            self._check_options(options)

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
        self._cones = [
            prog.AddLorentzConeConstraint(A, c, self._x)
            for A, c in zip(qp.cone_A, qp.cone_c, strict=True)
        ]
        self._prog = prog

    def solve(self, qp: QpMatrices, x_guess: np.ndarray | None) -> QpSolution:
        start = time.perf_counter()
        if self._prog is None:
            self._build(qp)
        else:
            self._cost.evaluator().UpdateCoefficients(qp.H, qp.g, 0.0, True)
            self._constraint.evaluator().UpdateCoefficients(qp.A, qp.lower, qp.upper)
            for binding, A, c in zip(self._cones, qp.cone_A, qp.cone_c, strict=True):
                binding.evaluator().UpdateCoefficients(A, c)
        guess = x_guess if self.name == "osqp" and x_guess is not None else None
        loaded = time.perf_counter()
        result = self._solver.Solve(self._prog, guess, self._options)
        solved = time.perf_counter()
        success = bool(result.is_success())
        x = result.GetSolution(self._x) if success else np.full(qp.H.shape[0], np.nan)
        return QpSolution(
            x=x,
            success=success and bool(np.all(np.isfinite(x))),
            status=result.get_solution_result().name,
            status_code=int(result.get_solution_result()),
            solve_time=solved - loaded,
            update_time=loaded - start,
        )


# eps 1e-6 with polishing keeps the equation of motion to ~1e-9; adapting rho
# every 25 iterations cut the median solve by ~25 % on the standing task set
# (ocra_drake.bench, interleaved runs: 1080 -> 811 µs).
_OSQP_DEFAULTS = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "adaptive_rho_interval": 25,
    "polishing": 1,
    # Warm solves take 25-250 iterations, a cold first one ~650 and one with
    # many binding torque limits over 2000; an infeasible QP spends ~15 ms
    # reaching 4000 (~40 ms for 10000) before the fallback takes over.
    "max_iter": 4000,
    "verbose": 0,
}
_CLARABEL_DEFAULTS = {"verbose": False}


def make_backend(
    solver: str = "osqp", options: dict | None = None, *, cones: bool = False
) -> QpBackend:
    """The backend for a solver name (one of :data:`SOLVERS`).

    Args:
        solver: The solver name.
        options: Extra solver options.
        cones: Whether the problem has second-order cone constraints.

    Raises:
        InvalidInputError: for an unknown solver, a bad option, or cones
            with a solver that cannot take them.
    """
    return DrakeProgramBackend(solver, options, cones=cones)

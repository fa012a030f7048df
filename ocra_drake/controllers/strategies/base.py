"""The strategy interface: one tick's problem in, a solution and the strategy's state out.

A strategy is how the tasks are combined into what the solver minimizes
(weighted, strict hierarchy, generalized hierarchy). The controller system
(:class:`~ocra_drake.controllers.controller.QpController`) owns the ports,
the state, the fallback and the status, and calls its strategy once per tick
with a :class:`~ocra_drake.controllers.problem.TickProblem`. A new strategy
is one module: a :class:`Strategy` subclass decorated with
:func:`register_strategy`, then selected by its name.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.solvers import SolutionResult

from ocra_drake.controllers.problem import TickProblem
from ocra_drake.controllers.solvers import DEFAULT_SOLVER
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.registry import register_strategy, strategy_class, strategy_names

__all__ = [
    "Strategy",
    "StrategySetup",
    "StrategySolution",
    "register_strategy",
    "strategy_class",
    "strategy_names",
]


@dataclass(frozen=True)
class StrategySetup:
    """What a strategy knows when its controller builds it.

    Attributes:
        num_z: Number of solver variables.
        num_rows: Number of linear constraint rows of the problem's ``qp.A``.
        cones: Whether the problem has second-order cone constraints.
        task_names: The tasks, in the order of the problem's task rows.
        task_levels: Each task's hierarchy level (0 the highest).
        task_sizes: Each task's number of rows.
        solver: The QP backend's name (:data:`~ocra_drake.controllers.solvers.SOLVERS`).
        solver_options: Extra options of the backend, or None.
        time_limit: Wall-clock budget of each solve, s, or None (iteration limits only).
    """

    num_z: int
    num_rows: int
    cones: bool
    task_names: tuple[str, ...]
    task_levels: tuple[int, ...]
    task_sizes: tuple[int, ...]
    solver: str
    solver_options: dict | None = None
    time_limit: float | None = None


@dataclass
class StrategySolution:
    """What :meth:`Strategy.solve` returns.

    Attributes:
        z: (n_z,) the solution in the solver's variables (NaN when it failed).
        success: Whether z is a usable command.
        status: The solver's status, for logs.
        status_code: ``int`` of Drake's ``SolutionResult``.
        solve_time: Wall time of the solver calls, s.
        update_time: Wall time of the strategy's own work and the loading of
            the solvers' problems, s.
        timed_out: Whether a solve that failed ran out of its wall-clock budget.
        state: New values of the strategy's state entries (see
            :meth:`Strategy.state`); the controller stores them in the Context.
    """

    z: np.ndarray
    success: bool
    status: str
    status_code: int
    solve_time: float
    update_time: float = 0.0
    timed_out: bool = False
    state: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def infeasible(self) -> bool:
        """Whether the solver proved the constraints infeasible."""
        return self.status_code == int(SolutionResult.kInfeasibleConstraints)


class Strategy:
    """Combines the tasks of a :class:`~ocra_drake.controllers.problem.TickProblem`.

    Subclasses set :attr:`name` and implement :meth:`solve`; they declare the
    state they keep between ticks (warm starts, counters) with :meth:`state`
    and their run-time parameters with :meth:`parameter_specs`. One instance
    lives in each Context's workspace (its solver backends are per Context);
    everything a tick's result depends on is in the state it declares, so that
    two Contexts with the same state give the same command.

    Args:
        setup: The problem's shape, the tasks and the backend.
        **settings: The strategy's own settings (see :attr:`settings`).
    """

    #: The name that selects it (a task set's ``<controller strategy="..."/>``).
    name: ClassVar[str] = ""
    #: The backend used when the caller names none.
    default_solver: ClassVar[str] = DEFAULT_SOLVER
    #: Keyword settings the controller passes on when given (e.g. "relaxation").
    settings: ClassVar[tuple[str, ...]] = ()

    def __init__(self, setup: StrategySetup, **settings):
        unknown = sorted(set(settings) - set(self.settings))
        if unknown:
            raise InvalidInputError(
                f"strategy {self.name!r}: unknown settings {unknown!r}; it takes "
                f"{list(self.settings) or 'none'}"
            )
        self.setup = setup

    def state(self) -> dict[str, np.ndarray]:
        """The state it keeps in the Context: name → initial value (fixed sizes)."""
        return {}

    def parameter_specs(self) -> list:
        """Its run-time parameters (:class:`~ocra_drake.parameters.ParameterSpec`)."""
        return []

    def solve(
        self,
        problem: TickProblem,
        guess: np.ndarray | None,
        state: Mapping[str, np.ndarray],
        params: Mapping[str, np.ndarray],
    ) -> StrategySolution:
        """Solves one tick.

        Args:
            problem: This tick's problem.
            guess: The previous solution in z (the Context's), or None.
            state: Its state entries' values in the Context (read-only).
            params: Its run-time parameters' values in effect.
        """
        raise NotImplementedError

    def status(self, state: Mapping[str, np.ndarray]):
        """Its status record, from the state entries stored at the last tick (or None)."""
        return None

"""OCRA's weighted strategy (WOCRA): one QP, the weighted sum of every task's error."""

from __future__ import annotations

import time

import numpy as np

from ocra_drake.controllers.solvers import make_backend
from ocra_drake.controllers.strategies.base import (
    Strategy,
    StrategySetup,
    StrategySolution,
    register_strategy,
)


@register_strategy
class Weighted(Strategy):
    """minimize Σ_i ‖A_i z − b_i‖² + regularization subject to every constraint.

    The tasks' weights are in their rows (W^½); their levels are ignored. The
    previous tick's active set (DAQP) is the warm start, kept in the Context.
    """

    name = "wocra"

    def __init__(self, setup: StrategySetup, **settings):
        super().__init__(setup, **settings)
        self.backend = make_backend(
            setup.solver, setup.solver_options, cones=setup.cones, time_limit=setup.time_limit
        )
        n = setup.num_z
        self._H = np.zeros((n, n))
        self._g = np.zeros(n)

    def state(self) -> dict[str, np.ndarray]:
        # The previous solution's active set: one flag per variable bound, then per row.
        return {"active": np.zeros(self.setup.num_z + self.setup.num_rows)}

    def solve(self, problem, guess, state, params) -> StrategySolution:
        start = time.perf_counter()
        problem.weighted_cost(self._H, self._g)
        qp = problem.qp.with_cost(self._H, self._g)
        loaded = time.perf_counter()
        solution = self.backend.solve(qp, guess, state["active"] if guess is not None else None)
        kept = {}
        if solution.success and solution.active is not None:
            kept["active"] = solution.active
        return StrategySolution(
            z=solution.x,
            success=solution.success,
            status=solution.status,
            status_code=solution.status_code,
            solve_time=solution.solve_time,
            update_time=loaded - start + solution.update_time,
            timed_out=solution.timed_out,
            state=kept,
        )

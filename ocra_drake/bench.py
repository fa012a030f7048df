"""Time the controller tick: ``python -m ocra_drake.bench [TASKSET] [--json FILE]``.

Builds the whole-body controller from a task set (default
``tasksets/standing.xml``) on iCub's control plant once per configuration
(every solver backend × formulation unless ``--solver``/``--formulation``
choose; the weighted controller unless ``--controller`` names strategies),
and ticks them **interleaved**: each state of a seeded sequence (the
standing posture with small joint perturbations and velocities, a new state
every tick so that no cache is reused) goes through every configuration in
turn, so that the machine's slow and fast moments are shared fairly and the
ratios between configurations can be trusted more than single figures.

For each configuration it reports the tick time (median, p90, p99, max, µs),
the median split into

- ``model``: setting the plant Context and computing every declared quantity;
- ``tasks``: every task's objective and every constraint's rows;
- ``qp_update``: assembling the QP in the formulation's variables and
  loading it into the solver;
- ``solve``: the solver call;

and the problem's size. The JSON keeps the default configuration's figures
at the top level (``tick_us``, ``split_us``, sizes) and lists every
configuration under ``configurations``.

The machine is shared and noisy: compare runs made in the same session, and
read medians and ratios rather than single figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ocra_drake.cli import check_output_path
from ocra_drake.controllers.blas import single_threaded_blas
from ocra_drake.controllers.formulations import FORMULATIONS
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.registry import DEFAULT_STRATEGY, STRATEGIES
from ocra_drake.robots.icub import icub_standing_positions, make_icub_control_plant
from ocra_drake.server import DEFAULT_FORMULATION, DEFAULT_SOLVER, WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

DEFAULT_TASKSET = TASKSETS_DIR / "standing.xml"
_SPLIT_KEYS = ("model", "tasks", "qp_update", "solve")


def _percentiles(samples_s) -> dict:
    us = np.asarray(samples_s) * 1e6
    return {
        "median": float(np.median(us)),
        "p90": float(np.percentile(us, 90)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


class _Configuration:
    """One controller being timed."""

    def __init__(self, plant, taskset, strategy, solver, formulation, rest):
        self.strategy, self.solver, self.formulation = strategy, solver, formulation
        self.wbc = wbc = WholeBodyController(
            plant=plant,
            taskset=taskset,
            strategy=strategy,
            solver=solver,
            formulation=formulation,
        )
        self.context = wbc.CreateDefaultContext()
        self.ctrl_context = wbc.GetSubsystemContext(wbc.controller, self.context)
        self.state_port = wbc.GetInputPort("state")
        self.state_port.FixValue(self.context, rest)
        wbc.ExecuteInitializationEvents(self.context)
        self.status_port = wbc.controller.GetOutputPort("status")
        self.ticks, self.splits, self.failures = [], {k: [] for k in _SPLIT_KEYS}, 0

    def tick(self, x, record: bool) -> None:
        self.state_port.FixValue(self.context, x)
        self.context.SetDiscreteState(self.wbc.EvalUniquePeriodicDiscreteUpdate(self.context))
        status = self.status_port.Eval(self.ctrl_context)
        if not record:
            return
        self.failures += 0 if status.success else 1
        self.ticks.append(status.tick_time)
        for key, value in self.wbc.controller.last_timing_split(self.ctrl_context).items():
            self.splits[key].append(value)

    def report(self) -> dict:
        qp = self.wbc.controller._ws(self.ctrl_context).assembler.qp
        equal_rows = qp.lower == qp.upper
        bounded_rows = ~equal_rows & (np.isfinite(qp.lower) | np.isfinite(qp.upper))
        fixed = qp.var_lower == qp.var_upper
        bounded = ~fixed & (np.isfinite(qp.var_lower) | np.isfinite(qp.var_upper))
        return {
            "controller": self.strategy,
            "solver": self.solver,
            "formulation": self.formulation,
            "tick_us": _percentiles(self.ticks),
            "split_us": {k: float(np.median(v) * 1e6) for k, v in self.splits.items()},
            "qp_failures": self.failures,
            "variables": int(qp.H.shape[0]),
            "equalities": int(equal_rows.sum() + fixed.sum()),
            "inequalities": int(bounded_rows.sum() + bounded.sum()),
        }


def run_benchmark(
    taskset_paths,
    *,
    ticks: int = 3000,
    warmup: int = 200,
    solvers=None,
    formulations=None,
    controllers=None,
    seed: int = 0,
) -> dict:
    """Times ``ticks`` ticks of every configuration, interleaved (see the module doc).

    Args:
        taskset_paths: Task-set files.
        ticks: Timed ticks per configuration.
        warmup: Untimed ticks first.
        solvers: Solver names (default: every one of :data:`SOLVERS`).
        formulations: Formulation names (default: every one of :data:`FORMULATIONS`).
        controllers: Strategies (:data:`~ocra_drake.server.STRATEGIES`; default
            the weighted one only).
        seed: Seed of the state sequence.
    """
    if ticks < 1:
        raise InvalidInputError(f"ticks={ticks!r}: expected >= 1")
    if warmup < 0:
        raise InvalidInputError(f"warmup={warmup!r}: expected >= 0")
    solvers = list(solvers or SOLVERS)
    formulations = list(formulations or FORMULATIONS)
    for s in solvers:
        if s not in SOLVERS:
            raise InvalidInputError(f"solver={s!r}: valid choices are {SOLVERS}")
    for f in formulations:
        if f not in FORMULATIONS:
            raise InvalidInputError(f"formulation={f!r}: valid choices are {FORMULATIONS}")
    controllers = list(controllers or [DEFAULT_STRATEGY])
    for c in controllers:
        if c not in STRATEGIES:
            raise InvalidInputError(f"controller={c!r}: valid choices are {STRATEGIES}")
    plant = make_icub_control_plant()
    frames, joints = robot_names(plant)
    taskset = read_taskset(*taskset_paths, frames=frames, joints=joints)
    q0 = icub_standing_positions(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    rest = np.concatenate([q0, np.zeros(nv)])
    configurations = [
        _Configuration(plant, taskset, c, s, f, rest)
        for c in controllers
        for s in solvers
        for f in formulations
    ]
    first = configurations[0].wbc
    joint_q = first.model.actuated_position_indices
    joint_v = first.model.actuated_velocity_indices
    rng = np.random.default_rng(seed)
    for i in range(warmup + ticks):
        x = rest.copy()
        x[joint_q] += rng.normal(scale=0.01, size=joint_q.size)
        x[nq + joint_v] = rng.normal(scale=0.05, size=joint_v.size)
        for configuration in configurations:
            configuration.tick(x, record=i >= warmup)
    reports = [c.report() for c in configurations]
    default = next(
        (
            r
            for r in reports
            if (r["controller"], r["solver"], r["formulation"])
            == (controllers[0], DEFAULT_SOLVER, DEFAULT_FORMULATION)
        ),
        reports[0],
    )
    return {
        "taskset": [str(p) for p in taskset_paths],
        "ticks": ticks,
        "default": {
            "controller": default["controller"],
            "solver": default["solver"],
            "formulation": default["formulation"],
        },
        "tick_us": default["tick_us"],
        "split_us": default["split_us"],
        "qp_failures": default["qp_failures"],
        "variables": default["variables"],
        "equalities": default["equalities"],
        "inequalities": default["inequalities"],
        "tasks": len(first.tasks),
        "contacts": len(first.contacts),
        "configurations": reports,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.bench",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "taskset",
        nargs="*",
        default=[str(DEFAULT_TASKSET)],
        help="task-set XML file(s) (default tasksets/standing.xml)",
    )
    parser.add_argument("--ticks", type=int, default=3000, help="timed ticks (default 3000)")
    parser.add_argument("--warmup", type=int, default=200, help="untimed ticks first")
    parser.add_argument(
        "--solver", choices=SOLVERS, action="append", help="a solver to time (default: all)"
    )
    parser.add_argument(
        "--formulation",
        choices=FORMULATIONS,
        action="append",
        help="a formulation to time (default: all)",
    )
    parser.add_argument(
        "--controller",
        choices=STRATEGIES,
        action="append",
        help="a strategy to time: wocra (weighted, the default), hocra (strict "
        "hierarchy) or ghc (generalized hierarchy); repeat to compare them interleaved",
    )
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = parser.parse_args(argv)
    single_threaded_blas()
    try:
        if args.json:
            check_output_path("--json", args.json)
        result = run_benchmark(
            args.taskset,
            ticks=args.ticks,
            warmup=args.warmup,
            solvers=args.solver,
            formulations=args.formulation,
            controllers=args.controller,
        )
    except (OcraDrakeError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(
        f"controller tick over {result['ticks']} ticks per configuration, interleaved "
        f"({result['tasks']} tasks, {result['contacts']} contacts)"
    )
    print(
        f"  {'controller':<10} {'solver':<9} {'formulation':<11} {'vars':>4} {'eq':>4} {'ineq':>4} "
        f"{'median':>8} {'p90':>8} {'p99':>8} {'max':>8}   split (median µs)"
    )
    for r in result["configurations"]:
        t, s = r["tick_us"], r["split_us"]
        mark = " *" if all(r[k] == v for k, v in result["default"].items()) else "  "
        split = " ".join(f"{k} {v:.0f}" for k, v in s.items())
        fails = f"  {r['qp_failures']} failed QPs" if r["qp_failures"] else ""
        print(
            f"{mark}{r['controller']:<10} {r['solver']:<9} {r['formulation']:<11} "
            f"{r['variables']:>4} {r['equalities']:>4} {r['inequalities']:>4} "
            f"{t['median']:>8.1f} {t['p90']:>8.1f} {t['p99']:>8.1f} {t['max']:>8.1f}"
            f"   {split}{fails}"
        )
    print("  (µs; * the default configuration)")
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        except OSError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Time the controller tick: ``python -m ocra_drake.bench [TASKSET] [--json FILE]``.

Builds the controller from a task set (default ``tasksets/standing.xml``) on
iCub for every configuration (solver × formulation × kernel; ``--solver``,
``--formulation``, ``--kernel`` and ``--controller`` choose), each in its own
process, in ``--rounds`` rounds, and reports the step time (median, p90, p99,
max), its split into phases and which term types the kernel assembled. What is
timed and how to read it: docs/commands.md ("ocra_drake.bench").
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ocra_drake.cli import check_output_path
from ocra_drake.controllers.blas import single_threaded_blas
from ocra_drake.controllers.controller import TIMING_KEYS
from ocra_drake.controllers.formulations import DEFAULT_FORMULATION, FORMULATIONS
from ocra_drake.controllers.kernel import DEFAULT_KERNEL, KERNELS
from ocra_drake.controllers.solvers import DEFAULT_SOLVER, SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.registry import DEFAULT_STRATEGY, strategy_names
from ocra_drake.robots.icub import icub_standing_positions, make_icub_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

DEFAULT_TASKSET = TASKSETS_DIR / "standing.xml"
#: The split of a step: the tick's phases, then the rest of the step.
SPLIT_KEYS = (*TIMING_KEYS, "other")
_CONFIG_KEYS = ("controller", "solver", "formulation", "kernel")


def _percentiles(samples_us) -> dict:
    us = np.asarray(samples_us)
    return {
        "median": float(np.median(us)),
        "p90": float(np.percentile(us, 90)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


def time_configuration(
    taskset_paths, *, controller, solver, formulation, kernel, ticks, warmup, seed
) -> dict:
    """Builds one controller and times ``ticks`` steps of it, in this process.

    Returns:
        A dict: ``steps_us`` (every timed step, µs), ``split_us`` (the median of
        each phase of :data:`SPLIT_KEYS`, µs), ``qp_failures``, the problem's
        ``variables``, ``equalities`` and ``inequalities``, ``assembly`` (term
        type → "compiled" or "python"), ``tasks`` and ``contacts``.
    """
    plant = make_icub_control_plant()
    frames, joints = robot_names(plant)
    taskset = read_taskset(*taskset_paths, frames=frames, joints=joints)
    wbc = WholeBodyController(
        plant=plant,
        taskset=taskset,
        strategy=controller,
        solver=solver,
        formulation=formulation,
        kernel=kernel,
    )
    q0 = icub_standing_positions(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    rest = np.concatenate([q0, np.zeros(nv)])
    context = wbc.CreateDefaultContext()
    ctrl = wbc.controller
    ctrl_context = wbc.GetSubsystemContext(ctrl, context)
    state_port = wbc.GetInputPort("estimated_state")
    state_port.FixValue(context, rest)
    joint_q = wbc.model.actuated_position_indices
    joint_v = wbc.model.actuated_velocity_indices
    rng = np.random.default_rng(seed)
    steps, splits, failures = [], {k: [] for k in SPLIT_KEYS}, 0
    for i in range(warmup + ticks):
        x = rest.copy()
        x[joint_q] += rng.normal(scale=0.01, size=joint_q.size)
        x[nq + joint_v] = rng.normal(scale=0.05, size=joint_v.size)
        start = time.perf_counter()
        state_port.FixValue(context, x)
        status = wbc.tick(context).status
        step = time.perf_counter() - start
        if i < warmup:
            continue
        failures += 0 if status.success else 1
        steps.append(step * 1e6)
        split = ctrl.last_timing_split(ctrl_context)
        for key, value in split.items():
            splits[key].append(value * 1e6)
        splits["other"].append(step * 1e6 - sum(split.values()) * 1e6)
    qp = ctrl.last_problem(ctrl_context).qp
    equal_rows = qp.lower == qp.upper
    bounded_rows = ~equal_rows & (np.isfinite(qp.lower) | np.isfinite(qp.upper))
    fixed = qp.var_lower == qp.var_upper
    bounded = ~fixed & (np.isfinite(qp.var_lower) | np.isfinite(qp.var_upper))
    return {
        "steps_us": steps,
        "split_us": {k: float(np.median(v)) for k, v in splits.items()},
        "qp_failures": failures,
        "variables": int(qp.H.shape[0]),
        "equalities": int(equal_rows.sum() + fixed.sum()),
        "inequalities": int(bounded_rows.sum() + bounded.sum()),
        "assembly": ctrl.term_assembly(ctrl_context),
        "tasks": len(wbc.tasks),
        "contacts": len(wbc.contacts),
    }


def _run_worker(spec: dict) -> dict:
    """Runs :func:`time_configuration` in a fresh Python process."""
    done = subprocess.run(
        [sys.executable, "-m", "ocra_drake.bench", "--worker"],
        input=json.dumps(spec),
        capture_output=True,
        text=True,
        check=False,
    )
    try:
        result = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        result = {"error": done.stderr.strip()[-2000:] or f"exit status {done.returncode}"}
    if "error" in result:
        name = "/".join(str(spec[k]) for k in _CONFIG_KEYS)
        raise OcraDrakeError(f"benchmark of {name} failed: {result['error']}")
    return result


def _check_choices(name, values, valid) -> list:
    for value in values:
        if value not in valid:
            raise InvalidInputError(f"{name}={value!r}: valid choices are {tuple(valid)}")
    return list(values)


def run_benchmark(
    taskset_paths,
    *,
    ticks: int = 3000,
    warmup: int = 200,
    rounds: int = 3,
    solvers=None,
    formulations=None,
    controllers=None,
    kernels=None,
    seed: int = 0,
    processes: bool = True,
) -> dict:
    """Times every configuration (see the module doc).

    Args:
        taskset_paths: Task-set files.
        ticks: Timed steps per configuration and round.
        warmup: Untimed steps first, in each process.
        rounds: How many times every configuration runs, in turn.
        solvers: Solver names (default: every one of :data:`SOLVERS`).
        formulations: Formulation names (default: every one of :data:`FORMULATIONS`).
        controllers: Strategies (:func:`~ocra_drake.registry.strategy_names`; default
            the weighted one only).
        kernels: Assembly kernels (:data:`~ocra_drake.controllers.kernel.KERNELS`;
            default the compiled one only).
        seed: Seed of the state sequence.
        processes: Each configuration in its own process (the default); False runs
            them in this one, one after the other (for debugging; the figures
            then share one process's memory and caches).

    Raises:
        InvalidInputError: on a bad count or name, naming the valid choices.
        OcraDrakeError: when a configuration fails, naming it.
    """
    for name, value, least in (("ticks", ticks, 1), ("warmup", warmup, 0), ("rounds", rounds, 1)):
        if value < least:
            raise InvalidInputError(f"{name}={value!r}: expected >= {least}")
    solvers = _check_choices("solver", solvers or SOLVERS, SOLVERS)
    formulations = _check_choices("formulation", formulations or FORMULATIONS, FORMULATIONS)
    controllers = _check_choices("controller", controllers or [DEFAULT_STRATEGY], strategy_names())
    kernels = _check_choices("kernel", kernels or [DEFAULT_KERNEL], KERNELS)
    taskset_paths = [str(p) for p in taskset_paths]
    for path in taskset_paths:
        if not Path(path).is_file():
            raise InvalidInputError(f"task set {path!r}: no such file")
    configs = [
        dict(zip(_CONFIG_KEYS, combination, strict=True))
        for combination in itertools.product(controllers, solvers, formulations, kernels)
    ]
    runs = [[] for _ in configs]
    for _ in range(rounds):
        for config, done in zip(configs, runs, strict=True):
            spec = {**config, "taskset_paths": taskset_paths, "ticks": ticks}
            spec.update(warmup=warmup, seed=seed)
            if processes:
                done.append(_run_worker(spec))
            else:
                done.append(time_configuration(**spec))
    reports = []
    for config, done in zip(configs, runs, strict=True):
        steps = np.concatenate([r["steps_us"] for r in done])
        last = done[-1]
        reports.append(
            {
                **config,
                "tick_us": _percentiles(steps),
                "round_medians_us": [float(np.median(r["steps_us"])) for r in done],
                "split_us": {
                    k: float(np.median([r["split_us"][k] for r in done])) for k in SPLIT_KEYS
                },
                "qp_failures": int(sum(r["qp_failures"] for r in done)),
                **{k: last[k] for k in ("variables", "equalities", "inequalities", "assembly")},
            }
        )
    wanted = (controllers[0], DEFAULT_SOLVER, DEFAULT_FORMULATION, DEFAULT_KERNEL)
    default = next((r for r in reports if tuple(r[k] for k in _CONFIG_KEYS) == wanted), reports[0])
    return {
        "taskset": taskset_paths,
        "ticks": ticks,
        "rounds": rounds,
        "default": {k: default[k] for k in _CONFIG_KEYS},
        **{
            k: default[k] for k in ("tick_us", "split_us", "qp_failures", "variables", "equalities")
        },
        "inequalities": default["inequalities"],
        "tasks": runs[0][-1]["tasks"],
        "contacts": runs[0][-1]["contacts"],
        "configurations": reports,
    }


def _worker() -> int:
    """``--worker``: one configuration's spec (JSON) on stdin, its figures on stdout."""
    spec = json.loads(sys.stdin.read())
    single_threaded_blas()
    try:
        result = time_configuration(**spec)
    except (OcraDrakeError, ValueError, OSError) as e:
        result = {"error": f"{type(e).__name__}: {e}"}
    print(json.dumps(result))
    return 0 if "error" not in result else 2


def _print_report(result: dict) -> None:
    print(
        f"controller step over {result['ticks']} ticks x {result['rounds']} round(s) per "
        f"configuration, each in its own process ({result['tasks']} tasks, "
        f"{result['contacts']} contacts)"
    )
    print(
        f"  {'controller':<10} {'solver':<9} {'formulation':<11} {'kernel':<8} {'vars':>4} "
        f"{'eq':>4} {'ineq':>4} {'median':>8} {'p90':>8} {'p99':>8} {'max':>8}   "
        "rounds' medians | split (median µs)"
    )
    for r in result["configurations"]:
        t, s = r["tick_us"], r["split_us"]
        mark = " *" if all(r[k] == v for k, v in result["default"].items()) else "  "
        rounds = " ".join(f"{m:.0f}" for m in r["round_medians_us"])
        split = " ".join(f"{k} {v:.0f}" for k, v in s.items())
        fails = f"  {r['qp_failures']} failed QPs" if r["qp_failures"] else ""
        print(
            f"{mark}{r['controller']:<10} {r['solver']:<9} {r['formulation']:<11} "
            f"{r['kernel']:<8} {r['variables']:>4} {r['equalities']:>4} {r['inequalities']:>4} "
            f"{t['median']:>8.1f} {t['p90']:>8.1f} {t['p99']:>8.1f} {t['max']:>8.1f}"
            f"   {rounds} | {split}{fails}"
        )
    print("  (µs; * the default configuration)")
    for kernel in sorted({r["kernel"] for r in result["configurations"]}):
        where = next(r["assembly"] for r in result["configurations"] if r["kernel"] == kernel)
        for place in ("compiled", "python"):
            names = sorted(n for n, w in where.items() if w == place)
            if names:
                print(f"  kernel {kernel}: {place} rows for {', '.join(names)}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--worker"]:
        return _worker()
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
    parser.add_argument("--ticks", type=int, default=3000, help="timed steps (default 3000)")
    parser.add_argument("--warmup", type=int, default=200, help="untimed steps first")
    parser.add_argument("--rounds", type=int, default=3, help="rounds (default 3)")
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
        "--kernel",
        choices=KERNELS,
        action="append",
        help="an assembly to time: compiled (the C++ kernel, the default) or python (the "
        "Python terms); repeat to time both",
    )
    parser.add_argument(
        "--controller",
        choices=strategy_names(),
        action="append",
        help="a strategy to time: wocra (weighted, the default), hocra (strict "
        "hierarchy) or ghc (generalized hierarchy); repeat to compare them",
    )
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="run the configurations in this process (debugging; figures less fair)",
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
            rounds=args.rounds,
            solvers=args.solver,
            formulations=args.formulation,
            controllers=args.controller,
            kernels=args.kernel,
            processes=not args.in_process,
        )
    except (OcraDrakeError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    _print_report(result)
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        except OSError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

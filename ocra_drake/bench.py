"""Time the controller tick: ``python -m ocra_drake.bench [TASKSET] [--json FILE]``.

Runs the whole-body controller built from a task set (default
``tasksets/standing.xml``) on iCub's control plant for ``--ticks`` ticks
(default 3000, after ``--warmup`` untimed ones), each tick on a new state:
the standing posture with small, seeded joint perturbations and velocities,
so that no cache is reused between ticks. Reports the median, p90 and p99
tick time in µs and the median split into

- ``model``: setting the plant Context and computing the shared terms
  (M, C(q,ν)ν, gravity, CoM, point and frame kinematics);
- ``tasks``: every task's objective and every constraint's rows;
- ``qp_update``: assembling the QP matrices and loading them into the
  solver's program;
- ``solve``: the solver call.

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
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.robots.icub import icub_standing_positions, make_icub_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

DEFAULT_TASKSET = TASKSETS_DIR / "standing.xml"


def _percentiles(samples_s) -> dict:
    us = np.asarray(samples_s) * 1e6
    return {
        "median": float(np.median(us)),
        "p90": float(np.percentile(us, 90)),
        "p99": float(np.percentile(us, 99)),
    }


def run_benchmark(
    taskset_paths, *, ticks: int = 3000, warmup: int = 200, solver: str = "osqp", seed: int = 0
) -> dict:
    """Times ``ticks`` controller ticks and returns the figures (see module doc)."""
    if ticks < 1:
        raise InvalidInputError(f"ticks={ticks!r}: expected >= 1")
    if warmup < 0:
        raise InvalidInputError(f"warmup={warmup!r}: expected >= 0")
    plant = make_icub_control_plant()
    frames, joints = robot_names(plant)
    taskset = read_taskset(*taskset_paths, frames=frames, joints=joints)
    wbc = WholeBodyController(plant=plant, taskset=taskset, solver=solver)
    controller = wbc.controller
    context = wbc.CreateDefaultContext()
    ctrl_context = wbc.GetSubsystemContext(controller, context)
    q0 = icub_standing_positions(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    state_port = wbc.GetInputPort("state")
    state_port.FixValue(context, np.concatenate([q0, np.zeros(nv)]))
    wbc.ExecuteInitializationEvents(context)
    rng = np.random.default_rng(seed)
    joints = controller.model.actuated_position_indices
    joint_v = controller.model.actuated_velocity_indices
    tick_times, splits = [], {k: [] for k in ("model", "tasks", "qp_update", "solve")}
    failures = 0
    for i in range(warmup + ticks):
        x = np.concatenate([q0, np.zeros(nv)])
        x[joints] += rng.normal(scale=0.01, size=joints.size)
        x[nq + joint_v] = rng.normal(scale=0.05, size=joint_v.size)
        state_port.FixValue(context, x)
        discrete = wbc.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(discrete)
        status = controller.GetOutputPort("status").Eval(ctrl_context)
        if i < warmup:
            continue
        failures += 0 if status.success else 1
        tick_times.append(status.tick_time)
        for key, value in controller.last_timing_split(ctrl_context).items():
            splits[key].append(value)
    qp = (
        controller._workspace.get_mutable_cache_entry_value(ctrl_context)
        .GetMutableValueOrThrow()
        .assembler.qp
    )
    equal = qp.lower == qp.upper
    bounded = ~equal & (np.isfinite(qp.lower) | np.isfinite(qp.upper))
    return {
        "taskset": [str(p) for p in taskset_paths],
        "solver": solver,
        "ticks": ticks,
        "qp_failures": failures,
        "tick_us": _percentiles(tick_times),
        "split_us": {k: float(np.median(v) * 1e6) for k, v in splits.items()},
        "variables": int(qp.H.shape[0]),
        "equalities": int(equal.sum()),
        "inequalities": int(bounded.sum()),
        "tasks": len(wbc.tasks),
        "contacts": len(wbc.contacts),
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
    parser.add_argument("--solver", choices=SOLVERS, default="osqp")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = parser.parse_args(argv)
    try:
        if args.json:
            check_output_path("--json", args.json)
        result = run_benchmark(
            args.taskset, ticks=args.ticks, warmup=args.warmup, solver=args.solver
        )
    except (OcraDrakeError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t, s = result["tick_us"], result["split_us"]
    print(
        f"controller tick over {result['ticks']} ticks ({result['solver']}, "
        f"{result['variables']} variables, {result['equalities']} equalities, "
        f"{result['inequalities']} inequalities, {result['tasks']} tasks, "
        f"{result['contacts']} contacts)"
    )
    print(
        f"  tick   median {t['median']:8.1f} µs   p90 {t['p90']:8.1f} µs   p99 {t['p99']:8.1f} µs"
    )
    print("  split  " + "   ".join(f"{k} {v:.1f} µs" for k, v in s.items()) + "  (medians)")
    if result["qp_failures"]:
        print(f"  QP failures: {result['qp_failures']}")
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        except OSError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

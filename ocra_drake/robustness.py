"""The robustness suite: how much the controller takes before the robot falls or a rule breaks.

Usage::

    python -m ocra_drake.robustness TASKSET [--json FILE] [--short] [--cases NAME,...]
        [--duration S] [--workers N] [--ray [ADDRESS]]

Every case is one :func:`ocra_drake.sim.run_simulation` of iCub standing
under ``TASKSET`` (each ``duration`` s, 2.5 by default, 2.0 with ``--short``):

- **push scan**: a push of 0.1 s on the floating base at t = 1 s, in the
  directions +x (from behind: iCub faces +x), −x (from the front) and +y
  (from the right side), for every force of :data:`PUSH_FORCES`
  (:data:`SHORT_PUSH_FORCES` with ``--short``). Survival is not monotonic in
  the force (a harder push may trigger a better-suited recovery, or slip),
  so the grid is scanned whole rather than bisected; the largest force
  survived (the robot did not fall) and the largest force with an OK verdict
  (no rule of :class:`~ocra_drake.sim.SimReport` broken) are reported per
  direction.
- **mass −20 %, mass +20 %**: every link's mass and inertia in the simulated
  robot × 0.8 or 1.2, the controller's model nominal;
- **noise**: Gaussian noise σ_q = 1e-3 rad, σ_ν = 1e-2 rad/s (seed 0) on the
  measured joint state; **noise + filter**: the same with the remedy
  (:data:`NOISE_REMEDY`: :class:`~ocra_drake.filters.VelocityFilter` at
  20 Hz on ν and 50 Hz on the joint angles);
- **delay 1, delay 2**: the torques reach the plant one or two more control
  periods late;
- **friction**: :data:`JOINT_FRICTION` N·m of Coulomb friction on every
  joint, unknown to the controller;
- **outage 400 ms**: the QP is switched off from 1 s to 1.4 s (the fallback
  runs);
- **impossible CoM**: the task set's CoM tasks asked for a point
  :data:`IMPOSSIBLE_COM_Y` m to the left of the start (about 20 cm outside
  the left sole's outer edge, at y ≈ 0.11 m).

The cases are independent runs: they execute in a local process pool, one
worker per core (``--workers N``; 1 runs them one after the other in this
process), or on Ray (``--ray [ADDRESS]``, see :mod:`ocra_drake.executors`),
with the same results.

The solves have no wall-clock budget by default (iteration limits only), so
the results do not depend on the machine's load; ``--solver-time-limit S``
gives every solve a real-time budget of S seconds instead (the table then
shows the solves out of time as "t/o").

Per case: fell, verdict, unplanned QP failures (time-outs), fallback ticks, largest
|τ|/limit, NaN-torque ticks, tick p99.9 and largest solve time (ms), the
horizontal offset and the sag of the centre of mass, the tick-to-tick torque
change, and the broken rules. The table goes to stdout; ``--json`` writes
every figure, including each run's whole report. Exit status 0 when every
case ran (whatever it measured), 1 when one stopped on an error, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ocra_drake.cli import check_output_path
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.executors import (
    Executor,
    add_executor_arguments,
    executor_from_args,
    make_executor,
)
from ocra_drake.taskset.shipped import resolve_taskset_path

#: Push directions (world axes; iCub faces +x) and their meaning.
PUSH_DIRECTIONS = {
    "+x": ((1.0, 0.0, 0.0), "from behind"),
    "-x": ((-1.0, 0.0, 0.0), "from the front"),
    "+y": ((0.0, 1.0, 0.0), "from the right side"),
}
#: The push forces scanned in every direction, N.
PUSH_FORCES = (50.0, 75.0, 100.0, 130.0, 160.0, 200.0, 250.0, 300.0)
#: The reduced grid of ``--short`` (what the tests check).
SHORT_PUSH_FORCES = {"+x": (100.0,), "-x": (100.0,), "+y": (130.0,)}
#: When and how long the pushes act, s.
PUSH_START, PUSH_DURATION = 1.0, 0.1
#: The sensor noise case: [σ_q rad, σ_ν rad/s, seed].
SENSOR_NOISE = [1e-3, 1e-2, 0]
#: The remedy for sensor noise: cut-offs of the measured-state filter, Hz.
NOISE_REMEDY = {"velocity_filter_hz": 20.0, "position_filter_hz": 50.0}
#: The unknown joint friction, N·m.
JOINT_FRICTION = 1.0
#: The solver outage, [start, duration] s.
OUTAGE = [1.0, 0.4]
#: The impossible CoM target: this far along world +y from the start, m.
IMPOSSIBLE_COM_Y = 0.31
#: Simulated time of each case, s (full run, ``--short``).
DURATION, SHORT_DURATION = 2.5, 2.0


@dataclass
class Case:
    """One run of the suite.

    Attributes:
        name: Its name in the table ("push +y 130 N", "mass +20%", ...).
        fields: The :class:`~ocra_drake.sim.SimScenario` fields it sets.
        group: "push", "mass", "noise", "delay", "friction", "outage" or "com".
        taskset_variant: "" for the task set as given, "impossible_com" for
            the variant with the CoM target outside the feet.
    """

    name: str
    fields: dict
    group: str
    taskset_variant: str = ""


def push_case(direction: str, force: float) -> Case:
    """The case of a push of ``force`` N in ``direction`` (a key of :data:`PUSH_DIRECTIONS`)."""
    from ocra_drake.sim import Push

    unit, _ = PUSH_DIRECTIONS[direction]
    push = Push(force=[force * u for u in unit], start=PUSH_START, duration=PUSH_DURATION)
    return Case(f"push {direction} {force:g} N", {"pushes": [push]}, "push")


def cases(*, short: bool = False) -> list[Case]:
    """Every case of the suite, push scan first."""
    out = []
    for direction in PUSH_DIRECTIONS:
        forces = SHORT_PUSH_FORCES[direction] if short else PUSH_FORCES
        out += [push_case(direction, f) for f in forces]
    out += [
        Case("mass -20%", {"mass_scale": 0.8}, "mass"),
        Case("mass +20%", {"mass_scale": 1.2}, "mass"),
        Case("noise", {"state_noise": list(SENSOR_NOISE)}, "noise"),
        Case("noise + filter", {"state_noise": list(SENSOR_NOISE), **NOISE_REMEDY}, "noise"),
        Case("delay 1", {"actuator_delay_ticks": 1}, "delay"),
        Case("delay 2", {"actuator_delay_ticks": 2}, "delay"),
        Case(f"friction {JOINT_FRICTION:g} N·m", {"joint_friction": JOINT_FRICTION}, "friction"),
        Case("outage 400 ms", {"solver_outage": list(OUTAGE)}, "outage"),
        Case("impossible CoM", {}, "com", taskset_variant="impossible_com"),
    ]
    return out


def impossible_com_taskset(taskset: str | Path, out_dir: str | Path) -> Path:
    """A copy of a task set whose CoM tasks aim :data:`IMPOSSIBLE_COM_Y` m to the left.

    Every ``<task>`` of type CoM (or OCRA's ``CoMTaskManager``) gets
    ``<desired relative="true" y="..."/>`` instead of its own ``<desired>``.

    Raises:
        InvalidInputError: when the task set has no CoM task.
    """
    from lxml import etree

    data = Path(taskset).read_bytes()
    try:
        root = etree.fromstring(data)
    except etree.XMLSyntaxError:
        # OCRA's files may list several <task> elements without a root.
        text = data.decode("utf-8", errors="replace")
        if text.lstrip().startswith("<?xml"):
            text = text[text.index("?>") + 2 :]
        root = etree.fromstring(f"<taskSet>{text}</taskSet>")
    found = 0
    for task in root.iter("task"):
        if task.get("type", "").lower() not in ("com", "comtaskmanager"):
            continue
        for desired in task.findall("desired"):
            task.remove(desired)
        etree.SubElement(task, "desired", relative="true", y=repr(IMPOSSIBLE_COM_Y))
        found += 1
    if not found:
        raise InvalidInputError(f"{taskset}: no CoM task for the impossible-CoM case")
    path = Path(out_dir) / f"{Path(taskset).stem}_impossible_com.xml"
    path.write_bytes(etree.tostring(root, xml_declaration=True, encoding="utf-8"))
    return path


def summarize(report) -> dict:
    """The figures of one run that the table shows (see :class:`~ocra_drake.sim.SimReport`)."""
    return {
        "fell": report.fell,
        "ok": report.ok,
        "completed": report.completed,
        "qp_failures": report.qp_failures_unplanned,
        "qp_failures_total": report.qp_failures,
        "qp_timeouts": report.timeouts,
        "fall_reason": report.fall_reason,
        "fallback_ticks": report.fallback_ticks,
        "max_torque_ratio": report.max_torque_ratio,
        "nan_ticks": report.nan_ticks,
        "tick_p999_ms": report.tick_p999_ms,
        "max_solve_ms": report.max_solve_ms,
        "com_offset_xy_max_m": report.com_offset_xy_max_m,
        "com_offset_xy_final_m": report.com_offset_xy_final_m,
        "com_sag_m": report.com_sag_m,
        "torque_change_rms_nm": report.torque_change_rms_nm,
        "max_foot_slip_m": report.max_foot_slip_m,
        "solver_results": dict(report.solver_results),
        "problems": list(report.problems),
        "error": report.error,
    }


def run_case(
    case: Case,
    taskset: str | Path,
    *,
    duration: float,
    solver_time_limit: float = 0.0,
    work_dir=None,
):
    """Runs one case; returns its :class:`~ocra_drake.sim.SimReport`.

    ``solver_time_limit``: 0 for none (iteration limits only), else this wall-clock
    budget per solve, s (see :class:`~ocra_drake.sim.SimScenario`).
    """
    from ocra_drake.sim import SimScenario, run_simulation

    path = Path(taskset)
    with tempfile.TemporaryDirectory() as tmp:
        if case.taskset_variant == "impossible_com":
            path = impossible_com_taskset(path, work_dir or tmp)
        scenario = SimScenario(
            taskset=[str(path)],
            duration=duration,
            settle_time=min(duration, 2.0),
            solver_time_limit=solver_time_limit,
            **case.fields,
        )
        return run_simulation(scenario, progress=False)


def run_case_job(job) -> dict:
    """Runs one case in a worker: ``job`` is (case, taskset, duration, solver_time_limit).

    Returns:
        The case's row: :func:`summarize`, its ``group`` and its whole ``report``.
    """
    case, taskset, duration, solver_time_limit = job
    report = run_case(case, taskset, duration=duration, solver_time_limit=solver_time_limit)
    row = summarize(report)
    row["group"] = case.group
    row["report"] = json.loads(report.to_json())
    return row


def run_suite(
    taskset: str | Path,
    *,
    short: bool = False,
    names: list[str] | None = None,
    duration: float | None = None,
    solver_time_limit: float = 0.0,
    log=None,
    executor: Executor | None = None,
) -> dict:
    """Runs the suite (or the cases named) and returns every figure (the ``--json`` content).

    The cases are independent runs: they execute through ``executor``
    (:mod:`ocra_drake.executors`), and the results are the same whichever
    executes them; the table keeps the cases' order.

    Args:
        taskset: The task-set file.
        short: The reduced push grid and :data:`SHORT_DURATION`.
        names: Only these cases (names as in the table), or None for all.
        duration: Simulated time of each case, s; None for the default.
        solver_time_limit: 0 for no wall-clock budget (the default: results
            independent of the machine's load), else this budget per solve, s
            (a real-time controller's).
        log: Called with a line after each case (progress, in the order
            they finish), or None.
        executor: Where the cases run; None for the local process pool, one
            worker per core (:func:`~ocra_drake.executors.make_executor`).

    Raises:
        InvalidInputError: for an unknown case name.
        OcraDrakeError: naming the first case that raised (e.g. a bad task
            set); the cases not started are cancelled.
    """
    duration = duration or (SHORT_DURATION if short else DURATION)
    selected = cases(short=short)
    if names is not None:
        known = {c.name: c for c in selected}
        # Push cases outside the grid are allowed by name: "push +y 140 N".
        chosen = []
        for name in names:
            if name in known:
                chosen.append(known[name])
                continue
            parts = name.split()
            if len(parts) == 4 and parts[0] == "push" and parts[1] in PUSH_DIRECTIONS:
                try:
                    chosen.append(push_case(parts[1], float(parts[2])))
                    continue
                except ValueError:
                    pass
            raise InvalidInputError(
                f"unknown case {name!r}; cases: {', '.join(known)} (or 'push DIR FORCE N')"
            )
        selected = chosen
    jobs = [(case, str(taskset), duration, solver_time_limit) for case in selected]
    rows: list = [None] * len(jobs)
    own = executor is None
    executor = make_executor() if own else executor
    try:
        for i, outcome in executor.run(run_case_job, jobs):
            case = selected[i]
            if not outcome.ok:
                raise OcraDrakeError(f"case {case.name!r}: {outcome.error}")
            rows[i] = outcome.value
            if log is not None:
                verdict = "fell" if rows[i]["fell"] else "OK" if rows[i]["ok"] else "stood"
                log(f"{case.name}: {verdict}")
    finally:
        if own:
            executor.close()
    results = {case.name: row for case, row in zip(selected, rows, strict=True)}
    scan = {}
    for direction, (_, meaning) in PUSH_DIRECTIONS.items():
        rows = {
            float(n.split()[2]): r
            for n, r in results.items()
            if r["group"] == "push" and n.split()[1] == direction
        }
        if not rows:
            continue
        survived = [f for f, r in sorted(rows.items()) if not r["fell"] and r["completed"]]
        ok = [f for f, r in sorted(rows.items()) if r["ok"]]
        scan[direction] = {
            "meaning": meaning,
            "forces_n": sorted(rows),
            "survived_n": survived,
            "ok_n": ok,
            "largest_survived_n": max(survived) if survived else None,
            "largest_ok_n": max(ok) if ok else None,
        }
    return {
        "taskset": str(taskset),
        "short": short,
        "duration_s": duration,
        "solver_time_limit_s": solver_time_limit,
        "push": {"start_s": PUSH_START, "duration_s": PUSH_DURATION},
        "push_scan": scan,
        "cases": results,
    }


def format_table(results: dict) -> str:
    """The table printed by the command."""
    header = (
        f"{'case':<22} {'fell':>4} {'verdict':>7} {'QPfail(t/o)':>11} {'fallbk':>6} "
        f"{'|τ|/lim':>7} {'NaN':>4} {'p99.9ms':>8} {'solvems':>8} {'CoMxy mm':>8} "
        f"{'sag mm':>6} {'Δτ N·m':>7}"
    )
    lines = [f"ocra_drake.robustness  {results['taskset']}", header, "-" * len(header)]
    for name, r in results["cases"].items():
        mass = r["group"] == "mass"
        lines.append(
            f"{name:<22} {'yes' if r['fell'] else 'no':>4} {'OK' if r['ok'] else 'WRONG':>7} "
            f"{format(r['qp_failures']) + '(' + format(r['qp_timeouts']) + ')':>11} "
            f"{r['fallback_ticks']:>6} {r['max_torque_ratio']:>7.3f} "
            f"{r['nan_ticks']:>4} {r['tick_p999_ms']:>8.2f} {r['max_solve_ms']:>8.2f} "
            f"{(format(r['com_offset_xy_max_m'] * 1e3, '.1f') if mass else '-'):>8} "
            f"{(format(r['com_sag_m'] * 1e3, '.1f') if mass else '-'):>6} "
            f"{r['torque_change_rms_nm']:>7.3g}"
        )
    for direction, s in results["push_scan"].items():
        lines.append(
            f"push {direction} ({s['meaning']}): largest survived "
            f"{_n(s['largest_survived_n'])}, largest OK {_n(s['largest_ok_n'])} "
            f"(scanned {', '.join(format(f, 'g') for f in s['forces_n'])} N)"
        )
    lines.append("falls and problems (the broken rules of each case's verdict):")
    for name, r in results["cases"].items():
        notes = [f"fell: {r['fall_reason']}"] if r["fell"] else []
        notes += r["problems"] + ([r["error"]] if r["error"] else [])
        for note in notes:
            lines.append(f"  {name}: {note}")
    return "\n".join(lines)


def _n(force) -> str:
    return "none" if force is None else f"{force:g} N"


def main(argv=None) -> int:
    """Runs the command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.robustness",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("taskset", help="task-set XML file")
    parser.add_argument("--json", metavar="FILE", help="write every figure as JSON")
    parser.add_argument("--short", action="store_true", help="the reduced grid (for the tests)")
    parser.add_argument(
        "--cases", metavar="NAME,...", help="only these cases (names as in the table)"
    )
    parser.add_argument("--duration", type=float, help="simulated time of each case, s")
    parser.add_argument(
        "--solver-time-limit",
        type=float,
        default=0.0,
        metavar="S",
        help="a wall-clock budget per solve, s (default 0: none, iteration limits only)",
    )
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    try:
        executor = executor_from_args(args)
        args.taskset = str(resolve_taskset_path(args.taskset))
        if args.json is not None:
            check_output_path("--json", args.json)
        if args.duration is not None and not args.duration > 0:
            raise InvalidInputError(f"--duration {args.duration!r}: expected > 0 s")
        names = [n.strip() for n in args.cases.split(",")] if args.cases else None
        with executor:
            results = run_suite(
                args.taskset,
                short=args.short,
                names=names,
                duration=args.duration,
                solver_time_limit=args.solver_time_limit,
                log=lambda line: print(line, file=sys.stderr, flush=True),
                executor=executor,
            )
    except (OcraDrakeError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
    return 1 if any(r["error"] for r in results["cases"].values()) else 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "Case",
    "cases",
    "format_table",
    "impossible_com_taskset",
    "main",
    "run_case",
    "run_case_job",
    "run_suite",
    "summarize",
]

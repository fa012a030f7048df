"""Simulate iCub standing on flat ground under a task set, and report how it went.

Usage::

    python -m ocra_drake.sim TASKSET.xml [options]
    python -m ocra_drake.sim diagrams/standing.yaml      # a scenario file

A discrete (1 ms) plant of iCub (or of ``--robot``) with ground contact, the
controller on a control plant of its own at ``--rate`` Hz; a summary table at
the end, ``--json`` for every figure (:class:`~ocra_drake.sim.report.SimReport`).
Exit status 0 when the run completed, the robot did not fall and no rule of the
verdict broke, 1 otherwise, 2 on bad input. See docs/commands.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ocra_drake.cli import check_output_path
from ocra_drake.constraints.friction_cone import FRICTION_CONES
from ocra_drake.controllers.formulations import DEFAULT_FORMULATION, FORMULATIONS
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.registry import strategy_names
from ocra_drake.sim.plot import plot_series
from ocra_drake.sim.report import format_summary
from ocra_drake.sim.run import run_simulation
from ocra_drake.sim.scenario import Push, SimScenario, load_scenario
from ocra_drake.taskset.shipped import resolve_taskset_path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.sim",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "file", nargs="+", help="task-set XML file(s), or one scenario YAML file (diagrams/)"
    )
    parser.add_argument(
        "--duration", type=float, help="simulated time, s, in (0, 86400] (default 5)"
    )
    parser.add_argument(
        "--rate",
        type=float,
        help="control rate, Hz, in [10, 10000] and at most the plant's step rate (default 1000)",
    )
    parser.add_argument(
        "--solver",
        choices=SOLVERS,
        help="QP solver (default: osqp for wocra, daqp for hocra and ghc)",
    )
    parser.add_argument(
        "--controller",
        choices=strategy_names(),
        help="how the tasks are combined: wocra (weighted), hocra (strict hierarchy by "
        "hierarchyLevel) or ghc (generalized hierarchy); default: the task set's "
        "<controller strategy=...>, else wocra",
    )
    parser.add_argument(
        "--robot",
        metavar="FILE",
        help="a URDF or SDF robot instead of iCub (its task set names its frames and joints)",
    )
    parser.add_argument(
        "--fixed-base", action="store_true", help="weld the --robot's root body to the world"
    )
    parser.add_argument(
        "--torque-limit-scale",
        type=float,
        help="fraction of the effort limits the controller may use (default 1)",
    )
    parser.add_argument(
        "--friction-cone", choices=FRICTION_CONES, help="friction cone of every contact"
    )
    parser.add_argument(
        "--formulation",
        choices=FORMULATIONS,
        help=f"the QP's variables (default {DEFAULT_FORMULATION})",
    )
    parser.add_argument(
        "--push",
        nargs=5,
        type=float,
        action="append",
        metavar=("FX", "FY", "FZ", "START", "DURATION"),
        help="push the floating base with a force (N, world axes) from START for DURATION s",
    )
    parser.add_argument(
        "--no-joint-limit-constraints",
        action="store_true",
        help="leave out the controller's joint position and velocity limit constraints",
    )
    parser.add_argument(
        "--no-plant-joint-limits",
        action="store_true",
        help="remove the simulated plant's own joint limits (they would hide the controller's)",
    )
    parser.add_argument(
        "--solver-outage",
        nargs=2,
        type=float,
        metavar=("START", "DURATION"),
        help="a deliberate solver outage: the fallback runs instead of the QP (s)",
    )
    parser.add_argument(
        "--mass-scale",
        type=float,
        metavar="S",
        help="the simulated robot's masses and inertias times S (the controller's nominal)",
    )
    parser.add_argument(
        "--state-noise",
        nargs=3,
        type=float,
        metavar=("SIGMA_Q", "SIGMA_V", "SEED"),
        help="Gaussian noise on the measured joint state (rad, rad/s, integer seed)",
    )
    parser.add_argument(
        "--actuator-delay",
        type=int,
        metavar="TICKS",
        help="the torques reach the plant 0, 1 or 2 control periods late (unknown to the "
        "controller unless --command-delay says it)",
    )
    parser.add_argument(
        "--command-delay",
        type=int,
        metavar="PERIODS",
        help="the controller's model of the loop's command delay (default 0, right for this "
        "plant; an actuator delay of N ticks makes it N + 1): the joint limits predict the "
        "state the commands in flight lead to",
    )
    parser.add_argument(
        "--joint-friction",
        type=float,
        metavar="NM",
        help="Coulomb friction on every joint, unknown to the controller (N·m)",
    )
    parser.add_argument(
        "--velocity-filter",
        type=float,
        metavar="HZ",
        help="low-pass the measured velocities at HZ before the controller",
    )
    parser.add_argument(
        "--position-filter",
        type=float,
        metavar="HZ",
        help="low-pass the measured joint angles too (needs --velocity-filter)",
    )
    parser.add_argument(
        "--solver-time-limit",
        type=float,
        metavar="S",
        help="a wall-clock budget per solve, s, as in a real-time deployment (default: none, "
        "solvers stop on iteration limits, so the outcome does not depend on the machine's "
        "load); time-outs are counted",
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="live view in Meshcat, kept open after the run until Ctrl+C",
    )
    parser.add_argument("--html", metavar="FILE", help="write a self-contained replay (HTML)")
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON")
    parser.add_argument(
        "--plot", metavar="FILE", help="write a PNG of task errors, torque ratio, base height"
    )
    parser.add_argument(
        "--realtime",
        type=float,
        default=0.0,
        metavar="RATE",
        help="target real-time rate (default 0: as fast as possible)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def scenario_from_args(args) -> SimScenario:
    """The scenario the command line describes (a scenario file, then the options)."""
    scenarios = [f for f in args.file if f.endswith((".yaml", ".yml"))]
    if scenarios and len(args.file) > 1:
        raise InvalidInputError(
            f"give either one scenario file or task-set files, not both: {args.file}"
        )
    scenario = load_scenario(scenarios[0]) if scenarios else SimScenario(taskset=list(args.file))
    for option, field_name in (
        ("duration", "duration"),
        ("rate", "control_rate_hz"),
        ("solver", "solver"),
        ("controller", "controller"),
        ("robot", "robot"),
        ("torque_limit_scale", "torque_limit_scale"),
        ("friction_cone", "friction_cone"),
        ("formulation", "formulation"),
        ("mass_scale", "mass_scale"),
        ("actuator_delay", "actuator_delay_ticks"),
        ("command_delay", "command_delay_periods"),
        ("joint_friction", "joint_friction"),
        ("velocity_filter", "velocity_filter_hz"),
        ("position_filter", "position_filter_hz"),
        ("solver_time_limit", "solver_time_limit"),
    ):
        value = getattr(args, option)
        if value is not None:
            setattr(scenario, field_name, value)
    if args.fixed_base:
        scenario.fixed_base = True
    if args.no_joint_limit_constraints:
        scenario.joint_limit_constraints = False
    if args.no_plant_joint_limits:
        scenario.plant_joint_limits = False
    if args.solver_outage:
        scenario.solver_outage = list(args.solver_outage)
    if args.state_noise:
        scenario.state_noise = list(args.state_noise)
    for fx, fy, fz, start, duration in args.push or ():
        scenario.pushes.append(Push(force=[fx, fy, fz], start=start, duration=duration))
    scenario.taskset = [str(resolve_taskset_path(f)) for f in scenario.taskset]
    if scenario.robot and not Path(scenario.robot).is_file():
        raise FileNotFoundError(f"robot file not found: {scenario.robot}")
    return scenario


def main(argv=None) -> int:
    """Runs the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        scenario = scenario_from_args(args)
        for option, out, suffix in (
            ("--json", args.json, None),
            ("--html", args.html, None),
            ("--plot", args.plot, ".png"),
        ):
            if out is not None:
                check_output_path(option, out, suffix=suffix)
        meshcat = None
        if args.meshcat or args.html:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
        report = run_simulation(
            scenario,
            meshcat=meshcat,
            progress=not args.no_progress,
            realtime_rate=args.realtime,
            warn=lambda message: print(message, file=sys.stderr),
        )
    except (OcraDrakeError, ValueError, OSError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_summary(report))
    try:
        if args.json:
            Path(args.json).write_text(report.to_json() + "\n")
        if args.html and meshcat is not None:
            Path(args.html).write_text(meshcat.StaticHtml())
            print(f"  replay            {args.html}")
        if args.plot and report.series is not None:
            plot_series(
                report.series,
                args.plot,
                title=" ".join(Path(f).name for f in report.taskset),
                floating_base=report.floating_base,
            )
            print(f"  plot              {args.plot}")
    except OSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.meshcat and meshcat is not None:
        print(f"  meshcat           {meshcat.web_url()} (open until Ctrl+C)", flush=True)
        wait_for_user()
    return 0 if report.ok else 1


def wait_for_user() -> None:
    """Keeps the process, and so its Meshcat server, alive until Ctrl+C (``--meshcat``:
    the live view and its replay stay open after the run)."""
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass

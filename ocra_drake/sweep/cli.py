"""Run a study of many simulations of one scenario: a grid or random sample of its parameters.

Usage::

    python -m ocra_drake.sweep SWEEP.yaml [--out DIR] [--workers N] [--ray [ADDRESS]]
        [--duration S] [--figure NAME] [--x PARAMETER] [--retry-failed] [--fail-on-error]
        [--dry-run] [--no-progress]

SWEEP.yaml is a scenario file with a ``sweep:`` section naming the parameters to
vary; each run's report goes to the study folder, one row per run to
``table.csv``. Exit status 0 when the study went through, 1 with
``--fail-on-error`` when a run raised, 2 on bad input, 130 when interrupted.
See docs/studies.md and docs/commands.md ("ocra_drake.sweep").
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.executors import add_executor_arguments, executor_from_args
from ocra_drake.sweep.spec import PlotSpec
from ocra_drake.sweep.study import load_study, run_study, summary
from ocra_drake.sweep.table import check_figure


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("sweep", help="a scenario YAML file with a sweep: section")
    parser.add_argument("--out", metavar="DIR", help="the study folder (default: SWEEP.sweep)")
    add_executor_arguments(parser)
    parser.add_argument(
        "--duration", type=float, metavar="S", help="simulated time of every run, s"
    )
    parser.add_argument(
        "--figure", metavar="NAME", help="plot this figure (e.g. tasks.ComTask.rms_error)"
    )
    parser.add_argument("--x", metavar="PARAMETER", help="the plot's x axis (a parameter)")
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs that raised before"
    )
    parser.add_argument(
        "--fail-on-error",
        action="store_true",
        help="exit 1 when a run raised, stopped on an error or was lost",
    )
    parser.add_argument("--dry-run", action="store_true", help="list the runs, run none")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv=None) -> int:
    """Runs the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.duration is not None and not args.duration > 0:
            raise InvalidInputError(f"--duration {args.duration!r}: expected > 0 s")
        study = load_study(args.sweep, duration=args.duration)
        if args.figure or args.x:
            plot = study.spec.plot
            figure = args.figure or (plot.figure if plot else None)
            if figure is None:
                raise InvalidInputError("--x: give the figure to plot too (--figure NAME)")
            check_figure(figure, study.task_names)
            x = args.x or (plot.x if plot else "")
            if x and x not in study.spec.parameters:
                raise InvalidInputError(
                    f"--x {x!r}: not a parameter of the sweep; parameters: "
                    f"{', '.join(study.spec.parameters)}"
                )
            study = dataclasses.replace(
                study, spec=dataclasses.replace(study.spec, plot=PlotSpec(figure, x))
            )
        out = Path(args.out) if args.out else Path(Path(args.sweep).stem + ".sweep")
        if out.exists() and not out.is_dir():
            raise InvalidInputError(f"--out {out}: is a file, expected a folder")
        if args.dry_run:
            for run in study.runs:
                print(run.key, " ".join(f"{k}={v!r}" for k, v in run.params.items()))
            print(f"{len(study.runs)} runs (study folder {out})")
            return 0
        executor = executor_from_args(args)
    except (OcraDrakeError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{len(study.runs)} runs on {executor.description}", file=sys.stderr)
    try:
        with executor:
            result = run_study(
                study,
                out,
                executor=executor,
                progress=not args.no_progress,
                retry_failed=args.retry_failed,
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the results so far are in {out}; the same command resumes the study",
            file=sys.stderr,
        )
        return 130
    except (OcraDrakeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(summary(study, result))
    return 1 if args.fail_on_error and result.errors else 0

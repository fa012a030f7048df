"""Studies of many simulations of one scenario: ``python -m ocra_drake.sweep`` and its library.

One module per concern:

- :mod:`~ocra_drake.sweep.spec`: the ``sweep:`` section of a scenario file
  (a grid, random draws, the table's figures, the plot);
- :mod:`~ocra_drake.sweep.params`: the parameter paths (scenario fields,
  task-set entries) and how a run's values are written in;
- :mod:`~ocra_drake.sweep.study`: the runs, their keys and folder,
  :func:`run_study` (resumable) and the table;
- :mod:`~ocra_drake.sweep.table`: the figures and the CSV;
- :mod:`~ocra_drake.sweep.plot`: the figure against a parameter;
- :mod:`~ocra_drake.sweep.cli`: the command line, a thin :func:`main`.

The runs execute through :mod:`ocra_drake.executors` (in process, a local
process pool, or Ray).
"""

from ocra_drake.sweep.cli import main
from ocra_drake.sweep.params import Parameter, apply_taskset, parse_parameter
from ocra_drake.sweep.spec import Distribution, PlotSpec, SweepSpec, parse_sweep
from ocra_drake.sweep.study import (
    Run,
    RunJob,
    Study,
    StudyResult,
    collect_rows,
    execute_run,
    load_study,
    plan_study,
    run_study,
    summary,
)
from ocra_drake.sweep.table import DEFAULT_FIGURES, WALL_CLOCK_FIGURES, figure_value

__all__ = [
    "DEFAULT_FIGURES",
    "WALL_CLOCK_FIGURES",
    "Distribution",
    "Parameter",
    "PlotSpec",
    "Run",
    "RunJob",
    "Study",
    "StudyResult",
    "SweepSpec",
    "apply_taskset",
    "collect_rows",
    "execute_run",
    "figure_value",
    "load_study",
    "main",
    "parse_parameter",
    "parse_sweep",
    "plan_study",
    "run_study",
    "summary",
]

"""Simulation of iCub under a task set: ``python -m ocra_drake.sim`` and its library.

One module per concern:

- :mod:`~ocra_drake.sim.scenario`: :class:`SimScenario`, what one run is (the
  schema of ``diagrams/*.yaml``), and :func:`load_scenario`;
- :mod:`~ocra_drake.sim.run`: :func:`build_simulation` and
  :func:`run_simulation`, the library function behind the command;
- :mod:`~ocra_drake.sim.monitor`: :class:`RunMonitor`, what is measured during
  the run (falls, slip, limits, centre of pressure, task errors; every 5 ms);
- :mod:`~ocra_drake.sim.report`: :class:`SimReport` (the JSON, and the
  verdict's rules: :func:`judge`) and the summary;
- :mod:`~ocra_drake.sim.disturbances`: pushes, solver outages, joint
  friction, sensor noise (the systems behind :class:`SimScenario`'s fields);
- :mod:`~ocra_drake.sim.plot`: the ``--plot`` figure;
- :mod:`~ocra_drake.sim.cli`: the command line, a thin :func:`main`.
"""

from ocra_drake.sim.cli import main
from ocra_drake.sim.monitor import CONTACT_SETTLE_TIME, FALL_HEIGHT_FRACTION, RunMonitor
from ocra_drake.sim.plot import plot_series
from ocra_drake.sim.report import SimReport, SimSeries, TaskReport, format_summary, judge
from ocra_drake.sim.run import build_simulation, floating_contact_warnings, run_simulation
from ocra_drake.sim.scenario import Push, SimScenario, load_scenario, scenario_from_dict

__all__ = [
    "CONTACT_SETTLE_TIME",
    "FALL_HEIGHT_FRACTION",
    "Push",
    "RunMonitor",
    "SimReport",
    "SimScenario",
    "SimSeries",
    "TaskReport",
    "build_simulation",
    "floating_contact_warnings",
    "format_summary",
    "judge",
    "load_scenario",
    "main",
    "plot_series",
    "run_simulation",
    "scenario_from_dict",
]

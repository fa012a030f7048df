"""iCub takes steps: a stepping client drives the CoM task, the feet's pose tasks
and the soles' contacts of a weighted whole-body controller.

The scenario is ``diagrams/stepping.yaml`` (task set ``tasksets/stepping.xml``):
the client (:class:`~ocra_drake.clients.stepping.SteppingClient`) shifts the CoM
over one sole, switches the other sole's contact off and its pose task on,
swings it 5 cm forward and 3 cm up, brings it down to 2 mm above the ground and
on down at 5 mm/s, and switches the contact back on when the simulated foot's
measured normal force says it has touched down; then the other foot. The run's
report lists the contact switches and where each foot started and ended.

Run: python examples/stepping.py [--steps 4] [--duration 15]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ocra_drake.sim import load_scenario, run_simulation

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "stepping.yaml"


def run(steps: int = 4, duration: float | None = None):
    """Simulates the steps and returns the run's :class:`~ocra_drake.sim.SimReport`.

    Args:
        steps: Number of steps (each foot in turn).
        duration: Simulated time, s (None: the scenario's, enough for 4 steps).
    """
    scenario = load_scenario(SCENARIO)
    scenario.stepping.steps = steps
    if duration is not None:
        scenario.duration = duration
        scenario.settle_time = min(scenario.settle_time, duration)
    return run_simulation(scenario, progress=False)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=4, help="number of steps")
    parser.add_argument("--duration", type=float, default=None, help="simulated time, s")
    args = parser.parse_args(argv)
    report = run(args.steps, args.duration)
    for event in report.contact_events:
        print(
            f"t={event['time_s']:6.3f} s  {event['contact']:<10} {'on' if event['on'] else 'off'}"
        )
    for frame, foot in report.feet.items():
        advance = foot["end"][0] - foot["start"][0]
        print(
            f"{frame}: {advance * 100:.1f} cm forward, largest slip as a support "
            f"{foot['supported_slip_m'] * 1e3:.2f} mm"
        )
    print(f"fell: {report.fell}, failed QPs: {report.qp_failures}, verdict ok: {report.ok}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

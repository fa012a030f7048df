"""Sway iCub's CoM sideways with a trajectory source wired to the CoM task.

A client, in OCRA's words, is a system that feeds a task's reference input
port. Here it is Drake's TrajectorySource playing a cubic spline through
p_WCom(t) = p_WCom(0) + [0, A sin(2π t / T), 0], with its first two
derivatives, into the controller's ``reference_ComTask`` port.

Run: python examples/com_sway.py [--duration 4] [--amplitude 0.015]
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset


def sway(p0: np.ndarray, amplitude: float, period: float, duration: float):
    """[p; ṗ; p̈] of the sway as a trajectory (cubic spline, 100 knots per period)."""
    t = np.linspace(0.0, duration, int(100 * duration / period) + 1)
    w = 2 * np.pi / period
    p = np.tile(p0[:, None], (1, t.size))
    p[1] += amplitude * np.sin(w * t)
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        t,
        p,
        np.array([0, amplitude * w, 0]),
        np.array([0, amplitude * w * np.cos(w * duration), 0]),
    )
    return spline


def run(duration: float = 4.0, amplitude: float = 0.015, period: float = 2.0) -> float:
    """Runs the sway and returns the RMS CoM tracking error, m."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=1e-3)
    control_plant = make_icub_control_plant()
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=control_plant, taskset=read_taskset(TASKSETS_DIR / "standing.xml")
        )
    )
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))

    q0 = icub_standing_positions(control_plant)
    probe = control_plant.CreateDefaultContext()
    control_plant.SetPositions(probe, q0)
    spline = sway(control_plant.CalcCenterOfMassPositionInWorld(probe), amplitude, period, duration)
    # The reference port takes [p; ṗ; p̈]: TrajectorySource outputs exactly
    # that with output_derivative_order=2.
    source = builder.AddSystem(TrajectorySource(spline, output_derivative_order=2))
    builder.Connect(source.get_output_port(), wbc.GetInputPort("reference_ComTask"))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(diagram.GetMutableSubsystemContext(plant, context), instance, q0)
    com = wbc.tasks["ComTask"]
    errors = []

    def monitor(root):
        task_context = diagram.GetSubsystemContext(wbc, root)
        task_context = wbc.GetSubsystemContext(com, task_context)
        errors.append(np.linalg.norm(com.calc_task_error(task_context)))

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    return float(np.sqrt(np.mean(np.square(errors))))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=4.0, help="s")
    parser.add_argument("--amplitude", type=float, default=0.015, help="m")
    parser.add_argument("--period", type=float, default=2.0, help="s")
    args = parser.parse_args(argv)
    rms = run(args.duration, args.amplitude, args.period)
    print(
        f"CoM sway ±{args.amplitude * 100:.1f} cm, period {args.period:g} s: "
        f"RMS tracking error {rms * 1000:.2f} mm over {args.duration:g} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

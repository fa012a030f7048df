"""iCub's left hand tracks a minimum-jerk trajectory through three waypoints.

A :class:`~ocra_drake.trajectories.MinimumJerkTrajectory` (a client in
OCRA's words) feeds the controller's ``reference_LeftHandReach`` port of
the ``shift_and_reach`` task set: a Cartesian task on the point 5 cm along
``l_hand``'s x axis, whose reference is that point's world position and
velocity and acceleration. The waypoints are the point's position at the
standing posture, then two offsets of a few cm (forward and up, then in and
up), each reached at rest after ``segment_duration``; the trajectory then
holds the last one (termination ``stop``). The tracking error is read from
the controller's ``error_LeftHandReach`` output port.

Run: python examples/hand_waypoints.py [--duration 3.5] [--segment-duration 1.5]
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset
from ocra_drake.trajectories import MinimumJerkTrajectory

#: The controlled point in the l_hand frame (the task's offset), m.
P_HAND_POINT = np.array([0.05, 0.0, 0.0])
#: Waypoint offsets from the start position (world axes), m.
OFFSETS = (np.array([0.04, 0.0, 0.03]), np.array([0.03, -0.03, 0.05]))


def hand_waypoints(control_plant, q0: np.ndarray) -> list[np.ndarray]:
    """The three waypoints: the hand point at q0, then the start plus each offset, m."""
    context = control_plant.CreateDefaultContext()
    control_plant.SetPositions(context, q0)
    frame = control_plant.GetFrameByName("l_hand")
    p0 = frame.CalcPoseInWorld(context).multiply(P_HAND_POINT)
    return [p0, *(p0 + offset for offset in OFFSETS)]


def run(duration: float = 3.5, segment_duration: float = 1.5) -> float:
    """Simulates the reach and returns the RMS hand tracking error over ``duration``, m."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=1e-3)
    control_plant = make_icub_control_plant()
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=control_plant, taskset=read_taskset(TASKSETS_DIR / "shift_and_reach.xml")
        )
    )
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))

    q0 = icub_standing_positions(control_plant)
    trajectory = builder.AddSystem(
        MinimumJerkTrajectory(
            waypoints=hand_waypoints(control_plant, q0), durations=segment_duration
        )
    )
    builder.Connect(trajectory.reference_output, wbc.GetInputPort("reference_LeftHandReach"))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(diagram.GetMutableSubsystemContext(plant, context), instance, q0)
    error_port = wbc.GetOutputPort("error_LeftHandReach")
    errors = []

    def monitor(root):
        errors.append(np.linalg.norm(error_port.Eval(diagram.GetSubsystemContext(wbc, root))))

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    return float(np.sqrt(np.mean(np.square(errors))))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=3.5, help="simulated time, s")
    parser.add_argument(
        "--segment-duration", type=float, default=1.5, help="time per waypoint segment, s"
    )
    args = parser.parse_args(argv)
    rms = run(args.duration, args.segment_duration)
    print(
        f"Left hand through 3 waypoints (minimum jerk, {args.segment_duration:g} s per segment): "
        f"RMS tracking error {rms * 1000:.2f} mm over {args.duration:g} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

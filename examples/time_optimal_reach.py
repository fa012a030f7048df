"""iCub reaches with its left hand along a time-optimal trajectory under velocity and
acceleration limits.

A :class:`~ocra_drake.trajectories.TimeOptimalTrajectory` (Drake's TOPPRA)
feeds the controller's ``reference_LeftHandTrajectory`` port of the
``hand_trajectory`` task set (a Cartesian task on the point 5 cm along
``l_hand``'s x axis; the task set's own minimum-jerk ``<trajectory>`` is not
built here: this program drives the port itself). The trajectory starts
from the hand point's position at the start of the run
(``start_from_input=True``: a :class:`~ocra_drake.taskset.TaskStartValue`
of the task computes it from the state the controller reads) and goes,
along straight segments that stop at each waypoint, to an offset of
``REACH`` (forward and up) and back halfway, as fast as the per-axis limits
``max_velocity`` (m/s) and ``max_acceleration`` (m/s²) allow: on each
segment the tightest axis follows a bang-coast-bang profile at its limits.

It prints the tracking error (RMS and largest ‖ε‖ of the task, from the
controller's ``error_LeftHandTrajectory`` output) and the largest reference
velocity and acceleration per axis as fractions of the limits (≤ 1: the
reference respects them; TOPPRA's switching times make the tightest axis
reach 1).

Run: python examples/time_optimal_reach.py [--max-velocity 0.1] [--max-acceleration 0.5]
"""

from __future__ import annotations

import argparse
from typing import NamedTuple

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, TaskStartValue, read_taskset, robot_names
from ocra_drake.trajectories import TimeOptimalTrajectory

TASKSET = TASKSETS_DIR / "hand_trajectory.xml"
TASK = "LeftHandTrajectory"
#: Waypoint offsets from the start position (world axes), m: out, then halfway back.
REACH = np.array([0.06, 0.0, 0.04])
WAYPOINTS = (REACH, 0.5 * REACH)


class ReachResult(NamedTuple):
    """What the reach measured.

    Attributes:
        rms_error: RMS of ‖ε‖ over the run, m.
        max_error: Largest ‖ε‖, m.
        duration: The trajectory's duration, s.
        velocity_ratio: Largest |reference velocity| / limit, per axis.
        acceleration_ratio: Largest |reference acceleration| / limit, per axis.
    """

    rms_error: float
    max_error: float
    duration: float
    velocity_ratio: np.ndarray
    acceleration_ratio: np.ndarray


def run(
    max_velocity: float = 0.1, max_acceleration: float = 0.5, settle: float = 0.3
) -> ReachResult:
    """Simulates the reach until ``settle`` s after the trajectory's end.

    Args:
        max_velocity: Per-axis speed limit of the reference, m/s.
        max_acceleration: Per-axis acceleration limit of the reference, m/s².
        settle: Simulated time after the trajectory's end, s.
    """
    control_plant = make_icub_control_plant()
    frames, joints = robot_names(control_plant)
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=1e-3)
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=control_plant, taskset=read_taskset(TASKSET, frames=frames, joints=joints)
        )
    )
    plant, instance = sim.plant, sim.model_instance
    state = plant.get_state_output_port(instance)
    builder.Connect(state, wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))

    trajectory = builder.AddSystem(
        TimeOptimalTrajectory(
            waypoints=list(WAYPOINTS),
            relative=True,
            start_from_input=True,
            max_velocity=max_velocity,
            max_acceleration=max_acceleration,
        )
    )
    start = builder.AddSystem(TaskStartValue(wbc.tasks[TASK]))
    builder.Connect(state, start.state_input)
    builder.Connect(start.value_output, trajectory.start_input)
    builder.Connect(trajectory.reference_output, wbc.GetInputPort(f"reference_{TASK}"))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    simulator.Initialize()  # the trajectory is planned from the hand's start position
    end = trajectory.end_time(trajectory.GetMyContextFromRoot(root))
    error_port = wbc.GetOutputPort(f"error_{TASK}")
    errors, references = [], []

    def monitor(context):
        errors.append(np.linalg.norm(error_port.Eval(wbc.GetMyContextFromRoot(context))))
        references.append(
            trajectory.reference_output.Eval(trajectory.GetMyContextFromRoot(context)).copy()
        )

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(end + settle)
    errors, references = np.array(errors), np.array(references)
    return ReachResult(
        rms_error=float(np.sqrt(np.mean(errors**2))),
        max_error=float(errors.max()),
        duration=float(end),
        velocity_ratio=np.abs(references[:, 3:6]).max(axis=0) / max_velocity,
        acceleration_ratio=np.abs(references[:, 6:9]).max(axis=0) / max_acceleration,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-velocity", type=float, default=0.1, help="per axis, m/s")
    parser.add_argument("--max-acceleration", type=float, default=0.5, help="per axis, m/s²")
    parser.add_argument("--settle", type=float, default=0.3, help="time after the end, s")
    args = parser.parse_args(argv)
    result = run(args.max_velocity, args.max_acceleration, args.settle)
    print(
        f"Left hand reach of {np.linalg.norm(REACH) * 100:.1f} cm and halfway back, time-optimal "
        f"under {args.max_velocity:g} m/s and {args.max_acceleration:g} m/s² per axis: "
        f"{result.duration:.3f} s"
    )
    print(
        f"  tracking error: RMS {result.rms_error * 1000:.2f} mm, "
        f"max {result.max_error * 1000:.2f} mm"
    )
    ratios = ", ".join(
        f"{axis} {v:.3f} / {a:.3f}"
        for axis, v, a in zip("xyz", result.velocity_ratio, result.acceleration_ratio, strict=True)
    )
    print(f"  reference peak velocity / acceleration, fraction of the limits: {ratios}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

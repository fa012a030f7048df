"""A fixed-base 6-DoF arm reaches a point 5.4 cm away with its tool.

The arm of ``models/arm/`` (:mod:`ocra_drake.robots.arm`) is simulated in
Drake (discrete plant, 1 ms, base welded to the world), controlled by a
:class:`~ocra_drake.server.WholeBodyController` built on the arm's control
plant from ``tasksets/arm_reach.xml``: a Cartesian task ``ToolReach`` on
the ``tool`` frame whose desired position is its start position plus
(3, 2, −4) cm in world axes, and a light full-posture task holding the
start (home) posture. No client drives the tasks: each holds the
reference it latched at the start. The reach error is read from the
controller's ``error_ToolReach`` output port.

The QP solver is DAQP by default: with no contact, no constraint of this
problem is active, and OSQP (the library's default) then prints "Polishing
not needed - no active set detected at optimal point" at every tick,
whatever its ``verbose`` option says. The three solvers give the same
result (``--solver osqp`` or ``clarabel`` to see).

Run: python examples/arm_reach.py [--duration 2] [--solver daqp|osqp|clarabel]
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.robots.arm import add_arm_simulation, arm_home_positions, make_arm_control_plant
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

#: The task set and its Cartesian task.
TASKSET = TASKSETS_DIR / "arm_reach.xml"
TASK = "ToolReach"


def build(time_step: float = 1e-3, solver: str = "daqp"):
    """The Diagram: simulated arm + controller. Returns (diagram, plant, instance, wbc)."""
    builder = DiagramBuilder()
    sim = add_arm_simulation(builder, time_step=time_step)
    control_plant = make_arm_control_plant()
    frames, joints = robot_names(control_plant)
    wbc = builder.AddSystem(
        WholeBodyController(
            plant=control_plant,
            taskset=read_taskset(TASKSET, frames=frames, joints=joints),
            solver=solver,
        )
    )
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))
    return builder.Build(), plant, instance, wbc


def run(duration: float = 2.0, solver: str = "daqp") -> float:
    """Simulates the reach from the home posture and returns the final position error, m.

    Args:
        duration: Simulated time, s.
        solver: The controller's QP solver ("daqp", "osqp" or "clarabel").

    Returns:
        ‖ε‖ of ``ToolReach`` at ``duration`` (the desired tool position minus the
        simulated one), m.
    """
    diagram, plant, instance, wbc = build(solver=solver)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = diagram.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, instance, arm_home_positions(plant, instance))
    simulator.Initialize()  # the tasks latch their references (home + offset)
    simulator.AdvanceTo(duration)
    error = wbc.GetOutputPort(f"error_{TASK}").Eval(diagram.GetSubsystemContext(wbc, context))
    return float(np.linalg.norm(error))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time, s")
    parser.add_argument("--solver", default="daqp", help="QP solver: daqp, osqp or clarabel")
    args = parser.parse_args(argv)
    error = run(args.duration, args.solver)
    print(
        f"Arm tool reach of 5.4 cm: final position error {error * 1000:.2f} mm after "
        f"{args.duration:g} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

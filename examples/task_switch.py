"""A task switched off and on while the simulation runs, at once and with a ramp.

iCub stands under ``tasksets/shift_and_reach.xml``: its left hand's
Cartesian task ``LeftHandReach`` reaches 5 cm forward. A
:class:`~ocra_drake.connections.TaskConnection` on that task, used between
``Simulator.AdvanceTo`` calls, deactivates it at ``off_time`` and activates
it again at ``on_time``. While it is off the controller no longer holds the
hand: the light posture task takes it back, and the hand's error grows;
once it is on again the hand returns to the reach.

The switch is done twice: with the task's ``transitionTime`` 0 (OCRA's
behaviour: the task's weight jumps) and 0.1 s (the library's default: the
weight fades out and in along a smooth step). The figure of merit is the
largest tick-to-tick change of any joint torque around each switch,
against the median change while nothing switches: an instant switch jumps
the torques, a ramped one spreads the change over the transition.

Run: python examples/task_switch.py [--off-time 1.0] [--on-time 1.4] [--duration 1.8]
"""

from __future__ import annotations

import argparse
from typing import NamedTuple

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.connections import TaskConnection
from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, parse_taskset_string, robot_names

TASKSET = TASKSETS_DIR / "shift_and_reach.xml"
TASK = "LeftHandReach"
#: The hand task's <params> in the task set (a transitionTime is added to it).
HAND_PARAMS = '<params kp="30.0" weight="1.0" axes="XYZ"/>'
#: Ticks after a switch counted as "around" it, and the margin kept before it.
AROUND_TICKS = 300
MARGIN_TICKS = 5


class SwitchResult(NamedTuple):
    """One run: a switch off and on of the hand task.

    Attributes:
        transition_time: The task's transition time, s.
        steady_step: Median largest tick-to-tick torque change before the
            switch off, N·m.
        off_step: Largest tick-to-tick torque change after the switch off, N·m.
        on_step: Largest tick-to-tick torque change after the switch on, N·m.
        error_at_off: ‖ε‖ of the hand task when it is switched off, m.
        error_at_on: ‖ε‖ when it is switched on again (off meanwhile), m.
        final_error: ‖ε‖ at the end, m.
    """

    transition_time: float
    steady_step: float
    off_step: float
    on_step: float
    error_at_off: float
    error_at_on: float
    final_error: float


def run_switch(
    transition_time: float, off_time: float = 1.0, on_time: float = 1.4, duration: float = 1.8
) -> SwitchResult:
    """Simulates the reach, switching the hand task off at ``off_time`` and on at
    ``on_time``, with the task's ``transitionTime`` set to ``transition_time``."""
    text = TASKSET.read_text()
    assert HAND_PARAMS in text, "shift_and_reach.xml's hand task changed"
    text = text.replace(HAND_PARAMS, HAND_PARAMS[:-2] + f' transitionTime="{transition_time}"/>')
    control_plant = make_icub_control_plant()
    frames, joints = robot_names(control_plant)
    taskset = parse_taskset_string(text, file=str(TASKSET), frames=frames, joints=joints)
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=1e-3)
    wbc = builder.AddSystem(WholeBodyController(plant=control_plant, taskset=taskset))
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))
    diagram = builder.Build()

    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    hand = TaskConnection(wbc, TASK)
    torques = []
    port = wbc.GetOutputPort("actuation")
    simulator.set_monitor(
        lambda context: torques.append(port.Eval(wbc.GetMyContextFromRoot(context)).copy())
    )
    simulator.AdvanceTo(off_time)
    error_at_off = float(np.linalg.norm(hand.error(root)))
    hand.deactivate(simulator.get_mutable_context())
    simulator.AdvanceTo(on_time)
    error_at_on = float(np.linalg.norm(hand.error(root)))
    hand.activate(simulator.get_mutable_context())
    simulator.AdvanceTo(duration)
    final_error = float(np.linalg.norm(hand.error(root)))

    # One row per tick (the monitor also sees the initial state: row k is at t = k ms).
    steps = np.abs(np.diff(np.array(torques), axis=0)).max(axis=1)
    off, on = round(off_time * 1e3), round(on_time * 1e3)
    return SwitchResult(
        transition_time=transition_time,
        steady_step=float(np.median(steps[off // 2 : off - MARGIN_TICKS])),
        off_step=float(steps[off - MARGIN_TICKS : min(on, off + AROUND_TICKS)].max()),
        on_step=float(steps[on - MARGIN_TICKS : on + AROUND_TICKS].max()),
        error_at_off=error_at_off,
        error_at_on=error_at_on,
        final_error=final_error,
    )


def run(
    off_time: float = 1.0, on_time: float = 1.4, duration: float = 1.8
) -> tuple[SwitchResult, SwitchResult]:
    """The switch at once (transition time 0) and ramped (0.1 s): (instant, ramped)."""
    return tuple(run_switch(t, off_time, on_time, duration) for t in (0.0, 0.1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--off-time", type=float, default=1.0, help="switch off at, s")
    parser.add_argument("--on-time", type=float, default=1.4, help="switch on again at, s")
    parser.add_argument("--duration", type=float, default=1.8, help="simulated time, s")
    args = parser.parse_args(argv)
    results = run(args.off_time, args.on_time, args.duration)
    print(
        f"{TASK} switched off at {args.off_time:g} s and on at {args.on_time:g} s "
        "through a TaskConnection"
    )
    for r in results:
        kind = "instant" if r.transition_time == 0 else f"ramped over {r.transition_time:g} s"
        print(
            f"  {kind}: hand error {r.error_at_off * 1000:.1f} mm at the switch off, "
            f"{r.error_at_on * 1000:.1f} mm at the switch on, {r.final_error * 1000:.1f} mm at "
            f"the end; largest tick-to-tick torque change {r.steady_step:.3f} N·m steady, "
            f"{r.off_step:.3f} N·m at the switch off, {r.on_step:.3f} N·m at the switch on"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

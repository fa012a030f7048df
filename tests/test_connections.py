"""Task connections: reading and changing a running controller's tasks, and switching a
task off and on smoothly."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from utils import TASKSETS

from ocra_drake.connections import TaskConnection
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.robots.icub import icub_standing_positions
from ocra_drake.sim import SimScenario, build_simulation

SHIFT = np.array([0.0, 0.02, 0.0])


def simulation(taskset):
    diagram, plant, wbc, instance = build_simulation(SimScenario(taskset=[str(taskset)]))
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    return simulator, wbc


def test_a_connection_reads_and_moves_a_task_in_a_running_simulation():
    simulator, wbc = simulation(TASKSETS / "standing.xml")
    com = TaskConnection(wbc, "ComTask")
    simulator.AdvanceTo(0.3)
    root = simulator.get_mutable_context()
    start = com.value(root)
    np.testing.assert_allclose(com.desired(root), start, atol=2e-3)
    com.set_desired(root, start + SHIFT)
    np.testing.assert_allclose(com.error(root), [0.0, 0.02, 0.0], atol=2e-3)
    simulator.AdvanceTo(2.3)
    np.testing.assert_allclose(com.value(root), start + SHIFT, atol=3e-3)
    # set_gains(kp=...) keeps a kd the task set gave, and a default kd follows kp.
    posture = TaskConnection(wbc, "FullPosture")
    posture.set_gains(root, kp=20.0)
    np.testing.assert_allclose(posture.get_parameter(root, "kd"), 4.5)  # from the file
    com.set_gains(root, kp=100.0)
    _, kd = wbc.tasks["ComTask"].get_gains(
        wbc.GetSubsystemContext(wbc.tasks["ComTask"], wbc.GetMyContextFromRoot(root))
    )
    np.testing.assert_allclose(kd, 2 * np.sqrt(100.0))
    with pytest.raises(InvalidInputError, match="expected 3"):
        com.set_desired(root, [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="tasks:"):
        TaskConnection(wbc, "Nope")


def torque_steps(transition_time: float):
    """The largest tick-to-tick torque change while steady, at a switch off (1.0 s) and
    at a switch on again (1.4 s) of shift_and_reach's hand task, through a connection."""
    text = (TASKSETS / "shift_and_reach.xml").read_text()
    old = '<params kp="30.0" weight="1.0" axes="XYZ"/>'
    assert old in text
    taskset = TASKSETS.parent / "tests" / "data" / f"_switch_{transition_time}.xml"
    taskset.write_text(text.replace(old, old[:-2] + f' transitionTime="{transition_time}"/>'))
    try:
        simulator, wbc = simulation(taskset)
    finally:
        taskset.unlink()
    hand = TaskConnection(wbc, "LeftHandReach")
    torques = []
    port = wbc.GetOutputPort("actuation")
    simulator.set_monitor(lambda root: torques.append(port.Eval(wbc.GetMyContextFromRoot(root))))
    simulator.AdvanceTo(1.0)
    hand.deactivate(simulator.get_mutable_context())
    simulator.AdvanceTo(1.4)
    assert not hand.is_active(simulator.get_context())
    hand.activate(simulator.get_mutable_context())
    simulator.AdvanceTo(1.7)
    steps = np.abs(np.diff(np.array(torques), axis=0)).max(axis=1)
    return np.median(steps[600:990]), steps[995:1300].max(), steps[1395:1700].max()


@pytest.mark.slow
def test_an_instant_switch_jumps_and_a_ramped_one_does_not():
    steady, off_instant, on_instant = torque_steps(0.0)
    _, off_ramped, on_ramped = torque_steps(0.1)
    assert off_instant >= 10 * steady and on_instant >= 10 * steady
    assert off_ramped <= off_instant / 3 and on_ramped <= on_instant / 3

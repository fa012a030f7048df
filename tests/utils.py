"""Helpers shared by the tests: paths, robot states, and controllers ticked without a Simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ocra_drake import registry
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import parse_taskset_string, read_taskset

REPO = Path(__file__).resolve().parents[1]
TASKSETS = REPO / "tasksets"
STANDING = TASKSETS / "standing.xml"


def at_rest(plant, q) -> np.ndarray:
    """The state [q; 0] of a robot at rest at q."""
    return np.concatenate([q, np.zeros(plant.num_velocities())])


def moving(plant, q, seed=5, joint_noise=0.01, velocity_noise=0.1) -> np.ndarray:
    """A state near q with every joint moving (the floating base at rest)."""
    rng = np.random.default_rng(seed)
    q = q.copy()
    q[7:] += rng.normal(scale=joint_noise, size=q.size - 7)
    v = np.zeros(plant.num_velocities())
    v[6:] = rng.normal(scale=velocity_noise, size=v.size - 6)
    return np.concatenate([q, v])


def perturbed_state(plant, q, rng, *, joint_noise=0.01, velocity_noise=0.05) -> np.ndarray:
    """A state near q with every actuated joint a little off and moving (the soles move too):
    the joints' positions drawn first, then their velocities."""
    q = q.copy()
    joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices()]
    for joint in joints:
        q[joint.position_start()] += rng.normal(scale=joint_noise)
    v = np.zeros(plant.num_velocities())
    for joint in joints:
        v[joint.velocity_start()] = rng.normal(scale=velocity_noise)
    return np.concatenate([q, v])


def make_controller(plant, taskset="standing.xml", **kwargs) -> WholeBodyController:
    """A controller for iCub on a shipped task set (a file name in tasksets/, or a path)."""
    path = taskset if isinstance(taskset, Path) else TASKSETS / taskset
    return WholeBodyController(plant=plant, taskset=read_taskset(path), **kwargs)


def started(wbc, x):
    """A controller Context whose tasks latched their references at state x."""
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    wbc.ExecuteInitializationEvents(context)
    return context


def tick(wbc, context, x=None, ticks=1):
    """Ticks the controller (``WholeBodyController.tick``), the state fixed to x when given;
    returns the status."""
    if x is not None:
        wbc.GetInputPort("estimated_state").FixValue(context, x)
    for _ in range(ticks):
        status = wbc.tick(context).status
    return status


def disable_qp(wbc, context, disabled=True):
    wbc.GetInputPort("qp_enabled").FixValue(context, [0.0 if disabled else 1.0])


def outputs(wbc, context):
    """(ν̇, τ, {contact: f}) at the last tick (point contacts: 3 force variables each)."""
    forces = wbc.GetOutputPort("contact_forces").Eval(context).reshape(-1, 3)
    return (
        wbc.GetOutputPort("accelerations").Eval(context).copy(),
        wbc.GetOutputPort("actuation").Eval(context).copy(),
        dict(zip(wbc.controller.contact_names, forces, strict=True)),
    )


def controller_state(wbc, context):
    """The robot state the controller read at its last tick."""
    return wbc.controller.robot_state_input.Eval(wbc.GetSubsystemContext(wbc.controller, context))


def last_problem(wbc, context):
    """The controller's problem at its last tick (``QpController.last_problem``)."""
    return wbc.controller.last_problem(wbc.GetSubsystemContext(wbc.controller, context))


#: What a type's XML example needs beside it to build: two soles (one planar, one point,
#: both with velocity and position feedback, so that the kernel's parity covers them)
#: and a posture task.
EXAMPLE_SOLES = (
    '<task name="KLeft" type="PlanarContact"><segment>l_sole</segment>'
    '<params mu="0.8" margin="0.05" length="0.1" width="0.05" kd="5" kp="50"/>'
    '<offset x="0.02" y="0" z="0"/></task>'
    '<task name="KRight" type="PointContact"><segment>r_sole</segment>'
    '<params mu="1" margin="0.05" kd="10" kp="100"/>'
    '<offset x="0.06" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/></task>'
)
EXAMPLE_POSTURE = '<task name="KPosture" type="FullPosture"><params kp="5" weight="0.001"/></task>'


def example_taskset(info):
    """A task set holding the type's XML example and what it needs to build: a task (a
    posture) and, unless the type is a contact, two soles (one planar, one point)."""
    parts = [info.example.format(type=info.name)]
    if info.name != "FullPosture":
        parts.append(EXAMPLE_POSTURE)
    if info.kind is not registry.Kind.CONTACT:
        parts.append(EXAMPLE_SOLES)
    return parse_taskset_string("<taskSet>" + "".join(parts) + "</taskSet>", file="k.xml")

"""Helpers shared by the tests: paths, robot states, and controllers ticked without a Simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset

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

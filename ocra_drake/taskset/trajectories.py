"""The trajectories a task set declares (``<trajectory>`` in a ``<task>``), built as Drake systems.

:func:`add_taskset_trajectories` adds one trajectory system per such task (its
kind from :func:`ocra_drake.registry.trajectory_kind`), started from the task's
value at the start of the run (:class:`TaskStartValue`), and wires it to the
controller. See docs/trajectories.md ("Trajectories of a task set").
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from ocra_drake import registry
from ocra_drake.exceptions import InvalidInputError, TaskSetError
from ocra_drake.model import calc_robot_state
from ocra_drake.tasks.base import AccelerationTerm, TaskSystem
from ocra_drake.taskset.spec import TaskSpec, TrajectorySpec
from ocra_drake.trajectories.base import TrajectoryOptions, WaypointTrajectory

__all__ = [
    "TaskStartValue",
    "add_taskset_trajectories",
    "make_task_trajectory",
]


def _task_kind(term: AccelerationTerm) -> str:
    """The value kind of an acceleration task's reference."""
    value, rate = term.value_size, term.rate_size
    if value == rate:
        return "vector"
    return {(4, 3): "orientation", (7, 6): "pose"}.get((value, rate), "unknown")


class TaskStartValue(LeafSystem):
    """A task's value at the plant state on its input, as the task computes it.

    .. pydrake_system::

        name: TaskStartValue
        input_ports:
        - state
        output_ports:
        - value

    - ``state``: the control plant's state [q; ν] (the controller's
      ``estimated_state`` signal).
    - ``value``: the task's value there (a position, a (w, x, y, z)
      quaternion, [p; quaternion], joint positions), what the task holds
      when it has no desired value. It depends on ``state`` only: wired to
      a trajectory's ``start`` input, it is read once, at initialization.

    Args:
        task: A task system with a value (an acceleration task).

    Raises:
        InvalidInputError: for a task without a value of its own.
    """

    def __init__(self, task: TaskSystem):
        super().__init__()
        term = task.term
        if not isinstance(term, AccelerationTerm):
            raise InvalidInputError(
                f"task {task.get_name()!r}: a {type(term).__name__} has no value of its own "
                "for a trajectory to start from"
            )
        self.task = task
        self.term = term
        model = task.model
        self.state_input = self.DeclareVectorInputPort("state", model.nq + model.nv)
        self.value_output = self.DeclareVectorOutputPort("value", term.value_size, self._calc_value)

    def value(self, x: np.ndarray) -> np.ndarray:
        """The task's value at the plant state x = [q; ν]."""
        term = self.term
        state = calc_robot_state(self.task.model, term.requirements, np.asarray(x, dtype=float))
        return np.asarray(term.hold_value(term.kinematics(state)), dtype=float)

    def _calc_value(self, context, output) -> None:
        output.SetFromVector(self.value(self.state_input.Eval(context)))


def _error(spec: TaskSpec, reason: str, line: int | None = None) -> TaskSetError:
    trajectory = spec.trajectory
    source = trajectory.source or spec.source
    return TaskSetError(
        reason,
        file=source.file,
        line=source.line if line is None else line,
        task=spec.name,
    )


def make_task_trajectory(spec: TaskSpec, task: TaskSystem) -> WaypointTrajectory:
    """The trajectory system of a task's ``<trajectory>``, checked against the built task.

    It starts from its ``start`` input (connect a :class:`TaskStartValue`
    of the task), at initialization or at the spec's ``startTime``.

    Args:
        spec: The task's entry (with a ``trajectory``).
        task: The task's system in the controller.

    Raises:
        TaskSetError: at the ``<trajectory>`` (or ``<waypoint>``) line, for a
            task whose reference the trajectory cannot feed, waypoints or
            limits of the wrong size, or values the trajectory refuses.
    """
    trajectory: TrajectorySpec = spec.trajectory
    if trajectory is None:
        raise InvalidInputError(f"task {spec.name!r} has no <trajectory>")
    term = task.term
    if not isinstance(term, AccelerationTerm):
        raise _error(
            spec,
            f"a {type(term).__name__} has no [value; rate; acceleration] reference for a "
            "<trajectory> to feed",
        )
    kind = _task_kind(term)
    if kind != trajectory.kind:
        raise _error(
            spec,
            f"the task's reference is a {kind} value (size {term.value_size}), the "
            f"<trajectory> was read as {trajectory.kind} waypoints",
        )
    size = term.value_size
    waypoints = []
    for waypoint in trajectory.waypoints:
        values = waypoint.values
        if values.size == 0:  # a text waypoint that gives nothing: the start value
            values = np.full(size, np.nan)
        if values.size != size:
            raise _error(
                spec,
                f"<waypoint> has {values.size} numbers; the task's value has {size}",
                waypoint.line,
            )
        waypoints.append(values)
    for key, limit in (
        ("maxVelocity", trajectory.max_velocity),
        ("maxAcceleration", trajectory.max_acceleration),
    ):
        if limit is not None and limit.ndim == 1 and limit.size != term.rate_size:
            raise _error(
                spec,
                f"<trajectory> {key} has {limit.size} numbers; give one for all coordinates "
                f"or {term.rate_size}, one per coordinate of the task's rate",
            )
    kind_of_trajectory = registry.trajectory_kind(trajectory.type)
    options = TrajectoryOptions(
        kind=kind,
        durations=trajectory.durations,
        max_velocity=trajectory.max_velocity,
        max_acceleration=trajectory.max_acceleration,
        termination=trajectory.termination,
        start_time=trajectory.start_time,
        start_from_input=True,
        relative=list(trajectory.relative),
    )
    try:
        system = kind_of_trajectory.build(waypoints, options, **trajectory.options)
    except InvalidInputError as e:
        raise _error(spec, f"<trajectory>: {e}") from None
    # What can only be checked once the start value is known (at initialization) names
    # the file and line too.
    source = trajectory.source or spec.source
    system.set_label(f"{source}: task {spec.name!r}: <trajectory> ({type(system).__name__})")
    return system


def _unique_name(builder, name: str, controller) -> str:
    taken = {system.get_name() for system in builder.GetSystems()}
    if name not in taken:
        return name
    return f"{controller.get_name()}_{name}"


def add_taskset_trajectories(builder, controller, *, state=None) -> dict[str, WaypointTrajectory]:
    """Adds the trajectory of every task of the controller's task set that has one.

    For each task with a ``<trajectory>``: the trajectory system
    (``trajectory_<task>``) and a :class:`TaskStartValue`
    (``trajectory_start_<task>``) are added to ``builder``; the start value
    is computed from the signal on the controller's ``estimated_state`` input (or
    ``state``) and read by the trajectory at initialization; the
    trajectory's ``reference`` drives ``reference_<task>`` and, for a
    ``*_and_deactivate`` termination, its ``active`` drives ``active_<task>``.

    Args:
        builder: The DiagramBuilder the controller was added to.
        controller: A :class:`~ocra_drake.server.WholeBodyController` built
            from a task set (it has ``taskset`` and ``tasks``).
        state: The output port of the state signal the controller reads;
            None: the one already connected to the controller's
            ``estimated_state`` input.

    Returns:
        Task name → its trajectory system, in task-set order (empty when no
        task has a trajectory).

    Raises:
        TaskSetError: for a trajectory that does not fit its task (with the
            file and line).
        InvalidInputError: when the controller's ``estimated_state`` input is not yet
            connected (and ``state`` is None), or a port the trajectory
            drives is already connected.
    """
    systems: dict[str, WaypointTrajectory] = {}
    state_port = controller.GetInputPort("estimated_state")
    if (
        state is None
        and any(spec.trajectory is not None for spec in controller.taskset.tasks)
        and not builder.IsConnectedOrExported(state_port)
    ):
        raise InvalidInputError(
            "add_taskset_trajectories: the controller's 'estimated_state' input is not connected "
            "yet: connect it first (the trajectories start from the tasks' values in that state), "
            "or give state="
        )
    for spec in controller.taskset.tasks:
        if spec.trajectory is None:
            continue
        name = spec.name
        task = controller.tasks[name]
        reference_port = controller.GetInputPort(f"reference_{name}")
        ports = [reference_port]
        if spec.trajectory.termination.deactivates:
            ports.append(controller.GetInputPort(f"active_{name}"))
        for port in ports:
            if builder.IsConnectedOrExported(port):
                raise InvalidInputError(
                    f"task {name!r}: the controller's {port.get_name()!r} input is already "
                    "connected; the task's <trajectory> drives it"
                )
        trajectory = make_task_trajectory(spec, task)
        trajectory.set_name(_unique_name(builder, f"trajectory_{name}", controller))
        start = TaskStartValue(task)
        start.set_name(_unique_name(builder, f"trajectory_start_{name}", controller))
        builder.AddSystem(trajectory)
        builder.AddSystem(start)
        if state is not None:
            builder.Connect(state, start.state_input)
        else:
            builder.ConnectToSame(state_port, start.state_input)
        builder.Connect(start.value_output, trajectory.start_input)
        builder.Connect(trajectory.reference_output, reference_port)
        if spec.trajectory.termination.deactivates:
            builder.Connect(trajectory.active_output, controller.GetInputPort(f"active_{name}"))
        systems[name] = trajectory
    return systems

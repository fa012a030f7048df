"""Task connections: read and change a running controller's tasks (OCRA's TaskConnection).

A :class:`TaskConnection` is a handle on one task of a built
:class:`~ocra_drake.server.WholeBodyController`: given a Context it reads the
task's value, desired value and error, and sets its desired value, gains and
weight, or (de)activates it, all per-Context state. An example and when to use
a client system instead: docs/clients.md ("Task connections").
"""

from __future__ import annotations

import numpy as np

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.tasks.base import AccelerationTerm


class TaskConnection:
    """A handle on one task of a :class:`~ocra_drake.server.WholeBodyController`.

    Args:
        controller: The controller Diagram.
        task: The task's name.

    Raises:
        InvalidInputError: for a task the controller does not have (naming its tasks).
    """

    def __init__(self, controller, task: str):
        if task not in controller.tasks:
            raise InvalidInputError(
                f"no task {task!r} in the controller; tasks: {sorted(controller.tasks)}"
            )
        self.controller = controller
        self.name = task
        self.task = controller.tasks[task]

    # ----- contexts ---------------------------------------------------------------------------
    def _task_context(self, context, mutable: bool = False):
        """The task's Context, from a root Context or the controller's own."""
        wbc = self.controller
        try:  # a root Context (of a Diagram holding the controller, or of the controller)
            if mutable:
                context = wbc.GetMyMutableContextFromRoot(context)
            else:
                context = wbc.GetMyContextFromRoot(context)
        except RuntimeError:
            pass  # the controller's own (non-root) Context
        if mutable:
            return wbc.GetMutableSubsystemContext(self.task, context)
        return wbc.GetSubsystemContext(self.task, context)

    # ----- reading ----------------------------------------------------------------------------
    def value(self, context) -> np.ndarray:
        """The task's current value (a position, joint positions, ...; for an
        orientation the (w, x, y, z) quaternion), from the robot state it reads."""
        term = self.task.term
        if not isinstance(term, AccelerationTerm):
            raise InvalidInputError(
                f"task {self.name!r}: a {type(term).__name__} has no value of its own "
                "(it acts on torques or forces); read its error instead"
            )
        task_context = self._task_context(context)
        state = self.task.robot_state_input.Eval(task_context)
        return np.asarray(term.hold_value(term.kinematics(state)), dtype=float).copy()

    def reference(self, context) -> np.ndarray:
        """This tick's full reference [value; rate; acceleration] (the port's when connected)."""
        return self.task.reference(self._task_context(context)).copy()

    def desired(self, context) -> np.ndarray:
        """The desired value (the reference's value part)."""
        term = self.task.term
        reference = self.reference(context)
        size = getattr(term, "value_size", reference.size)
        return reference[:size]

    def error(self, context) -> np.ndarray:
        """The task's error (the ``error_<task>`` output)."""
        return self.task.error_output.Eval(self._task_context(context)).copy()

    def is_active(self, context) -> bool:
        return self.task.is_active(self._task_context(context))

    def get_parameter(self, context, name: str) -> np.ndarray:
        return self.task.get_parameter(self._task_context(context), name)

    # ----- changing ---------------------------------------------------------------------------
    def set_desired(self, context, value, rate=None, acceleration=None) -> None:
        """Holds a new desired value (and optionally its rate and acceleration; zeros).

        It acts when the task's ``reference`` port is not connected (a
        connected port is the reference source; see :mod:`ocra_drake.parameters`).

        Raises:
            InvalidInputError: for a wrongly sized or non-finite value.
        """
        task = self.task
        term = task.term
        value = np.asarray(value, dtype=float).reshape(-1)
        size = getattr(term, "value_size", term.reference_size)
        rate_size = (term.reference_size - size) // 2
        if value.size != size:
            raise InvalidInputError(
                f"task {self.name!r}: desired value {value!r} has {value.size} values, "
                f"expected {size}"
            )
        parts = [value]
        for extra in (rate, acceleration):
            parts.append(np.zeros(rate_size) if extra is None else np.asarray(extra, float))
        task.set_held_reference(self._task_context(context, mutable=True), np.concatenate(parts))

    def set_gains(self, context, *, kp=None, kd=None) -> None:
        """Sets kp (1/s²) and/or kd (1/s); a kd given explicitly stays when only kp changes,
        a default kd (2√kp) follows kp."""
        self.task.set_gains(self._task_context(context, mutable=True), kp=kp, kd=kd)

    def set_weight(self, context, weight) -> None:
        """Sets the task's weight (scalar or one per row)."""
        self.task.set_weight(self._task_context(context, mutable=True), weight)

    def activate(self, context) -> None:
        """Activates the task (its weight fades in over its transition time)."""
        self.task.set_active(self._task_context(context, mutable=True), True)

    def deactivate(self, context) -> None:
        """Deactivates the task (its weight fades out over its transition time)."""
        self.task.set_active(self._task_context(context, mutable=True), False)

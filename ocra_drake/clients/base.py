"""The base of a task client: a system that sends one task its reference, weight and activation.

A client written with ``python -m ocra_drake.new_client`` subclasses
:class:`TaskClient` and writes only :meth:`TaskClient.behavior` (and its sizes);
the ports, the discrete state, the periodic update and the checks are here. See
docs/clients.md ("A new client").
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from ocra_drake.exceptions import InvalidInputError

__all__ = ["KIND_SIZES", "Command", "TaskClient"]

#: (value size, rate size) of the fixed-size kinds; a vector's are both its ``size``.
KIND_SIZES = {"orientation": (4, 3), "pose": (7, 6)}
#: Where the (w, x, y, z) quaternion starts in a value of the kinds that hold one.
QUATERNION_START = {"orientation": 0, "pose": 3}


class Command(NamedTuple):
    """What a client sends (and remembers) until its next update.

    Attributes:
        value: The reference value (``value_size``,).
        rate: Its rate (``rate_size``,).
        acceleration: Its acceleration (``rate_size``,).
        weight: The task weight: a scalar or one per task row, ≥ 0.
        active: Whether the task is active.
        memory: The client's memory (``memory_size``,).
    """

    value: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    weight: np.ndarray
    active: bool
    memory: np.ndarray


class TaskClient(LeafSystem):
    """Sends a task its reference every ``period`` s, from what :meth:`behavior` returns.

    A subclass sets :attr:`kind` (and :attr:`size` for a vector),
    :attr:`default_period` and :attr:`memory_size`, and writes :meth:`behavior`.

    .. pydrake_system::

        name: TaskClient
        input_ports:
        - error (optional)
        output_ports:
        - reference
        - weight
        - active

    - ``error``: the task's error ε (the controller's ``error_<task>``), one
      value per task row; unconnected, :meth:`behavior` gets None.
    - ``reference``: [value; rate; acceleration] (:attr:`reference_size`) in the
      task's layout: for an orientation the value is a (w, x, y, z) quaternion
      and the rates are in world axes; a pose is [p (3); q (4)] with rates
      [v (3); ω (3)].
    - ``weight``: the task weight, one per task row (``weight_size``), ≥ 0.
    - ``active``: 1 (task on) or 0 (task off).

    Everything the client holds is discrete state: the last :class:`Command`
    (what the outputs send) and the number of updates done. The periodic
    update (the first at t = 0) replaces it with what :meth:`behavior` returns.
    The outputs do not depend on the ``error`` input directly, so wiring the
    controller's error back makes no algebraic loop.

    Args:
        initial_value: The reference value at the start, e.g. the task's value
            then, so that nothing jumps (a quaternion in it is normalized).
        period: Update period, s, > 0 (default :attr:`default_period`).
        weight: The task weight at the start: a scalar (every row) or
            ``weight_size`` values, ≥ 0.
        weight_size: Rows of the task (of its weight and error); the rate size
            by default (a task on fewer axes has fewer rows).
        active: Whether the task is active at the start.

    Raises:
        InvalidInputError: For a value of the wrong size, NaN or infinite, or out
            of range (here, and in what :meth:`behavior` returns).
    """

    #: The reference kind: "vector", "orientation" or "pose".
    kind: ClassVar[str] = "vector"
    #: A vector's size (of its value and of its rate); ignored for the other kinds.
    size: ClassVar[int] = 3
    #: Update period, s, when none is given.
    default_period: ClassVar[float] = 0.01
    #: Size of the client's own memory, kept in its discrete state from one update to
    #: the next (a phase, a waypoint index...).
    memory_size: ClassVar[int] = 0

    def __init__(
        self,
        *,
        initial_value,
        period: float | None = None,
        weight=1.0,
        weight_size: int | None = None,
        active: bool = True,
    ):
        super().__init__()
        owner = type(self).__name__
        if self.kind == "vector":
            self.value_size = self.rate_size = self.size
        elif self.kind in KIND_SIZES:
            self.value_size, self.rate_size = KIND_SIZES[self.kind]
        else:
            raise InvalidInputError(
                f"{owner}: kind={self.kind!r}: valid kinds are vector, {', '.join(KIND_SIZES)}"
            )
        self.reference_size = self.value_size + 2 * self.rate_size
        weight_size = self.rate_size if weight_size is None else weight_size
        if isinstance(weight_size, bool) or not isinstance(weight_size, int) or weight_size < 1:
            raise InvalidInputError(f"{owner}: weight_size={weight_size!r}: expected an int >= 1")
        period = self.default_period if period is None else period
        if isinstance(period, bool) or not isinstance(period, (int, float)):
            raise InvalidInputError(f"{owner}: period={period!r}: expected seconds > 0")
        if not (math.isfinite(period) and period > 0):
            raise InvalidInputError(f"{owner}: period={period!r}: expected seconds > 0")
        self.period = float(period)
        self.weight_size = weight_size
        self.initial_value = self._value(owner, "initial_value", initial_value)
        self.initial_weight = _weights(owner, "weight", weight, weight_size)
        self.initial_active = bool(active)
        self.initial_memory = np.zeros(self.memory_size)
        # Discrete state: [value; rate; acceleration; weight; active; memory; updates].
        R, W, M = self.reference_size, weight_size, self.memory_size
        self._reference = slice(0, R)
        self._weight = slice(R, R + W)
        self._active = R + W
        self._memory = slice(R + W + 1, R + W + 1 + M)
        self._updates = R + W + 1 + M
        start = Command(
            self.initial_value,
            np.zeros(self.rate_size),
            np.zeros(self.rate_size),
            self.initial_weight,
            self.initial_active,
            self.initial_memory,
        )
        self._state_index = self.DeclareDiscreteState(np.append(self._pack(start, "start"), 0.0))
        held = {self.discrete_state_ticket(self._state_index)}
        self.error_input = self.DeclareVectorInputPort("error", weight_size)
        self.reference_output = self.DeclareVectorOutputPort(
            "reference", R, self._calc_reference, prerequisites_of_calc=held
        )
        self.weight_output = self.DeclareVectorOutputPort(
            "weight", W, self._calc_weight, prerequisites_of_calc=held
        )
        self.active_output = self.DeclareVectorOutputPort(
            "active", 1, self._calc_active, prerequisites_of_calc=held
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

    def behavior(self, t: float, error: np.ndarray | None, last: Command) -> Command:
        """What to send from time ``t`` until the next update (a subclass writes it).

        Called every ``period`` s, first at t = 0. Keep what it needs from one
        call to the next in ``memory`` (raise :attr:`memory_size`), not in
        attributes or globals, so that Contexts stay independent and a
        simulation can be replayed. This one holds the initial value at rest.

        Args:
            t: The simulation time, s.
            error: The task's error ε (``weight_size``,) at the controller's last
                output, or None when the ``error`` input is not connected.
            last: What was sent until now, and the memory (copies).

        Returns:
            The new command (``last._replace(...)`` keeps what does not change).
        """
        return self.hold(last)

    def hold(self, last: Command) -> Command:
        """The initial value at rest, with the initial weight and activation."""
        rest = np.zeros(self.rate_size)
        value, weight, active = self.initial_value, self.initial_weight, self.initial_active
        return Command(value, rest, rest.copy(), weight, active, last.memory)

    def last_command(self, context) -> Command:
        """The command being sent in ``context`` (copies)."""
        x = context.get_discrete_state(self._state_index).get_value()
        reference = x[self._reference]
        v, r = self.value_size, self.rate_size
        return Command(
            reference[:v].copy(),
            reference[v : v + r].copy(),
            reference[v + r :].copy(),
            x[self._weight].copy(),
            bool(x[self._active] > 0.5),
            x[self._memory].copy(),
        )

    def updates(self, context) -> int:
        """How many periodic updates the client has done in ``context``."""
        return int(context.get_discrete_state(self._state_index).get_value()[self._updates])

    def _update(self, context, discrete_state) -> EventStatus:
        error = None
        if self.error_input.HasValue(context):
            error = np.array(self.error_input.Eval(context))
        t = context.get_time()
        command = self.behavior(t, error, self.last_command(context))
        x = self._pack(command, f"{type(self).__name__}.behavior() at t={t!r} s")
        state = discrete_state.get_mutable_vector(self._state_index)
        state.SetFromVector(np.append(x, self.updates(context) + 1))
        return EventStatus.Succeeded()

    def _pack(self, command, owner: str) -> np.ndarray:
        """The state vector of a command (without the update count), checked."""
        if not isinstance(command, Command):
            raise InvalidInputError(f"{owner}: returned {command!r}; expected a Command")
        return np.concatenate(
            [
                self._value(owner, "value", command.value),
                _vector(owner, "rate", command.rate, self.rate_size),
                _vector(owner, "acceleration", command.acceleration, self.rate_size),
                _weights(owner, "weight", command.weight, self.weight_size),
                [1.0 if command.active else 0.0],
                _vector(owner, "memory", command.memory, self.memory_size),
            ]
        )

    def _value(self, owner: str, what: str, values) -> np.ndarray:
        """A reference value: ``value_size`` finite floats, its quaternion normalized."""
        value = _vector(owner, what, values, self.value_size)
        start = QUATERNION_START.get(self.kind)
        if start is not None:
            quaternion = value[start : start + 4]
            norm = float(np.linalg.norm(quaternion))
            if not norm > 1e-9:
                raise InvalidInputError(f"{owner}: {what}={values!r}: the quaternion has zero norm")
            value[start : start + 4] = quaternion / norm
        return value

    def _calc_reference(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._reference])

    def _calc_weight(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._weight])

    def _calc_active(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector([x[self._active]])


def _vector(owner: str, what: str, values, size: int) -> np.ndarray:
    """``values`` as ``size`` finite floats, or InvalidInputError naming ``what``."""
    try:
        array = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {what}={values!r}: expected {size} numbers") from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{owner}: {what}={values!r}: expected {size} finite values")
    return array


def _weights(owner: str, what: str, weight, size: int) -> np.ndarray:
    """A scalar or ``size`` weights ≥ 0, as ``size`` floats."""
    try:
        array = np.array(weight, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {what}={weight!r}: expected numbers >= 0") from None
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise InvalidInputError(
            f"{owner}: {what}={weight!r}: expected a scalar or {size} finite values >= 0"
        )
    return array

"""Run-time parameters: named, per-Context, optionally driven by an input port.

Every task and constraint system keeps the values a user may change while a
Simulator runs (gains, weights, active flags, friction) as Drake numeric
parameters, one per name, declared through a :class:`RuntimeParameters`
helper. Each has a name, a size, a unit and a check; some can also be driven
by an input port of the same name (a client system wired in the Diagram).

**Which source wins.** When a parameter's input port is connected, the port's
value is used and the stored parameter is ignored (it keeps its value and is
used again if the port is disconnected in another Diagram). A port value is
checked each tick like a parameter value; a bad one raises
:class:`~ocra_drake.exceptions.InvalidInputError` naming the port.

**Smooth transitions.** A parameter declared with ``ramp=True`` (a task's and
a contact's ``active``, the hierarchy's priorities) does not jump when its
source changes: the system checks its source once per
control period (a periodic discrete update), and when the target changed, the
value in effect moves from where it was to the new target along a smooth
step 3s² − 2s³ over the system's transition time T (s = elapsed / T). The
ramp's start, end and start time are discrete state, so a Context's value
depends on the Context alone. T = 0 switches at once (OCRA's behaviour).

Typical use, inside a running simulation::

    wbc = ...  # a WholeBodyController in the simulated Diagram
    context = wbc.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    wbc.set_parameter(context, "ComTask", "kp", 80.0)
    wbc.get_parameter(context, "ComTask", "weight")
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, ValueProducer

from ocra_drake.exceptions import InvalidInputError


def check_nonnegative(value: np.ndarray) -> str | None:
    """None when every entry is finite and ≥ 0, else what is wrong."""
    if not np.all(np.isfinite(value)) or np.any(value < 0):
        return "must be finite and >= 0"
    return None


def check_positive(value: np.ndarray) -> str | None:
    """None when every entry is finite and > 0, else what is wrong."""
    if not np.all(np.isfinite(value)) or np.any(value <= 0):
        return "must be finite and > 0"
    return None


def check_flag(value: np.ndarray) -> str | None:
    """None for an activation value in [0, 1] (0 off, 1 on; in between: ramping)."""
    if not np.all(np.isfinite(value)) or np.any(value < 0) or np.any(value > 1):
        return "must be in [0, 1] (0: off, 1: on)"
    return None


def check_nonnegative_or_nan(value: np.ndarray) -> str | None:
    """As :func:`check_nonnegative`, NaN allowed (meaning "derived from another value")."""
    finite = value[~np.isnan(value)]
    if np.any(np.isinf(finite)) or np.any(finite < 0):
        return "must be >= 0 (or NaN for the default)"
    return None


#: Default transition time of a task's or a contact's activation changes, s:
#: long enough that switching a task or a support off or on does not jump the
#: torques (a tenth of a second is about the robot's own balance time
#: constant), short enough not to delay a deliberate switch.
DEFAULT_TRANSITION_TIME = 0.1


def _ramped(ramp: np.ndarray) -> np.ndarray:
    """The value in effect of a ramp state [from (n); to (n); s]: a smooth step."""
    n = (ramp.size - 1) // 2
    s = ramp[-1]
    if s >= 1.0:
        return ramp[n : 2 * n]
    s = s * s * (3.0 - 2.0 * s)
    return ramp[:n] + s * (ramp[n : 2 * n] - ramp[:n])


@dataclass(frozen=True)
class ParameterSpec:
    """One run-time parameter.

    Attributes:
        name: Its name (also the name of its input port, when it has one).
        default: Its initial value, (size,).
        unit: Unit, for messages and docs (e.g. "1/s²").
        check: Returns None for a valid value, else the reason.
        port: Whether an input port of the same name may drive it.
        doc: One line saying what it is.
        ramp: Whether changes of it ramp over the transition time.
    """

    name: str
    default: np.ndarray
    unit: str
    check: Callable[[np.ndarray], str | None]
    port: bool = False
    doc: str = ""
    ramp: bool = False

    @property
    def size(self) -> int:
        return int(self.default.size)


class RuntimeParameters:
    """Declares and reads the named run-time parameters of one LeafSystem.

    Args:
        system: The system that owns them (its constructor calls this).
        specs: The parameters, in order.
        owner: How messages name the system, e.g. "task 'ComTask'".
        transition_time: T of the ramped parameters, s (0: no ramp).
        period: How often the ramped parameters' sources are checked, s (the
            controller's period); needed when ``transition_time`` > 0.
    """

    def __init__(
        self,
        system,
        specs: list[ParameterSpec],
        owner: str,
        *,
        transition_time: float = 0.0,
        period: float | None = None,
    ):
        self.owner = owner
        self.specs = {s.name: s for s in specs}
        self._index = {}
        self.ports = {}
        for spec in specs:
            message = spec.check(np.asarray(spec.default, dtype=float))
            if message is not None:
                raise InvalidInputError(f"{owner}: {spec.name}={spec.default!r}: {message}")
            self._index[spec.name] = system.DeclareNumericParameter(
                BasicVector(np.asarray(spec.default, dtype=float))
            )
            if spec.port:
                self.ports[spec.name] = system.DeclareVectorInputPort(spec.name, spec.size)
        #: (name, parameter index, port or None, check) per parameter, for :meth:`values`.
        self._table = tuple(
            (s.name, self._index[s.name], self.ports.get(s.name), s.check) for s in specs
        )
        if not (np.isfinite(transition_time) and transition_time >= 0):
            raise InvalidInputError(
                f"{owner}: transition_time={transition_time!r}: expected >= 0 s"
            )
        self.transition_time = float(transition_time)
        #: name → discrete state index of its ramp [from (n); to (n); s], for ramped specs.
        self._ramps = {}
        ramped = [s for s in specs if s.ramp]
        if ramped and self.transition_time > 0:
            if period is None or not period > 0:
                raise InvalidInputError(
                    f"{owner}: transition_time={transition_time!r} needs the control period "
                    "(build the system with a BuildContext)"
                )
            for spec in ramped:
                self._ramps[spec.name] = system.DeclareDiscreteState(
                    np.concatenate([spec.default, spec.default, [1.0]])
                )
            self._step = float(period) / self.transition_time
            #: (name, ramp state index, port, parameter index, check, size) per ramp.
            self._ramp_table = tuple(
                (
                    name,
                    index,
                    self.ports.get(name),
                    self._index[name],
                    self.specs[name].check,
                    self.specs[name].size,
                )
                for name, index in self._ramps.items()
            )
            system.DeclareInitializationDiscreteUpdateEvent(self._start_ramps)
            system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update_ramps)
        # The values of the parameters that do not ramp, as a cache entry: Drake
        # computes them again only when a parameter or one of their ports changed
        # (in a running Simulator, seldom), instead of reading each one every tick.
        self._unramped = tuple(row for row in self._table if row[0] not in self._ramps)
        tickets = {system.all_parameters_ticket()}
        tickets |= {
            system.input_port_ticket(port.get_index())
            for name, _, port, _ in self._unramped
            if port is not None
        }
        self._unramped_values = system.DeclareCacheEntry(
            f"parameter values of {owner}",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(dict()), calc=self._calc_unramped_values
            ),
            tickets,
        )

    def _calc_unramped_values(self, context, value) -> None:
        out = {}
        for name, index, port, check in self._unramped:
            array = np.array(self._read(context, name, index, port, check), dtype=float)
            array.setflags(write=False)  # shared by every reader until it changes
            out[name] = array
        value.set_value(out)

    @property
    def ramped(self) -> tuple[str, ...]:
        """The parameters whose changes ramp (empty when the transition time is 0)."""
        return tuple(self._ramps)

    def _read(self, context, name: str, parameter: int, port, check) -> np.ndarray:
        """A parameter's source: its port's value when connected (checked), else the stored
        value (``parameter``: its numeric-parameter index)."""
        if port is not None and port.HasValue(context):
            value = port.Eval(context)
            message = check(value)
            if message is not None:
                raise InvalidInputError(f"{self.owner}: input port {name!r} = {value!r}: {message}")
            return value
        return context.get_numeric_parameter(parameter).get_value()

    def _source(self, context, name: str) -> np.ndarray:
        """The target of a parameter: its port's value when connected, else the stored one."""
        return self._read(
            context, name, self._index[name], self.ports.get(name), self.specs[name].check
        )

    def _ramp_value(self, context, name: str) -> np.ndarray:
        return _ramped(context.get_discrete_state(self._ramps[name]).get_value())

    def _start_ramps(self, context, discrete_state):
        for name, index in self._ramps.items():
            value = self._source(context, name)
            discrete_state.get_mutable_vector(index).SetFromVector(
                np.concatenate([value, value, [1.0]])
            )
        return EventStatus.Succeeded()

    def _update_ramps(self, context, discrete_state):
        # Runs every control period in every system with a ramp, so it reads as
        # little as it can: a finished ramp whose target did not change is left.
        for name, index, port, parameter, check, n in self._ramp_table:
            target = self._read(context, name, parameter, port, check)
            ramp = context.get_discrete_state(index).get_value()
            same = target[0] == ramp[1] if n == 1 else (target == ramp[n : 2 * n]).all()
            if same and ramp[-1] >= 1.0:
                continue
            # A new target starts again from the value in effect.
            ramp = ramp.copy() if same else np.concatenate([_ramped(ramp), target, [0.0]])
            ramp[-1] = min(1.0, ramp[-1] + self._step)
            discrete_state.get_mutable_vector(index).SetFromVector(ramp)
        return EventStatus.Succeeded()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.specs)

    def _spec(self, name: str) -> ParameterSpec:
        try:
            return self.specs[name]
        except KeyError:
            raise InvalidInputError(
                f"{self.owner}: no parameter {name!r}; parameters: {', '.join(self.specs)}"
            ) from None

    def index(self, name: str) -> int:
        """The numeric-parameter index of ``name`` (for cache-entry tickets)."""
        self._spec(name)
        return self._index[name]

    def get(self, context, name: str) -> np.ndarray:
        """The value in effect: the input port's when connected, else the parameter's
        (for a ramped parameter, where its ramp toward that source is)."""
        if name in self._ramps:
            return self._ramp_value(context, name)
        return self._source(context, name)

    def values(self, context) -> dict[str, np.ndarray]:
        """Every parameter's value in effect (name → array), as :meth:`get` gives them
        (read-only arrays)."""
        out = dict(self._unramped_values.Eval(context))
        for name, index in self._ramps.items():
            out[name] = _ramped(context.get_discrete_state(index).get_value())
        return out

    def get_stored(self, context, name: str) -> np.ndarray:
        """The stored parameter value (ignoring any connected port), a copy."""
        self._spec(name)
        return context.get_numeric_parameter(self._index[name]).get_value().copy()

    def set(self, context, name: str, value) -> None:
        """Checks and stores a parameter value (a scalar is broadcast to its size).

        Raises:
            InvalidInputError: for an unknown name, a wrong size or a bad value.
        """
        spec = self._spec(name)
        array = np.asarray(value, dtype=float).reshape(-1)
        if array.size == 1 and spec.size != 1:
            array = np.full(spec.size, float(array[0]))
        if array.size != spec.size:
            raise InvalidInputError(
                f"{self.owner}: {name}={value!r}: expected a scalar or {spec.size} values"
            )
        message = spec.check(array)
        if message is not None:
            raise InvalidInputError(f"{self.owner}: {name}={value!r}: {message} ({spec.unit})")
        context.get_mutable_numeric_parameter(self._index[name]).SetFromVector(array)

    def describe(self) -> list[str]:
        """One line per parameter: name, size, unit, port, doc (for docs and errors)."""
        lines = []
        for s in self.specs.values():
            port = ", input port" if s.port else ""
            lines.append(f"{s.name} ({s.size}, {s.unit}{port}): {s.doc}")
        return lines

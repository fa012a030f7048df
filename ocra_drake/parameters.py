"""Run-time parameters: named, per-Context, optionally driven by an input port.

Every task and constraint system keeps the values a user may change while a
Simulator runs (gains, weights, active flags, friction) as Drake numeric
parameters declared through :class:`RuntimeParameters`; a connected input port
of the same name wins over the stored value, and a parameter declared with
``ramp=True`` moves to a new value along a smooth step over the system's
transition time, computed from the Context's time. Which source wins, how the
ramps start, and an example: docs/parameters.md.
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


def _smooth(ramp: np.ndarray, n: int, t: float, transition_time: float) -> np.ndarray:
    """The value at time ``t`` (s) of a registered ramp [from (n); to (n); t_start;
    t_checked] over ``transition_time`` (s): from + σ(s)(to − from), σ(s) = 3s² − 2s³,
    s = (t − t_start) / transition_time clamped to [0, 1]. A new array."""
    s = (t - ramp[2 * n]) / transition_time
    if s >= 1.0:
        return ramp[n : 2 * n].copy()
    if s <= 0.0:
        return ramp[:n].copy()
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
        period: How often the ramped parameters' port values are checked, s (the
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
        #: name → discrete state index of its ramp, for ramped specs: [from (n); to (n);
        #: t_start (s); t_checked (s): the last time an event compared the source with
        #: the target, -inf before any].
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
                    np.concatenate([spec.default, spec.default, [0.0, -np.inf]])
                )
            self._period = float(period)
            #: (name, ramp state index, size) per ramp.
            self._ramp_table = tuple(
                (name, index, self.specs[name].size) for name, index in self._ramps.items()
            )
            # Their sources (checked), as a cache entry for the same reason as the values
            # below: read again only when a parameter or one of their ports changed.
            self._ramp_sources = system.DeclareCacheEntry(
                f"ramp sources of {owner}",
                ValueProducer(
                    allocate=lambda: AbstractValue.Make(dict()), calc=self._calc_ramp_sources
                ),
                {system.all_parameters_ticket()}
                | {
                    system.input_port_ticket(self.ports[name].get_index())
                    for name in self._ramps
                    if name in self.ports
                },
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

    def _calc_ramp_sources(self, context, value) -> None:
        out = {}
        for name in self._ramps:
            array = np.array(self._source(context, name), dtype=float)
            array.setflags(write=False)
            out[name] = array
        value.set_value(out)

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

    def _settled(self, ramp: np.ndarray, n: int, source: np.ndarray, t: float) -> np.ndarray:
        """The ramp state with the source's change registered, if it is one: a source
        other than the ramp's target counts from the first check after the last one,
        t_checked + period, or from t_start when no check ran (t_checked = -inf), but
        not later than ``t`` (s), and from the value in effect then. A new array, or
        ``ramp`` itself when the source is its target."""
        to = ramp[n : 2 * n]
        if (source[0] == to[0]) if n == 1 else (source == to).all():
            return ramp
        start = min(max(ramp[2 * n], ramp[2 * n + 1] + self._period), t)
        here = _smooth(ramp, n, start, self.transition_time)
        return np.concatenate([here, source, [start, ramp[2 * n + 1]]])

    def _ramp_values(self, context, out: dict) -> None:
        """Puts the value in effect at the Context's time of every ramped parameter in
        ``out`` (name → read-only array). Called for every objective and constraint of
        every tick, so it reads the sources only when it must: within a period of the
        last check (in a Simulator, always) a change the check did not see counts from
        the next check, which is not before now, so the registered ramp is in effect."""
        t = context.get_time()
        sources = None
        for name, index, n in self._ramp_table:
            ramp = context.get_discrete_state(index).get_value()
            if t > ramp[2 * n + 1] + self._period:
                if sources is None:
                    sources = self._ramp_sources.Eval(context)
                ramp = self._settled(ramp, n, sources[name], t)
            value = _smooth(ramp, n, t, self.transition_time)
            value.setflags(write=False)
            out[name] = value

    def _start_ramps(self, context, discrete_state):
        t = context.get_time()
        sources = self._ramp_sources.Eval(context)
        for name, index in self._ramps.items():
            value = sources[name]
            discrete_state.get_mutable_vector(index).SetFromVector(
                np.concatenate([value, value, [t, t]])
            )
        return EventStatus.Succeeded()

    def _update_ramps(self, context, discrete_state):
        # Runs every control period in every system with a ramp, so it does little:
        # it compares the (cached) source with the target and notes the time of the
        # check; a source other than the target (a port's new value; set() registers
        # the stored ones itself) is registered at the event's time.
        t = context.get_time()
        sources = self._ramp_sources.Eval(context)
        for name, index, n in self._ramp_table:
            source = sources[name]
            ramp = context.get_discrete_state(index).get_value()
            to = ramp[n : 2 * n]
            if (source[0] == to[0]) if n == 1 else (source == to).all():
                discrete_state.get_mutable_value(index)[2 * n + 1] = t
                continue
            ramp = self._settled(ramp, n, source, t)
            ramp[2 * n + 1] = t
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
        (for a ramped parameter, where its ramp toward that source is at the Context's
        time; see the module docstring)."""
        if name in self._ramps:
            out = {}
            self._ramp_values(context, out)
            return out[name]
        return self._source(context, name)

    def values(self, context) -> dict[str, np.ndarray]:
        """Every parameter's value in effect (name → array), as :meth:`get` gives them
        (read-only arrays)."""
        out = dict(self._unramped_values.Eval(context))
        if self._ramps:
            self._ramp_values(context, out)
        return out

    def get_stored(self, context, name: str) -> np.ndarray:
        """The stored parameter value (ignoring any connected port), a copy."""
        self._spec(name)
        return context.get_numeric_parameter(self._index[name]).get_value().copy()

    def set(self, context, name: str, value) -> None:
        """Checks and stores a parameter value (a scalar is broadcast to its size).

        A ramped parameter whose port is not connected starts its ramp at once: from
        the value in effect at the Context's time to ``value``, over the transition
        time (the same value again leaves a running ramp as it is). With its port
        connected the stored value changes, and the port's value stays in effect.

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
        if name in self._ramps and not (name in self.ports and self.ports[name].HasValue(context)):
            self._start_ramp(context, name, array)
        context.get_mutable_numeric_parameter(self._index[name]).SetFromVector(array)

    def _start_ramp(self, context, name: str, target: np.ndarray) -> None:
        """Registers a change of stored ramped parameter ``name`` to ``target`` (checked)
        at the Context's time (before the stored value changes)."""
        index = self._ramps[name]
        n = self.specs[name].size
        t = context.get_time()
        stored = context.get_numeric_parameter(self._index[name]).get_value()
        registered = context.get_discrete_state(index).get_value()
        ramp = self._settled(registered, n, stored, t)
        if (ramp[n : 2 * n] != target).any():
            here = _smooth(ramp, n, t, self.transition_time)
            ramp = np.concatenate([here, target, [t, ramp[2 * n + 1]]])
        elif ramp is registered:
            return  # the same target again: the running ramp goes on
        context.get_mutable_discrete_state(index).SetFromVector(ramp)

    def describe(self) -> list[str]:
        """One line per parameter: name, size, unit, port, doc (for docs and errors)."""
        lines = []
        for s in self.specs.values():
            port = ", input port" if s.port else ""
            lines.append(f"{s.name} ({s.size}, {s.unit}{port}): {s.doc}")
        return lines

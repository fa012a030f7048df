"""The shared base of the trajectory systems: waypoints, timing, time origin and termination.

A trajectory system is a client that feeds a task's ``reference`` input port
([value; rate; acceleration]; the value kinds are in
:mod:`ocra_drake.trajectories.spaces`) and, through its ``active`` output, may
switch the task off at the end. :class:`WaypointTrajectory` holds what every kind
shares (:class:`TrajectoryOptions`: the segments' durations or limits, the start
time or start input, relative waypoints, the :class:`Termination` strategy); a
kind supplies its legs (:class:`SegmentLeg`). The rules (timing from limits, the
time origin, starting from an input, each termination) are described in
``docs/trajectories.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.trajectories.spaces import Sample, ValueSpace, make_space

#: Peak |σ̇| and |σ̈| of the rest-to-rest minimum-jerk profile (unit move, unit time).
MINIMUM_JERK_PEAK_VELOCITY = 1.875
MINIMUM_JERK_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)


class Termination(str, Enum):
    """What a trajectory does at its end (OCRA's termination strategies)."""

    STOP = "stop"
    STOP_AND_DEACTIVATE = "stop_and_deactivate"
    WAIT = "wait"
    WAIT_AND_DEACTIVATE = "wait_and_deactivate"
    REVERSE = "reverse"
    REVERSE_AND_STOP = "reverse_and_stop"
    REVERSE_AND_DEACTIVATE = "reverse_and_deactivate"
    BACK_AND_FORTH = "back_and_forth"
    CYCLE = "cycle"

    @property
    def deactivates(self) -> bool:
        """Whether ``active`` drops to 0 at the end."""
        return self in _DEACTIVATING

    @property
    def reverses(self) -> bool:
        """Whether the trajectory comes back to the first waypoint once before ending."""
        return self in _REVERSING

    @property
    def periodic(self) -> bool:
        """Whether it never ends."""
        return self in (Termination.BACK_AND_FORTH, Termination.CYCLE)

    @property
    def accepts_new_waypoints_at_end(self) -> bool:
        """Whether it waits for new waypoints once finished (else it has stopped)."""
        return self in (Termination.WAIT, Termination.WAIT_AND_DEACTIVATE, Termination.REVERSE)


_DEACTIVATING = {
    Termination.STOP_AND_DEACTIVATE,
    Termination.WAIT_AND_DEACTIVATE,
    Termination.REVERSE_AND_DEACTIVATE,
}
_REVERSING = {Termination.REVERSE, Termination.REVERSE_AND_STOP, Termination.REVERSE_AND_DEACTIVATE}


def parse_termination(owner: str, termination) -> Termination:
    try:
        return Termination(termination)
    except ValueError:
        raise InvalidInputError(
            f"{owner}: termination={termination!r}: valid strategies are "
            f"{[t.value for t in Termination]}"
        ) from None


def positive_values(owner: str, name: str, value, size: int | None = None):
    """None, or a checked array of finite values > 0: a scalar (shape ()) or ``size`` of them
    (any length when size is None)."""
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {name}={value!r}: expected numbers > 0") from None
    shape_ok = array.ndim == 0 or (
        array.ndim == 1 and array.size > 0 and (size is None or array.size == size)
    )
    if not shape_ok:
        expected = "a scalar or a non-empty list" if size is None else f"a scalar or {size} values"
        raise InvalidInputError(f"{owner}: {name}={value!r}: expected {expected}")
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InvalidInputError(f"{owner}: {name}={value!r}: every value must be finite and > 0")
    return array


# ----- legs: one pass through a waypoint sequence ---------------------------------------------
class Leg:
    """One pass through a sequence of waypoints, from rest at t = 0 to t = :attr:`duration`.

    Attributes:
        space: The value kind.
        duration: s (0 for a leg that does not move).
        waypoint_times: Leg time at which each waypoint is reached, s
            (waypoints repeated with no time between them are merged).
    """

    space: ValueSpace
    duration: float
    waypoint_times: np.ndarray

    def evaluate(self, t: float) -> Sample:
        """The sample at leg time t, 0 ≤ t ≤ duration."""
        raise NotImplementedError


class SegmentLeg(Leg):
    """Consecutive segments W_k ⊕ c_k(τ), τ ∈ [0, T_k], each along its geodesic.

    The waypoint values are chained (each quaternion is the previous one
    moved by the segment, so the output quaternion is continuous) and
    segments of zero duration are dropped. Subclasses implement
    :meth:`tangent`, the displacement c_k(τ) and its two derivatives.

    Attributes:
        bases: The chained waypoint values, one per kept segment plus the last.
        displacements: d_k = W_{k+1} ⊖ W_k (rate units), one per segment.
        durations: T_k, s.
        knots: Segment start times [0, T_0, T_0 + T_1, ...], s.
    """

    def __init__(self, space: ValueSpace, values: list[np.ndarray], durations):
        self.space = space
        bases = [values[0]]
        displacements = []
        kept = []
        for k in range(len(values) - 1):
            if durations[k] <= 0:
                continue
            d = space.difference(bases[-1], values[k + 1])
            displacements.append(d)
            kept.append(float(durations[k]))
            bases.append(space.plus(bases[-1], d))
        self.bases = bases
        self.displacements = displacements
        self.durations = np.array(kept)
        self.knots = np.concatenate([[0.0], np.cumsum(self.durations)])
        self.duration = float(self.knots[-1])
        self.waypoint_times = self.knots

    def tangent(self, k: int, tau: float):
        """(c, ċ, c̈) of segment k at τ ∈ [0, T_k]."""
        raise NotImplementedError

    def segment_at(self, t: float) -> tuple[int, float]:
        """(k, τ): the segment at leg time t and the time into it."""
        k = int(np.searchsorted(self.knots, t, side="right")) - 1
        k = min(max(k, 0), len(self.durations) - 1)
        return k, min(max(t - self.knots[k], 0.0), self.durations[k])

    def evaluate(self, t):
        if not self.displacements:
            zero = np.zeros(self.space.rate_size)
            return Sample(self.bases[0], zero, zero.copy())
        k, tau = self.segment_at(t)
        c, cdot, cddot = self.tangent(k, tau)
        return self.space.kinematics(self.bases[k], c, cdot, cddot)


def _flip_quaternion(value: np.ndarray) -> np.ndarray:
    """The same rotation with the other quaternion sign (the last four entries)."""
    flipped = value.copy()
    flipped[-4:] *= -1.0
    return flipped


class Plan:
    """A leg, a termination strategy and a start time: the sample at any simulation time.

    Immutable (it lives in the system's abstract state; copying a Context
    shares it).
    """

    def __init__(self, leg: Leg, termination: Termination, t0: float):
        self.leg = leg
        self.termination = termination
        self.t0 = float(t0)
        space = leg.space
        # A closed (cycle) leg over rotations may end on −q₀: flip every other period.
        self._flip_odd_periods = False
        if termination is Termination.CYCLE and space.name in ("orientation", "pose"):
            start = leg.evaluate(0.0).value[-4:]
            end = leg.evaluate(leg.duration).value[-4:]
            self._flip_odd_periods = bool(start @ end < 0)

    def __deepcopy__(self, memo):
        return self

    @property
    def duration(self) -> float:
        """Time from the start to the end (inf when periodic and moving), s."""
        T = self.leg.duration
        if self.termination.periodic:
            return math.inf if T > 0 else 0.0
        return 2.0 * T if self.termination.reverses else T

    @property
    def end_time(self) -> float:
        """Simulation time of the end, s."""
        return self.t0 + self.duration

    def finished(self, t: float) -> bool:
        return t >= self.end_time

    def active(self, t: float) -> bool:
        return not (self.termination.deactivates and self.finished(t))

    def evaluate(self, t: float) -> Sample:
        leg, T = self.leg, self.leg.duration
        tau = t - self.t0
        if tau <= 0.0 or T <= 0.0:
            return leg.evaluate(0.0).at_rest()
        termination = self.termination
        if termination is Termination.CYCLE:
            period = math.floor(tau / T)
            sample = leg.evaluate(tau - period * T)
            if self._flip_odd_periods and period % 2:
                sample = sample._replace(value=_flip_quaternion(sample.value))
            return sample
        if termination is Termination.BACK_AND_FORTH:
            tau = math.fmod(tau, 2.0 * T)
        elif not termination.reverses and tau >= T:
            return leg.evaluate(T).at_rest()
        elif tau >= 2.0 * T:
            return leg.evaluate(0.0).at_rest()
        if tau <= T:
            return leg.evaluate(tau)
        backward = leg.evaluate(2.0 * T - tau)
        return backward._replace(rate=-backward.rate)


class _Unplanned:
    """The abstract state, before initialization, of a trajectory that starts from its input."""

    def __deepcopy__(self, memo):
        return self


_UNPLANNED = _Unplanned()


# ----- the options every kind shares -----------------------------------------------------------
@dataclass(frozen=True)
class TrajectoryOptions:
    """What every waypoint trajectory takes besides its waypoints and its kind's own options.

    Attributes:
        kind: The value kind: "vector", "orientation" or "pose"
            (:mod:`~ocra_drake.trajectories.spaces`).
        durations: Segment duration(s), s: one for all segments or one per
            segment; None to time them by the limits.
        max_velocity: Per rate coordinate (or one for all) speed limit, m/s or
            rad/s, to time the segments.
        max_acceleration: Per rate coordinate (or one for all) acceleration
            limit, m/s² or rad/s².
        termination: A :class:`Termination` or its value.
        start_time: Absolute start time, s; None to start when the Simulator
            initializes.
        start_from_input: Read the first waypoint from the ``start`` input port
            at initialization; the waypoints are then the ones after it.
        relative: With ``start_from_input``: whether the waypoints are offsets
            from the start value, one flag for all or one per waypoint.
    """

    kind: str = "vector"
    durations: object = None
    max_velocity: object = None
    max_acceleration: object = None
    termination: Termination | str = Termination.STOP
    start_time: float | None = None
    start_from_input: bool = False
    relative: object = False

    @classmethod
    def merged(cls, owner: str, options: TrajectoryOptions | None, fields: dict):
        """``options`` (or the defaults) with ``fields`` over them.

        Raises:
            TypeError: for a name that is not a field, naming the fields.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(fields) - set(names))
        if unknown:
            raise TypeError(
                f"{owner}() got unexpected keyword arguments {unknown}: it takes waypoints, "
                f"options, its own options and the fields of TrajectoryOptions {names}"
            )
        return dataclasses.replace(options or cls(), **fields)


# ----- the system ------------------------------------------------------------------------------
class WaypointTrajectory(LeafSystem):
    """Base of the waypoint trajectory systems (see the module documentation).

    .. pydrake_system::

        name: WaypointTrajectory
        input_ports:
        - start (with start_from_input=True)
        output_ports:
        - reference
        - active

    - ``start``: the first waypoint, read once at initialization (only with
      ``start_from_input=True``).
    - ``reference``: [value; rate; acceleration] of the kind, for a task's
      ``reference`` input port.
    - ``active``: 1, or 0 once a ``*_and_deactivate`` strategy has ended,
      for a task's ``active`` input port.

    Subclasses implement :meth:`make_leg` and may override
    :meth:`check_timing` and :meth:`limit_duration`; their own options are
    set before calling this constructor.

    Args:
        waypoints: Sequence of at least two values of the kind (with
            ``start_from_input``: the ones after the start, at least one, which
            may be partial (NaN entries) and relative).
        options: What every kind takes (:class:`TrajectoryOptions`).
        **shared: Fields of :class:`TrajectoryOptions` given one by one instead
            (or over ``options``).

    Raises:
        InvalidInputError: for empty or mis-sized waypoints, NaN or inf,
            non-positive durations or limits, or a bad combination.
        TypeError: for a keyword that is neither a field of
            :class:`TrajectoryOptions` nor one of the kind's own options.
    """

    def __init__(self, *, waypoints, options: TrajectoryOptions | None = None, **shared):
        super().__init__()
        owner = type(self).__name__
        self._owner = owner
        options = TrajectoryOptions.merged(owner, options, shared)
        self.options = options
        kind, durations, relative = options.kind, options.durations, options.relative
        termination, start_time = options.termination, options.start_time
        max_velocity, max_acceleration = options.max_velocity, options.max_acceleration
        start_from_input = options.start_from_input
        self.start_from_input = bool(start_from_input)
        waypoints = self._waypoint_list(waypoints, minimum=1 if start_from_input else 2)
        space = make_space(owner, kind, waypoints[0])
        self.space = space
        self.kind = space.name
        if start_from_input:
            values = [
                space.parse_partial(owner, f"waypoints[{k}]", w) for k, w in enumerate(waypoints)
            ]
        else:
            values = self._parse_waypoints(waypoints)
        self.relative = self._relative_flags(relative, len(values))
        self.termination = parse_termination(owner, termination)
        self._durations = positive_values(owner, "durations", durations)
        self.max_velocity = positive_values(owner, "max_velocity", max_velocity, space.rate_size)
        self.max_acceleration = positive_values(
            owner, "max_acceleration", max_acceleration, space.rate_size
        )
        if start_time is not None and not (
            isinstance(start_time, (int, float)) and math.isfinite(start_time)
        ):
            raise InvalidInputError(f"{owner}: start_time={start_time!r}: a finite time in s")
        self.start_time = start_time
        self.value_size = space.value_size
        self.rate_size = space.rate_size
        self.reference_size = space.value_size + 2 * space.rate_size
        self.check_timing(self._durations)
        self.check_options()
        self.start_input = None
        if start_from_input:
            self._given_values = values
            if self._durations is not None:  # the count is known: check it now
                count = len(values) + 1 + (1 if self._closed else 0)  # the start, a closing one
                self.segment_durations([None] * count, self._durations)
            plan = None
            self.start_input = self.DeclareVectorInputPort("start", space.value_size)
        else:
            plan = self.make_plan(
                values, self._durations, 0.0 if start_time is None else start_time
            )
        self.default_plan = plan
        self._plan_index = self.DeclareAbstractState(
            AbstractValue.Make(_UNPLANNED if plan is None else plan)
        )
        self.reference_output = self.DeclareVectorOutputPort(
            "reference", self.reference_size, self._calc_reference
        )
        self.active_output = self.DeclareVectorOutputPort("active", 1, self._calc_active)
        if start_time is None or start_from_input:
            self.DeclareInitializationUnrestrictedUpdateEvent(self._start)

    # ----- input checks ----------------------------------------------------------------------
    def _waypoint_list(self, waypoints, minimum: int) -> list:
        owner = self._owner
        if isinstance(waypoints, np.ndarray):
            waypoints = list(waypoints) if waypoints.ndim == 2 else [waypoints]
        try:
            waypoints = list(waypoints)
        except TypeError:
            raise InvalidInputError(
                f"{owner}: waypoints={waypoints!r}: expected a sequence of waypoints"
            ) from None
        if len(waypoints) < minimum:
            need = "at least two waypoints (start and goal)" if minimum == 2 else "a waypoint"
            raise InvalidInputError(f"{owner}: waypoints={waypoints!r}: give {need}")
        return waypoints

    def _relative_flags(self, relative, count: int) -> tuple[bool, ...]:
        flags = np.atleast_1d(np.asarray(relative, dtype=object))
        if (
            flags.ndim != 1
            or flags.size not in (1, count)
            or not all(isinstance(f, (bool, np.bool_)) for f in flags)
        ):
            raise InvalidInputError(
                f"{self._owner}: relative={relative!r}: expected True or False, or one flag "
                f"per waypoint ({count})"
            )
        flags = tuple(bool(f) for f in np.broadcast_to(flags, (count,)))
        if any(flags) and not self.start_from_input:
            raise InvalidInputError(
                f"{self._owner}: relative={relative!r}: relative waypoints are offsets from "
                f"the start value: give start_from_input=True (and connect the start input)"
            )
        return flags

    def _parse_waypoints(self, waypoints, first: int = 0) -> list[np.ndarray]:
        return [
            self.space.parse(self._owner, f"waypoints[{k + first}]", w)
            for k, w in enumerate(waypoints)
        ]

    def check_timing(self, durations) -> None:
        """Refuses a timing rule this kind cannot honor. Default: durations, or at
        least one limit, not both."""
        limits = self.max_velocity is not None or self.max_acceleration is not None
        if durations is not None and limits:
            raise InvalidInputError(
                f"{self._owner}: give durations or limits (max_velocity, max_acceleration), "
                f"not both (durations={durations!r})"
            )
        if durations is None and not limits:
            raise InvalidInputError(
                f"{self._owner}: give durations, or max_velocity and/or max_acceleration"
            )

    def check_options(self) -> None:
        """Checks a subclass's own options (the space is known)."""

    # ----- timing ----------------------------------------------------------------------------
    def limit_duration(self, displacement: np.ndarray) -> float:
        """The duration of a segment from the limits (default: rest-to-rest minimum jerk)."""
        d = np.abs(displacement)
        duration = 0.0
        if self.max_velocity is not None:
            duration = max(
                duration, float(np.max(MINIMUM_JERK_PEAK_VELOCITY * d / self.max_velocity))
            )
        if self.max_acceleration is not None:
            ratio = MINIMUM_JERK_PEAK_ACCELERATION * d / self.max_acceleration
            duration = max(duration, float(np.sqrt(np.max(ratio))))
        return duration

    def segment_durations(self, values: list[np.ndarray], durations) -> np.ndarray:
        """One duration per segment of ``values``: the given ones or from the limits."""
        n = len(values) - 1
        if durations is None:
            space = self.space
            return np.array(
                [self.limit_duration(space.difference(values[k], values[k + 1])) for k in range(n)]
            )
        if durations.ndim == 0:
            return np.full(n, float(durations))
        if durations.size != n:
            closing = " (cycle: including the closing segment, last)" if self._closed else ""
            raise InvalidInputError(
                f"{self._owner}: durations={durations.tolist()!r}: expected one duration for all "
                f"segments or {n}, one per segment{closing}"
            )
        return durations.astype(float)

    @property
    def _closed(self) -> bool:
        return self.termination is Termination.CYCLE

    def make_leg(self, values: list[np.ndarray], durations) -> Leg:
        """The leg through ``values`` (the closing waypoint included for a cycle)."""
        raise NotImplementedError

    def make_plan(self, values: list[np.ndarray], durations, t0: float) -> Plan:
        if self._closed:
            values = [*values, values[0]]
        return Plan(self.make_leg(values, durations), self.termination, t0)

    def set_label(self, label: str) -> None:
        """Names this trajectory in the messages of the errors found later (at
        initialization, in :meth:`set_waypoints`), e.g. with the task-set file and line
        it was read from; the default is the class name."""
        self._owner = str(label)

    # ----- context ---------------------------------------------------------------------------
    def _plan_from_start(self, context, t0: float) -> Plan:
        """The plan from the ``start`` input's value through the given waypoints."""
        if not self.start_input.HasValue(context):
            raise InvalidInputError(
                f"{self._owner} {self.get_name()!r}: its 'start' input port (the first "
                f"waypoint) is not connected"
            )
        start = self.space.parse(self._owner, "input port 'start'", self.start_input.Eval(context))
        space = self.space
        values = [
            start,
            *(
                space.resolve(start, value, relative)
                for value, relative in zip(self._given_values, self.relative, strict=True)
            ),
        ]
        return self.make_plan(values, self._durations, t0)

    def _start(self, context, state) -> EventStatus:
        t0 = context.get_time() if self.start_time is None else self.start_time
        if self.start_from_input:
            started = self._plan_from_start(context, t0)
        else:
            plan = context.get_abstract_state(self._plan_index).get_value()
            started = Plan(plan.leg, plan.termination, t0)
        state.get_mutable_abstract_state(self._plan_index).set_value(started)
        return EventStatus.Succeeded()

    def plan(self, context) -> Plan:
        """The plan in effect in this context (its leg, start time and end)."""
        plan = context.get_abstract_state(self._plan_index).get_value()
        if isinstance(plan, _Unplanned):  # not initialized: the plan from the input as it is
            return self._plan_from_start(
                context, 0.0 if self.start_time is None else self.start_time
            )
        return plan

    def sample(self, context) -> Sample:
        """The trajectory's value, rate, acceleration (and variance) at the context time."""
        return self.plan(context).evaluate(context.get_time())

    def end_time(self, context) -> float:
        """Simulation time at which the trajectory ends (inf when periodic), s."""
        return self.plan(context).end_time

    @property
    def duration(self) -> float:
        """Duration of the default plan, start to end (inf when periodic), s.

        Raises:
            InvalidInputError: with ``start_from_input`` (the plan is made at
                initialization: use :meth:`end_time`).
        """
        if self.default_plan is None:
            raise InvalidInputError(
                f"{self._owner}: a trajectory that starts from its 'start' input is planned at "
                f"initialization: read end_time(context) instead of duration"
            )
        return self.default_plan.duration

    def set_waypoints(self, context, waypoints, *, durations=None) -> None:
        """Starts a new pass from the current reference value through ``waypoints``.

        As OCRA's ``TrajectoryThread::setTrajectoryWaypoints`` without a
        starting waypoint: the current value (at rest) is prepended and the
        new plan starts at the context time. Call it on this system's
        context (e.g. between ``Simulator.AdvanceTo`` calls).

        Args:
            context: This system's (mutable) context.
            waypoints: One or more values of the kind.
            durations: As in the constructor; None reuses the constructor's
                rule (a single duration or the limits).

        Raises:
            InvalidInputError: for bad waypoints or durations, or when a
                stopping strategy (``stop``, ``reverse_and_stop``, ...) has
                already ended.
        """
        plan = self.plan(context)
        now = context.get_time()
        termination = self.termination
        if plan.finished(now) and not termination.accepts_new_waypoints_at_end:
            raise InvalidInputError(
                f"{self._owner}: termination {termination.value!r} stopped at "
                f"t={plan.end_time:g} s: it takes no new waypoints at t={now:g} s (use 'wait', "
                f"'wait_and_deactivate' or 'reverse' to wait for new waypoints)"
            )
        values = self._parse_waypoints(self._waypoint_list(waypoints, minimum=1), first=0)
        given = positive_values(self._owner, "durations", durations)
        if given is None:
            if self._durations is not None and self._durations.ndim == 1:
                raise InvalidInputError(
                    f"{self._owner}: this trajectory was given one duration per segment: give "
                    f"durations= for the new waypoints"
                )
            given = self._durations
        current = plan.evaluate(now).value
        new_plan = self.make_plan([current, *values], given, now)
        context.get_mutable_abstract_state(self._plan_index).set_value(new_plan)

    # ----- outputs ---------------------------------------------------------------------------
    def _calc_reference(self, context, output) -> None:
        sample = self.sample(context)
        output.SetFromVector(np.concatenate([sample.value, sample.rate, sample.acceleration]))

    def _calc_active(self, context, output) -> None:
        plan = self.plan(context)
        output.SetFromVector([1.0 if plan.active(context.get_time()) else 0.0])

"""The base classes of every task: configuration, term and system.

A task has three parts, each in its type's module:

- a **configuration** (:class:`TaskConfig` or :class:`ServoTaskConfig`), a
  frozen dataclass checked when made;
- a **term** (:class:`TaskTerm`), the task's mathematics as a plain object
  evaluated on a :class:`~ocra_drake.model.RobotState` without a Diagram:
  its error, Jacobian, drift and control law, and the
  :class:`~ocra_drake.terms.Objective` it adds to the QP;
- a **system** (:class:`TaskSystem`), the thin Drake adapter that owns the
  ports, the run-time parameters and the held reference.

Acceleration tasks (:class:`AccelerationTerm`) minimize ‖J ν̇ + J̇ν − ξ̈_des‖²
with OCRA's PD law (seed eq. 1)

    ξ̈_des = ξ̈_ref + Kp ε + Kd ε̇,     ε = ξ_ref − ξ,

where Kd defaults to 2√Kp (critical damping).

Reference: a task's ``reference`` input port carries [ξ_ref; ξ̇_ref; ξ̈_ref]
(sizes given by the term). When it is not connected, the task tracks the
reference it latched at initialization (a Drake initialization event): its
desired value, or else its own value at the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from ocra_drake.config import MAX_WEIGHT, EntryConfig, config_of, rows_of
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import Requirements, RobotModel, RobotState
from ocra_drake.parameters import (
    DEFAULT_TRANSITION_TIME,
    ParameterSpec,
    RuntimeParameters,
    check_flag,
    check_nonnegative,
    check_nonnegative_or_nan,
)
from ocra_drake.registry import DEFAULT_PERIOD
from ocra_drake.terms import DV, KernelEntry, Objective, TaskCommand, pack_servo, servo_inputs

_AXES = "XYZ"


# ----- configurations --------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class TaskConfig(EntryConfig):
    """Fields of every task.

    Attributes:
        weight: Task weight, scalar or one per row (dimensionless, ≥ 0).
        hierarchy_level: Priority level, 0 the highest (used by hierarchical
            controllers; the weighted controller sums every level).
        active: Whether the task is active at the start.
        transition_time: How long activating or deactivating the task takes to
            come into full effect, s: its weight fades in or out along a
            smooth step (0: at once, as in OCRA). Weight changes themselves
            act at once (a client driving the weight port shapes them). See
            :mod:`ocra_drake.parameters`.
    """

    weight: float | tuple[float, ...] = 1.0
    hierarchy_level: int = 0
    active: bool = True
    transition_time: float = DEFAULT_TRANSITION_TIME

    def validate(self) -> None:
        super().validate()
        self.normalize_rows("weight", maximum=MAX_WEIGHT)
        self.normalize_rows("transition_time", maximum=60.0, unit="s")
        if np.ndim(self.transition_time):
            raise self.fail("transition_time", "transition_time is one number of seconds")
        level = self.hierarchy_level
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level < 0:
            raise self.fail(
                "hierarchy_level", f"hierarchy_level={level!r}: expected an integer >= 0"
            )
        self._set("hierarchy_level", int(level))
        self._set("active", bool(self.active))

    @classmethod
    def spec_fields(cls, spec) -> dict:
        """The fields every task reads from a parsed task-set entry."""
        return {
            "name": spec.name,
            "source": spec.source,
            "lines": dict(spec.lines),
            **spec.params,
        }

    @classmethod
    def from_spec(cls, spec):
        """The configuration of a parsed task-set entry (a
        :class:`~ocra_drake.taskset.spec.TaskSpec`)."""
        return cls(**cls.spec_fields(spec))

    @classmethod
    def joint_list_fields(cls, spec) -> dict:
        """:meth:`spec_fields` and those of a task on listed joints: ``joints``, and
        ``weights`` and ``desired`` (one value per listed joint) when the entry gives them."""
        fields = cls.spec_fields(spec)
        fields["joints"] = tuple(spec.joints)
        if spec.joint_weights is not None:
            fields["weights"] = spec.joint_weights
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
        return fields


@dataclass(frozen=True, kw_only=True)
class ServoTaskConfig(TaskConfig):
    """A task with a PD law.

    Attributes:
        kp: Proportional gain, scalar or one per row, 1/s² (required).
        kd: Derivative gain, scalar or one per row, 1/s; None for 2√kp.
    """

    kp: float | tuple[float, ...] | None = None
    kd: float | tuple[float, ...] | None = None

    def validate(self) -> None:
        super().validate()
        self.normalize_rows("kp", unit="1/s²")
        self.normalize_rows("kd", allow_none=True, unit="1/s")


def parse_axes(config: EntryConfig, field_name: str = "axes") -> np.ndarray:
    """Row indices of an axes field such as "XZ" (None → all three); stores it upper-case."""
    axes = getattr(config, field_name)
    if axes is None:
        return np.arange(3)
    letters = axes.upper() if isinstance(axes, str) else None
    if not letters or any(c not in _AXES for c in letters) or len(set(letters)) != len(letters):
        raise config.fail(
            field_name, f"{field_name}={axes!r}: expected a non-empty subset of 'XYZ'"
        )
    config._set(field_name, "".join(c for c in _AXES if c in letters))
    return np.array(sorted(_AXES.index(c) for c in letters), dtype=int)


def default_kd(kp: np.ndarray) -> np.ndarray:
    """OCRA's default derivative gain, 2√kp (critical damping)."""
    return 2.0 * np.sqrt(kp)


# ----- gain stability at the control period ---------------------------------------------------
#: Gains that turn unstable when multiplied by less than this factor are warned about.
GAIN_MARGIN_WARNING = 2.0


class GainStabilityWarning(UserWarning):
    """A task's PD gains are close to (or past) the stability edge at the control period."""


def pd_loop_radius(kp: float, kd: float, period: float) -> float:
    """Spectral radius of a PD-servoed task's error loop sampled at ``period`` with one
    period of delay.

    The model: a task whose acceleration the QP achieves, ë = u, with u held
    over each period T (zero-order hold) and computed from the state measured
    one period earlier (the controller's torques are sent at the next tick):
    u_k = −kp e_(k−1) − kd ė_(k−1). Exactly discretized, with x_k = [e_k; ė_k],
    x_(k+1) = A x_k + B u_k, A = [[1, T], [0, 1]], B = [T²/2; T], so that
    [x_(k+1); x_k] = [[A, −B K], [I, 0]] [x_k; x_(k−1)], K = [kp, kd]. The loop is
    stable when the radius of that 4 × 4 matrix is below 1 (it is 1 for kp = 0,
    where the error does not grow but is not corrected either). In the
    dimensionless gains a = kp T², b = kd T: with critical damping (kd = 2√kp)
    the loop is stable for a < 0.18 (kp < 1.8e5 1/s² at 1 kHz), and b < 1 is
    needed whatever kp.
    """
    T = float(period)
    A = np.array([[1.0, T], [0.0, 1.0]])
    B = np.array([[0.5 * T * T], [T]])
    K = np.array([[float(kp), float(kd)]])
    M = np.block([[A, -B @ K], [np.eye(2), np.zeros((2, 2))]])
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def pd_gain_margin(kp: float, kd: float, period: float) -> float:
    """The largest factor g such that the gains g·kp, g·kd keep :func:`pd_loop_radius` ≤ 1
    (inf when no factor up to 1e12 turns the loop unstable; < 1 for unstable gains)."""

    def stable(g: float) -> bool:
        return pd_loop_radius(g * kp, g * kd, period) <= 1.0 + 1e-9

    if kp == 0 and kd == 0:
        return math.inf
    low, high = 0.0, 1.0
    while stable(high):
        low, high = high, high * 2.0
        if high > 1e12:
            return math.inf
    for _ in range(50):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def check_gain_stability(config: ServoTaskConfig, period: float) -> list[str]:
    """Checks a servo task's gains against the control period (:func:`pd_loop_radius`).

    Each row's (kp, kd) (kd default 2√kp) is checked: gains whose loop is
    unstable at this period are refused; gains that a factor
    :data:`GAIN_MARGIN_WARNING` would make unstable are warned about. A bound
    that depends on the period cannot be checked by the configuration alone:
    the task-set validator calls this with the control rate it is given, the
    controller with its period (as a warning). The model assumes the QP
    achieves the task's acceleration; a low-weight task achieves less, so the
    check is conservative.

    Returns:
        Warnings, as ``FILE:LINE: warning: task 'NAME': ...`` when the task was read
        from a file.

    Raises:
        ConfigError: for gains unstable at ``period``, naming the task, line,
            gains, their margin and the valid range.
    """
    kp = np.atleast_1d(np.asarray(config.kp, dtype=float))
    kd = default_kd(kp) if config.kd is None else np.atleast_1d(np.asarray(config.kd, dtype=float))
    kp, kd = np.broadcast_arrays(kp, kd)
    rate = 1.0 / period
    warnings = []
    for row, (p, d) in enumerate(zip(kp.tolist(), kd.tolist(), strict=True)):
        margin = pd_gain_margin(p, d, period)
        which = f" (row {row})" if kp.size > 1 else ""
        ranges = (
            f"at {rate:g} Hz with one period of delay, stable gains need kd < {rate:g} 1/s "
            f"(kd·T < 1) and, with kd = 2√kp, kp < {0.18 * rate * rate:.3g} 1/s² "
            "(kp·T² < 0.18)"
        )
        if margin < 1.0:
            raise config.fail(
                "kp",
                f"kp={p:g}, kd={d:g}{which}: unstable at the control period {period:g} s "
                f"(the loop is stable only up to {margin:.3g} times these gains); {ranges}",
            )
        if margin < GAIN_MARGIN_WARNING:
            message = (
                f"kp={p:g}, kd={d:g}{which}: close to the stability edge at the control "
                f"period {period:g} s (unstable beyond {margin:.3g} times these gains); {ranges}"
            )
            source = config.source
            if source is not None:
                line = config.lines.get("kp", source.line)
                message = f"{source.file}:{line}: warning: task {config.name!r}: {message}"
            else:
                message = f"warning: task {config.name!r}: {message}"
            warnings.append(message)
    return warnings


# ----- terms -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class TaskKinematics:
    """The current value of a task and its first-order terms.

    Attributes:
        value: The task value ξ: a position (3,) in m, a rotation matrix
            (3, 3), joint positions (n,) in rad, ...
        velocity: (m,) task velocity J ν (rows selected).
        J: (m, nv) Jacobian with respect to ν.
        Jdot_v: (m,) drift J̇ν.
    """

    value: np.ndarray
    velocity: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


class TaskTerm:
    """The mathematics of one task, evaluated on a robot state (no Diagram).

    Subclasses set :attr:`num_rows`, :attr:`reference_size` and
    :attr:`requirements` in their constructor and implement
    :meth:`objective`, :meth:`error` and :meth:`initial_reference`.

    Args:
        config: The task's configuration.
        model: The robot model.
        build: What the server knows while building (period, contacts), or
            None outside a controller.
    """

    num_rows: int
    reference_size: int
    #: What the term reads from the robot state (set by subclasses).
    requirements: Requirements = Requirements()

    def __init__(self, config: TaskConfig, model: RobotModel, build=None):
        self.config = config
        self.model = model
        self.level = config.hierarchy_level

    # ----- run-time parameters ---------------------------------------------------------------
    def parameter_specs(self) -> list[ParameterSpec]:
        """The task's run-time parameters; weight and active can be driven by ports."""
        return [
            ParameterSpec(
                "weight",
                self.default_weight(),
                "-",
                check_nonnegative,
                port=True,
                doc="task weight, one per row",
            ),
            ParameterSpec(
                "active",
                np.array([1.0 if self.config.active else 0.0]),
                "-",
                check_flag,
                port=True,
                doc="1 active, 0 inactive (the weight is multiplied by it)",
                ramp=True,
            ),
        ]

    def default_weight(self) -> np.ndarray:
        """The initial per-row weight (the configuration's weight, broadcast)."""
        return rows_of(self.config.weight, self.num_rows)

    # ----- to implement ----------------------------------------------------------------------
    def initial_reference(self, state: RobotState) -> np.ndarray:
        """The reference [value; rate; acceleration] held when no port drives the task."""
        raise NotImplementedError

    def objective(self, state: RobotState, reference: np.ndarray, params) -> Objective:
        """This tick's objective, given the run-time parameter values (name → array)."""
        raise NotImplementedError

    def error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        """The task error (m,) for logging and reports (m, rad, N or N·m)."""
        raise NotImplementedError

    def kernel_entry(self):
        """This term's part of the compiled assembly
        (:class:`~ocra_drake.terms.KernelEntry`), or None: the task then
        runs through :meth:`objective` (the kernel implements the same rows)."""
        return None

    # ----- helpers ---------------------------------------------------------------------------
    def make_objective(self, A: dict, b: np.ndarray, params, selection=None) -> Objective:
        active = float(params["active"][0])
        return Objective(
            name=self.config.name,
            A=A,
            b=b,
            weight=params["weight"] * active,
            level=self.level,
            active=active > 0.0,
            selection=selection,
        )

    def check_reference(self, reference: np.ndarray) -> None:
        if reference.shape != (self.reference_size,) or not np.all(np.isfinite(reference)):
            raise InvalidInputError(
                f"task {self.config.name!r}: input port 'reference' = {reference!r}: expected "
                f"{self.reference_size} finite values"
            )


class AccelerationTerm(TaskTerm):
    """A task on ν̇ with the PD law: ‖J ν̇ + J̇ν − (ξ̈_ref + Kp ε + Kd ε̇)‖².

    Subclasses set :attr:`value_size` (size of the reference value) and
    :attr:`rate_size` (size of its rate and acceleration) before calling
    this constructor, and implement :meth:`kinematics` and
    :meth:`error_terms`; :meth:`hold_value` and :meth:`resolve_desired` when
    the value is not a plain vector.
    """

    value_size: int
    rate_size: int

    def __init__(self, config: ServoTaskConfig, model: RobotModel, build=None):
        super().__init__(config, model, build)
        self.reference_size = self.value_size + 2 * self.rate_size

    def parameter_specs(self) -> list[ParameterSpec]:
        m = self.num_rows
        kd = np.full(m, np.nan) if self.config.kd is None else rows_of(self.config.kd, m)
        return [
            ParameterSpec(
                "kp", rows_of(self.config.kp, m), "1/s²", check_nonnegative, doc="stiffness"
            ),
            ParameterSpec("kd", kd, "1/s", check_nonnegative_or_nan, doc="damping (NaN: 2√kp)"),
            *super().parameter_specs(),
        ]

    # ----- to implement ----------------------------------------------------------------------
    def kinematics(self, state: RobotState) -> TaskKinematics:
        """The task value, velocity, Jacobian (m rows) and drift at this state."""
        raise NotImplementedError

    def error_terms(self, kinematics: TaskKinematics, reference: np.ndarray):
        """Returns (ε, ε̇, ξ̈_ref), each (m,), for the selected rows."""
        raise NotImplementedError

    def value_difference(self, value_a, value_b) -> np.ndarray:
        """The displacement from value_b to value_a, in the units and axes of the
        task velocity (all rows, before axis selection): ξ_a ⊖ ξ_b."""
        return np.asarray(value_a, dtype=float) - np.asarray(value_b, dtype=float)

    def hold_value(self, kinematics: TaskKinematics) -> np.ndarray:
        """The reference value that holds the task where it is."""
        return np.asarray(kinematics.value, dtype=float).copy()

    def resolve_desired(self, current: np.ndarray, desired: np.ndarray, relative: bool):
        """A configured desired value combined with the current one (NaN: keep current)."""
        if relative:
            return current + np.nan_to_num(desired, nan=0.0)
        return np.where(np.isnan(desired), current, desired)

    # ----- the law ---------------------------------------------------------------------------
    def split_reference(self, reference: np.ndarray):
        """Splits a reference vector into (value, rate, acceleration)."""
        n, r = self.value_size, self.rate_size
        return reference[:n], reference[n : n + r], reference[n + r :]

    def initial_reference(self, state: RobotState) -> np.ndarray:
        current = self.hold_value(self.kinematics(state))
        desired = getattr(self.config, "desired", None)
        if desired is not None:
            relative = bool(getattr(self.config, "desired_relative", False))
            current = self.resolve_desired(current, np.asarray(desired, dtype=float), relative)
        return np.concatenate([current, np.zeros(2 * self.rate_size)])

    def desired_acceleration(self, kinematics, reference, kp, kd) -> np.ndarray:
        """ξ̈_des = ξ̈_ref + Kp ε + Kd ε̇ (m,); a NaN kd means 2√kp."""
        e, edot, acc = self.error_terms(kinematics, reference)
        if np.isnan(kd).any():  # NaN: the default, 2√kp
            kd = np.where(np.isnan(kd), 2.0 * np.sqrt(kp), kd)
        return acc + kp * e + kd * edot

    #: For joint-space terms: the ν̇ index each row selects (see
    #: :attr:`~ocra_drake.terms.Objective.selection`); None otherwise.
    selection: np.ndarray | None = None

    def objective(self, state, reference, params) -> Objective:
        kin = self.kinematics(state)
        b = self.desired_acceleration(kin, reference, params["kp"], params["kd"]) - kin.Jdot_v
        return self.make_objective({DV: kin.J}, b, params, self.selection)

    def error(self, state, reference) -> np.ndarray:
        e, _, _ = self.error_terms(self.kinematics(state), reference)
        return e

    def kernel_entry(self):
        """Joint-space terms (a :attr:`selection`): the kernel's "joints_task"."""
        if self.selection is None:
            return None
        from_state = self.kinematics
        m = self.num_rows

        def pack(state, command, views):
            kin = from_state(state)
            views["q"][:] = kin.value
            views["v"][:] = kin.velocity
            pack_servo(command, views)

        return KernelEntry(
            "joints_task",
            {"q": m, "v": m, **servo_inputs(self)},
            {"vidx": [int(i) for i in self.selection]},
            pack,
        )


class PositionTerm(AccelerationTerm):
    """Base of the 3-D position terms (world axes) on a subset of axes.

    The reference is [p_ref (3) m; v_ref (3) m/s; a_ref (3) m/s²] whatever
    ``axes`` selects; subclasses implement :meth:`point_kinematics` (all
    three rows).
    """

    value_size = 3
    rate_size = 3

    def __init__(self, config, model, build=None):
        self.rows = parse_axes(config)
        self.num_rows = len(self.rows)
        self._all_rows = self.num_rows == 3
        super().__init__(config, model, build)

    def point_kinematics(self, state: RobotState):
        """(p (3,), v (3,), J (3, nv), J̇ν (3,)) of the controlled point."""
        raise NotImplementedError

    def kinematics(self, state):
        p, v, J, Jdot_v = self.point_kinematics(state)
        rows = self.rows
        if self._all_rows:
            return TaskKinematics(value=p, velocity=v, J=J, Jdot_v=Jdot_v)
        return TaskKinematics(value=p, velocity=v[rows], J=J[rows], Jdot_v=Jdot_v[rows])

    def kernel_entry(self):
        """The kernel's "point_task": p, v, J, J̇ν of the point, its axes."""
        nv = self.model.nv
        point = self.point_kinematics

        def pack(state, command, views):
            p, v, J, Jdot_v = point(state)
            views["p"][:] = p
            views["v"][:] = v
            views["J"][...] = J
            views["jd"][:] = Jdot_v
            pack_servo(command, views)

        return KernelEntry(
            "point_task",
            {"p": 3, "v": 3, "J": (3, nv), "jd": 3, **servo_inputs(self)},
            {"axes": [int(i) for i in self.rows]},
            pack,
        )

    def error_terms(self, kinematics, reference):
        p_ref, v_ref, a_ref = reference[:3], reference[3:6], reference[6:9]
        if self._all_rows:
            return p_ref - kinematics.value, v_ref - kinematics.velocity, a_ref
        rows = self.rows
        return (
            (p_ref - kinematics.value)[rows],
            v_ref[rows] - kinematics.velocity,
            a_ref[rows],
        )


# ----- the system ------------------------------------------------------------------------------
class TaskSystem(LeafSystem):
    """The Drake system of a task: ports, run-time parameters and held reference.

    Subclasses (one per type) set :attr:`Config` and :attr:`Term`. Build one
    from a configuration or from its fields::

        ComTask(model=model, config=ComTaskConfig(name="com", kp=50.0))
        ComTask(model=model, name="com", kp=50.0)

    .. pydrake_system::

        name: TaskSystem
        input_ports:
        - robot_state
        - reference
        - weight (optional)
        - active (optional)
        output_ports:
        - command
        - objective
        - error

    - ``robot_state``: the abstract :class:`~ocra_drake.model.RobotState`.
    - ``reference``: [value; rate; acceleration] (size :attr:`reference_size`);
      unconnected, the task holds the reference it latched at initialization.
    - ``weight`` (one per row) and ``active`` (1: on, 0: off): when
      connected they override the parameters of the same name (see
      :mod:`ocra_drake.parameters`).
    - ``command``: the abstract :class:`~ocra_drake.terms.TaskCommand` (the
      reference and the parameters in effect): what the controller reads each
      tick, evaluating the term itself (one pass over every term).
    - ``objective``: the abstract :class:`~ocra_drake.terms.Objective` (the
      term at this Context, for tests and inspection).
    - ``error``: the task error ε (m rows), for logging.

    Args:
        model: The shared robot model.
        config: The configuration (or give its fields as keywords).
        build: What the server knows while building (controller period,
            contacts), or None.
    """

    Config: type = TaskConfig
    Term: type = TaskTerm

    def __init__(self, *, model: RobotModel, config=None, build=None, **fields):
        super().__init__()
        config = config_of(type(self).__name__, self.Config, config, fields)
        self.config = config
        self.model = model
        self.term = self.Term(config, model, build)
        term = self.term
        self.set_name(config.name)
        self.num_rows = term.num_rows
        self.reference_size = term.reference_size
        self.level = config.hierarchy_level
        self.robot_state_input = self.DeclareAbstractInputPort(
            "robot_state", AbstractValue.Make(object())
        )
        self.reference_input = self.DeclareVectorInputPort("reference", term.reference_size)
        self._held_reference_index = self.DeclareDiscreteState(term.reference_size)
        self.parameters = RuntimeParameters(
            self,
            term.parameter_specs(),
            owner=f"task {config.name!r}",
            transition_time=config.transition_time,
            period=DEFAULT_PERIOD if build is None else build.period,
        )
        self._param_names = self.parameters.names
        m = term.num_rows
        self.command_output = self.DeclareAbstractOutputPort(
            "command",
            alloc=lambda: AbstractValue.Make(TaskCommand(np.zeros(term.reference_size), {})),
            calc=self._calc_command,
        )
        self.objective_output = self.DeclareAbstractOutputPort(
            "objective",
            alloc=lambda: AbstractValue.Make(
                Objective(config.name, {DV: np.zeros((m, model.nv))}, np.zeros(m), np.zeros(m))
            ),
            calc=self._calc_objective,
        )
        self.error_output = self.DeclareVectorOutputPort("error", m, self._calc_error)
        self.DeclareInitializationDiscreteUpdateEvent(self._latch_reference)

    # ----- parameters ------------------------------------------------------------------------
    def get_parameter(self, context, name: str) -> np.ndarray:
        """The value of run-time parameter ``name`` in effect in this context."""
        return self.parameters.get(context, name).copy()

    def set_parameter(self, context, name: str, value) -> None:
        """Sets run-time parameter ``name`` (a scalar is broadcast to every row)."""
        self.parameters.set(context, name, value)

    def get_gains(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) in effect in this context (kd resolved: 2√kp where it is NaN)."""
        kp = self.get_parameter(context, "kp")
        kd = self.get_parameter(context, "kd")
        return kp, np.where(np.isnan(kd), default_kd(kp), kd)

    def set_gains(self, context, *, kp=None, kd=None) -> None:
        """Sets kp (1/s²) and/or kd (1/s). A kd left at its default (2√kp) follows kp;
        one set explicitly stays as it is when only kp changes."""
        if kp is not None:
            self.set_parameter(context, "kp", kp)
        if kd is not None:
            self.set_parameter(context, "kd", kd)

    def set_weight(self, context, weight) -> None:
        """Sets the task weight (scalar or one per row)."""
        self.set_parameter(context, "weight", weight)

    def set_active(self, context, active: bool) -> None:
        """Activates or deactivates the task from the Context's time on: its weight
        ramps to the full weight or to 0 over the transition time (at once when it
        is 0), in any Context, simulated or not. A connected ``active`` port wins."""
        self.set_parameter(context, "active", 1.0 if active else 0.0)

    def is_active(self, context) -> bool:
        """Whether the task counts in ``context``: its activation in effect at the
        Context's time is above 0. While it ramps either way it counts (True); after a
        deactivation it is False once the transition time has passed."""
        return bool(self.parameters.get(context, "active")[0] > 0.0)

    def _params(self, context) -> dict:
        return self.parameters.values(context)

    # ----- reference -------------------------------------------------------------------------
    def _latch_reference(self, context, discrete_state) -> EventStatus:
        state = self.robot_state_input.Eval(context)
        held = self.term.initial_reference(state)
        discrete_state.get_mutable_vector(self._held_reference_index).SetFromVector(held)
        return EventStatus.Succeeded()

    def held_reference(self, context) -> np.ndarray:
        """The reference used when the ``reference`` port is not connected."""
        return context.get_discrete_state(self._held_reference_index).get_value()

    def set_held_reference(self, context, reference) -> None:
        """Replaces the held reference (e.g. a new desired value), checked."""
        reference = np.asarray(reference, dtype=float).reshape(-1)
        self.term.check_reference(reference)
        context.get_mutable_discrete_state(self._held_reference_index).SetFromVector(reference)

    def reference(self, context) -> np.ndarray:
        """This tick's reference [value; rate; acceleration]."""
        if self.reference_input.HasValue(context):
            reference = self.reference_input.Eval(context)
            if not np.all(np.isfinite(reference)):
                raise InvalidInputError(
                    f"task {self.get_name()!r}: input port 'reference' has NaN or inf: "
                    f"{reference!r}"
                )
            return reference
        return self.held_reference(context)

    # ----- outputs ---------------------------------------------------------------------------
    def command_extras(self, context) -> dict:
        """Further keyword inputs of the term's objective (none by default)."""
        return {}

    def _calc_command(self, context, output) -> None:
        output.set_value(
            TaskCommand(
                self.reference(context), self._params(context), self.command_extras(context)
            )
        )

    def _calc_objective(self, context, output) -> None:
        state = self.robot_state_input.Eval(context)
        command = self.command_output.Eval(context)
        output.set_value(
            self.term.objective(state, command.reference, command.params, **command.extras)
        )

    def _calc_error(self, context, output) -> None:
        state = self.robot_state_input.Eval(context)
        output.SetFromVector(self.term.error(state, self.reference(context)))

    def calc_task_error(self, context) -> np.ndarray:
        """ε at this context (m,), for logging and summaries (m or rad)."""
        return self.error_output.Eval(context).copy()

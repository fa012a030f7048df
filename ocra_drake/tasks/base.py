"""The base class of every acceleration task.

A task is a :class:`~pydrake.systems.framework.LeafSystem` that reads the
shared :class:`~ocra_drake.model.RobotState` and a reference, and outputs an
:class:`~ocra_drake.terms.Objective` for the controller: the squared error
‖J ν̇ + J̇ν − ξ̈_des‖² with the PD law of OCRA (seed eq. 1)

    ξ̈_des = ξ̈_ref + Kp ε + Kd ε̇,     ε = ξ_ref − ξ,

where Kd defaults to 2√Kp (critical damping). Subclasses say how to compute
the task value ξ, its velocity, J and J̇ν (:meth:`Task.calc_kinematics`)
and the error ε between a reference and the current value
(:meth:`Task.calc_error`).

Reference: the ``reference`` input port carries [ξ_ref; ξ̇_ref; ξ̈_ref]
(sizes given by the subclass). When it is not connected, the task tracks
the reference it latched at initialization (Drake initialization event): the
desired value it was given, or else its own value at the start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import RobotModel, RobotState
from ocra_drake.terms import DV, Objective

_AXES = "XYZ"


@dataclass(frozen=True)
class TaskKinematics:
    """The current value of a task and its first-order terms.

    Attributes:
        value: The task value ξ: a position (3,) in m, a rotation matrix
            R_WB (3, 3), or joint positions (n,) in rad.
        velocity: (m,) task velocity J ν.
        J: (m, nv) Jacobian with respect to ν.
        Jdot_v: (m,) drift J̇ν.
    """

    value: np.ndarray
    velocity: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


def select_axes(axes: str | None) -> np.ndarray:
    """Row indices for an axes string such as "XZ" (None → all three)."""
    if axes is None:
        return np.arange(3)
    letters = axes.upper()
    if not letters or any(c not in _AXES for c in letters) or len(set(letters)) != len(letters):
        raise InvalidInputError(f"axes={axes!r}: expected a non-empty subset of 'XYZ'")
    return np.array(sorted(_AXES.index(c) for c in letters), dtype=int)


def default_kd(kp: np.ndarray) -> np.ndarray:
    """OCRA's default derivative gain, 2√kp (critical damping)."""
    return 2.0 * np.sqrt(kp)


def _as_rows(value, size: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.size != size:
        raise InvalidInputError(f"{what}={value!r}: expected a scalar or {size} values")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidInputError(f"{what}={value!r}: must be finite and non-negative")
    return arr


class Task(LeafSystem):
    """Base class of acceleration tasks (operational or joint space).

    Args:
        name: Task name (also the system name).
        model: The shared robot model.
        num_rows: m, the number of rows of the task (after axis selection).
        value_size: Size of the reference value (3 for a position, 4 for a
            quaternion, n for n joints).
        rate_size: Size of the reference velocity and acceleration.
        kp: Proportional gain(s), 1/s²; scalar or (m,).
        kd: Derivative gain(s), 1/s; None for 2√kp.
        weight: Task weight(s); scalar or (m,).
        level: Hierarchy level (0 = highest).
        active: Initial activation.
        desired: A reference value to latch at initialization instead of the
            current value, or None. NaN entries keep the current value.
        desired_relative: When True, ``desired`` is an offset added to the
            value at initialization (NaN entries: no offset).

    Subclasses implement :meth:`calc_kinematics`, :meth:`calc_error` and,
    when their reference value is not a plain vector, :meth:`initial_value`.
    """

    def __init__(
        self,
        *,
        name: str,
        model: RobotModel,
        num_rows: int,
        value_size: int,
        rate_size: int,
        kp,
        kd=None,
        weight=1.0,
        level: int = 0,
        active: bool = True,
        desired: np.ndarray | None = None,
        desired_relative: bool = False,
    ):
        super().__init__()
        self.set_name(name)
        self.model = model
        self.num_rows = num_rows
        self.value_size = value_size
        self.rate_size = rate_size
        self.level = int(level)
        kp = _as_rows(kp, num_rows, f"task {name!r}: kp")
        kd = default_kd(kp) if kd is None else _as_rows(kd, num_rows, f"task {name!r}: kd")
        weight = _as_rows(weight, num_rows, f"task {name!r}: weight")
        self._desired = None if desired is None else np.asarray(desired, dtype=float)
        if self._desired is not None and np.any(np.isinf(self._desired)):
            raise InvalidInputError(f"task {name!r}: desired={desired!r} has an infinite value")
        self._desired_relative = bool(desired_relative)
        m = num_rows
        self._kp_slice = slice(0, m)
        self._kd_slice = slice(m, 2 * m)
        self._w_slice = slice(2 * m, 3 * m)
        self._params_index = self.DeclareNumericParameter(
            BasicVector(np.concatenate([kp, kd, weight, [1.0 if active else 0.0]]))
        )
        ref_size = value_size + 2 * rate_size
        self._held_reference_index = self.DeclareDiscreteState(ref_size)
        self.robot_state_input = self.DeclareAbstractInputPort(
            "robot_state", AbstractValue.Make(object())
        )
        self.reference_input = self.DeclareVectorInputPort("reference", ref_size)
        self.objective_output = self.DeclareAbstractOutputPort(
            "objective",
            alloc=lambda: AbstractValue.Make(
                Objective(name, {DV: np.zeros((m, model.nv))}, np.zeros(m), np.zeros(m))
            ),
            calc=self._calc_objective,
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._latch_reference)

    # ----- parameters ------------------------------------------------------------------------
    def _params(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._params_index).get_value()

    def get_gains(self, context) -> tuple[np.ndarray, np.ndarray]:
        """Returns (kp, kd) in this context."""
        p = self._params(context)
        return p[self._kp_slice].copy(), p[self._kd_slice].copy()

    def set_gains(self, context, *, kp, kd=None) -> None:
        """Sets kp (1/s²) and kd (1/s; None for 2√kp) in this context."""
        kp = _as_rows(kp, self.num_rows, f"task {self.get_name()!r}: kp")
        kd = default_kd(kp) if kd is None else _as_rows(kd, self.num_rows, "kd")
        p = context.get_mutable_numeric_parameter(self._params_index)
        p.get_mutable_value()[self._kp_slice] = kp
        p.get_mutable_value()[self._kd_slice] = kd

    def set_weight(self, context, weight) -> None:
        """Sets the task weight (scalar or one per row) in this context."""
        w = _as_rows(weight, self.num_rows, f"task {self.get_name()!r}: weight")
        context.get_mutable_numeric_parameter(self._params_index).get_mutable_value()[
            self._w_slice
        ] = w

    def set_active(self, context, active: bool) -> None:
        """Activates or deactivates the task in this context."""
        context.get_mutable_numeric_parameter(self._params_index).get_mutable_value()[-1] = (
            1.0 if active else 0.0
        )

    def is_active(self, context) -> bool:
        return bool(self._params(context)[-1] > 0.5)

    # ----- reference -------------------------------------------------------------------------
    def initial_value(self, kinematics: TaskKinematics) -> np.ndarray:
        """The reference value that holds the task where it is."""
        return np.asarray(kinematics.value, dtype=float).copy()

    def resolve_desired(self, current: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """Combines a given desired value with the current one (NaN = keep current)."""
        return np.where(np.isnan(desired), current, desired)

    def _latch_reference(self, context, discrete_state) -> EventStatus:
        robot_state = self.robot_state_input.Eval(context)
        current = self.initial_value(self.calc_kinematics(robot_state))
        if self._desired is None:
            value = current
        elif self._desired_relative:
            value = current + np.nan_to_num(self._desired, nan=0.0)
        else:
            value = self.resolve_desired(current, self._desired)
        held = np.concatenate([value, np.zeros(2 * self.rate_size)])
        discrete_state.get_mutable_vector(self._held_reference_index).SetFromVector(held)
        return EventStatus.Succeeded()

    def held_reference(self, context) -> np.ndarray:
        """The reference used when the ``reference`` port is not connected."""
        return context.get_discrete_state(self._held_reference_index).get_value()

    def reference(self, context) -> np.ndarray:
        """This tick's reference [value; rate; acceleration]."""
        if self.reference_input.HasValue(context):
            ref = self.reference_input.Eval(context)
            if not np.all(np.isfinite(ref)):
                raise InvalidInputError(
                    f"task {self.get_name()!r}: input port 'reference' has NaN or inf: {ref!r}"
                )
            return ref
        return self.held_reference(context)

    def split_reference(self, ref: np.ndarray):
        """Splits a reference vector into (value, rate, acceleration)."""
        n, r = self.value_size, self.rate_size
        return ref[:n], ref[n : n + r], ref[n + r :]

    # ----- to implement ----------------------------------------------------------------------
    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        """The task value, velocity, Jacobian (m rows) and drift at this tick."""
        raise NotImplementedError

    def calc_error(self, kinematics: TaskKinematics, reference: np.ndarray):
        """Returns (ε, ε̇, ξ̈_ref), each (m,), for the selected rows."""
        raise NotImplementedError

    # ----- output ----------------------------------------------------------------------------
    def desired_acceleration(self, context, kinematics: TaskKinematics) -> np.ndarray:
        """ξ̈_des = ξ̈_ref + Kp ε + Kd ε̇ (m,)."""
        p = self._params(context)
        e, edot, acc = self.calc_error(kinematics, self.reference(context))
        return acc + p[self._kp_slice] * e + p[self._kd_slice] * edot

    def _calc_objective(self, context, output) -> None:
        robot_state = self.robot_state_input.Eval(context)
        kin = self.calc_kinematics(robot_state)
        p = self._params(context)
        b = self.desired_acceleration(context, kin) - kin.Jdot_v
        output.set_value(
            Objective(
                name=self.get_name(),
                A={DV: kin.J},
                b=b,
                weight=p[self._w_slice],
                level=self.level,
                active=bool(p[-1] > 0.5),
            )
        )

    def calc_task_error(self, context) -> np.ndarray:
        """ε at this context (m,), for logging and summaries (m or rad)."""
        kin = self.calc_kinematics(self.robot_state_input.Eval(context))
        e, _, _ = self.calc_error(kin, self.reference(context))
        return e


class PositionTask(Task):
    """Base of the 3-D position tasks (world axes) on a subset of axes.

    The reference is [p_ref (3) m; v_ref (3) m/s; a_ref (3) m/s²] whatever
    ``axes`` selects; subclasses only say how to compute the point's
    kinematics (:meth:`Task.calc_kinematics`, rows already selected).

    Args:
        axes: e.g. "XY" (None: "XYZ").
        **task_args: the other arguments of :class:`Task` (name, model, kp,
            kd, weight, level, active, desired, desired_relative).
    """

    def __init__(self, *, axes: str | None = None, **task_args):
        self.rows = select_axes(axes)
        super().__init__(num_rows=len(self.rows), value_size=3, rate_size=3, **task_args)

    def calc_error(self, kinematics, reference):
        p_ref, v_ref, a_ref = self.split_reference(reference)
        rows = self.rows
        return (
            (p_ref - kinematics.value)[rows],
            (v_ref - kinematics.velocity)[rows],
            a_ref[rows],
        )

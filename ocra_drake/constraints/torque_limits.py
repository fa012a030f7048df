"""Actuator torque limits τ_min ≤ τ ≤ τ_max."""

from __future__ import annotations

import numpy as np

from ocra_drake.constraints.base import Constraint
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import RobotModel
from ocra_drake.terms import TAU, LinearConstraint


class TorqueLimits(Constraint):
    """Bounds every actuator torque by the model's effort limits.

    .. pydrake_system::

        name: TorqueLimits
        input_ports:
        - robot_state
        output_ports:
        - constraints

    Args:
        name: System name.
        model: Shared robot model (limits from its actuators' effort limits).
        scale: Fraction of the limits the controller may use, in (0, 1].
    """

    def __init__(self, *, name="TorqueLimits", model: RobotModel, scale: float = 1.0):
        if not 0.0 < scale <= 1.0:
            raise InvalidInputError(f"scale={scale!r}: expected a fraction in (0, 1]")
        super().__init__(name=name, model=model)
        self.lower = scale * model.torque_min
        self.upper = scale * model.torque_max
        self._constraint = LinearConstraint(name, {TAU: np.eye(model.na)}, self.lower, self.upper)

    def calc_constraints(self, context, robot_state):
        return [self._constraint]

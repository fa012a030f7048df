"""The equation of motion, the controller's main equality constraint."""

from __future__ import annotations

import numpy as np

from ocra_drake.constraints.base import Constraint
from ocra_drake.constraints.point_contact import PointContact
from ocra_drake.model import RobotModel
from ocra_drake.terms import DV, TAU, LinearConstraint


class EquationOfMotion(Constraint):
    """M(q) ν̇ − B τ − Σ_k J_kᵀ f_k = −n(q, ν)   (full problem, x = [ν̇; τ; f]).

    n = C(q, ν)ν − τ_g(q) + D ν (D: joint damping); f_k is the force on the robot at contact k, in
    world axes. The contact Jacobians are the ones the contacts computed
    this tick (shared through the robot state's cache).

    .. pydrake_system::

        name: EquationOfMotion
        input_ports:
        - robot_state
        output_ports:
        - constraints

    Args:
        name: System name.
        model: Shared robot model.
        contacts: The point contact systems whose forces act on the robot.
    """

    def __init__(
        self, *, name="EquationOfMotion", model: RobotModel, contacts: list[PointContact] = ()
    ):
        super().__init__(name=name, model=model)
        self.contacts = list(contacts)
        self._minus_B = -model.B

    def calc_constraints(self, context, robot_state):
        A = {DV: robot_state.mass_matrix(), TAU: self._minus_B}
        for contact in self.contacts:
            A[contact.force_block] = -robot_state.point_kinematics(contact.point_key).J_WP.T
        minus_n = -robot_state.nonlinear_terms()
        return [LinearConstraint(self.get_name(), A, minus_n, minus_n)]

    @staticmethod
    def residual(robot_state, dv, tau, forces: dict[str, np.ndarray], contacts) -> np.ndarray:
        """M ν̇ + n − B τ − Σ Jᵀ f for a candidate solution (for checks)."""
        r = (
            robot_state.mass_matrix() @ dv
            + robot_state.nonlinear_terms()
            - (robot_state.model.B @ tau)
        )
        for c in contacts:
            r -= robot_state.point_kinematics(c.point_key).J_WP.T @ forces[c.get_name()]
        return r

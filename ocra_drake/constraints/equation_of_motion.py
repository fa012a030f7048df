"""The equation of motion, the controller's main equality constraint."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue

from ocra_drake import registry
from ocra_drake.constraints.base import ConstraintConfig, ConstraintSystem, ConstraintTerm
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, XmlRules
from ocra_drake.terms import DV, TAU, ConstraintSet, LinearConstraint, RowBlock


@dataclass(frozen=True, kw_only=True)
class EquationOfMotionConfig(ConstraintConfig):
    """The equation of motion (always part of the controller)."""

    def validate(self) -> None:
        super().validate()
        if not self.enabled:
            raise self.fail("enabled", "the equation of motion cannot be disabled")


class EquationOfMotionTerm(ConstraintTerm):
    """M(q) ν̇ − B τ − Σ_k J_kᵀ f_k = −n(q, ν)   (full problem, x = [ν̇; τ; f]).

    n = C(q, ν)ν − τ_g(q) + D ν (D: joint damping); f_k are the force
    variables of contact k and J_k the Jacobian that contact publishes.
    """

    requirements = Requirements(dynamics=True)

    def __init__(self, config, model, build=None):
        super().__init__(config, model, build)
        contacts = {} if build is None else build.contacts
        self.contact_blocks = tuple(c.force_block for c in contacts.values())
        self.shape = (
            RowBlock(config.name, model.nv, (DV, TAU, *self.contact_blocks), dynamics=True),
        )
        self._minus_B = -model.B

    def constraints(self, state, params, jacobians=()) -> ConstraintSet:
        A = {DV: state.mass_matrix, TAU: self._minus_B}
        for jacobian in jacobians:
            A[jacobian.block] = -jacobian.J.T
        minus_n = -state.nonlinear_terms
        return ConstraintSet(
            self.config.name, [LinearConstraint(self.config.name, A, minus_n, minus_n)]
        )

    @staticmethod
    def residual(state, dv, tau, forces: dict, jacobians) -> np.ndarray:
        """M ν̇ + n − B τ − Σ Jᵀ f for a candidate solution (for checks).

        Args:
            forces: contact force block → its values.
            jacobians: the contacts' :class:`~ocra_drake.terms.ContactJacobian`.
        """
        r = state.mass_matrix @ dv + state.nonlinear_terms - state.model.B @ tau
        for jacobian in jacobians:
            r = r - jacobian.J.T @ forces[jacobian.block]
        return r


class EquationOfMotion(ConstraintSystem):
    """The equation of motion of the full problem, reading each contact's Jacobian port.

    .. pydrake_system::

        name: EquationOfMotion
        input_ports:
        - robot_state
        - jacobian_<contact> (one per contact)
        output_ports:
        - constraints
    """

    Config = EquationOfMotionConfig
    Term = EquationOfMotionTerm

    def __init__(self, *, model, config=None, build=None, **fields):
        super().__init__(model=model, config=config, build=build, **fields)
        contacts = {} if build is None else build.contacts
        self.jacobian_inputs = {
            name: self.DeclareAbstractInputPort(f"jacobian_{name}", AbstractValue.Make(object()))
            for name in contacts
        }
        self._jacobian_ports = tuple(self.jacobian_inputs.values())

    def _calc_constraints(self, context, output) -> None:
        state = self.robot_state_input.Eval(context)
        jacobians = [port.Eval(context) for port in self._jacobian_ports]
        output.set_value(self.term.constraints(state, {}, jacobians))


INFO = registry.register(
    registry.TypeInfo(
        name="EquationOfMotion",
        kind=Kind.CONSTRAINT,
        config=EquationOfMotionConfig,
        system=EquationOfMotion,
        summary="M ν̇ + n = B τ + Σ Jᵀ f (always on)",
        xml=XmlRules(),
        default=True,
        required=True,
        example='<constraint type="{type}"/>',
    )
)

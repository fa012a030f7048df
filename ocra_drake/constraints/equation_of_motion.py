"""The equation of motion, the controller's main equality constraint."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.base import ConstraintConfig, ConstraintSystem, ConstraintTerm
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, XmlRules
from ocra_drake.terms import DV, TAU, ConstraintSet, KernelEntry, LinearConstraint, RowBlock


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
    variables of contact k and J_k its Jacobian (the contacts' terms, read at
    the same robot state).
    """

    requirements = Requirements(dynamics=True)

    def __init__(self, config, model, build=None):
        super().__init__(config, model, build)
        contacts = {} if build is None else build.contacts
        #: The contacts' terms, whose Jacobians the equation of motion reads.
        self.contact_terms = tuple(c.term for c in contacts.values())
        self.contact_blocks = tuple(t.force_block for t in self.contact_terms)
        self.shape = (
            RowBlock(config.name, model.nv, (DV, TAU, *self.contact_blocks), dynamics=True),
        )
        self._minus_B = -model.B

    def constraints(self, state, params) -> ConstraintSet:
        A = {DV: state.mass_matrix, TAU: self._minus_B}
        for contact in self.contact_terms:
            jacobian = contact.jacobian(state)
            A[jacobian.block] = -jacobian.J.T
        minus_n = -state.nonlinear_terms
        return ConstraintSet(
            self.config.name, [LinearConstraint(self.config.name, A, minus_n, minus_n)]
        )

    def kernel_entry(self):
        """The kernel's "dynamics": it reads M, n (every tick) and the contacts' Jacobians."""
        return KernelEntry("dynamics", {}, {}, lambda state, params, views: None, ("rows",))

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
    """The equation of motion of the full problem, with every contact's forces.

    Ports: those of every constraint (:class:`~ocra_drake.constraints.base.ConstraintSystem`).
    """

    Config = EquationOfMotionConfig
    Term = EquationOfMotionTerm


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

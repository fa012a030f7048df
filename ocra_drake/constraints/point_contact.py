"""Point contact: force variable, linearized Coulomb cone and no-motion constraint."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, NumericParameterIndex, ValueProducer

from ocra_drake.constraints.base import Constraint
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import RobotModel
from ocra_drake.terms import DV, LinearConstraint, force_block

_INF = np.inf


def friction_cone_rows_in_contact_frame(mu: float, num_facets: int) -> np.ndarray:
    """Rows G_C (num_facets × 3) of the inscribed linearized cone, in contact-frame axes.

    The contact frame C follows OCRA: its z axis points from the robot into
    the environment, so the force on the robot f pushes along −z_C. Facet i
    bounds the tangential force along d_i = cos θ_i x_C + sin θ_i y_C by
    μ cos(π/num_facets) times the normal force −z_C·f (the polygon is
    inscribed in the exact cone, so it never allows slipping):
    G_C f_C ≤ −margin.
    """
    theta = 2.0 * np.pi * np.arange(num_facets) / num_facets
    mu_inscribed = mu * np.cos(np.pi / num_facets)
    return np.column_stack([np.cos(theta), np.sin(theta), np.full(num_facets, mu_inscribed)])


def friction_cone_rows(R_WC: np.ndarray, mu: float, num_facets: int) -> np.ndarray:
    """The rows of :func:`friction_cone_rows_in_contact_frame` for f in world axes."""
    return friction_cone_rows_in_contact_frame(mu, num_facets) @ R_WC.T


class PointContact(Constraint):
    """A point C fixed in a robot frame F that touches the environment.

    Introduces the force block ``f:NAME`` (the force on the robot at C, world
    axes, N) and constrains it, when active, to

    - the linearized Coulomb cone (``num_facets`` facets, friction ``mu``,
      oriented by the contact frame), with ``margin`` N of safety: each
      facet requires d_i·f_t ≤ μ' f_n − margin;
    - no motion of C: J_WC ν̇ + J̇_WC ν − ω × (ω × r) = 0, where ω is the
      angular velocity of F and r = p_WC − p_WFo. Dropping the centripetal
      term makes this "zero spatial acceleration of F" seen at C: the rows of
      several contacts on one frame stay consistent with each other when F
      rotates a little (with the plain J̇ν they are not, and the QP turns
      infeasible as soon as a foot rocks); for a foot at rest ω = 0 and the
      two forms agree.

    When inactive, the force is zero and C may move. Activation changes
    bounds only, never the problem's shape.

    .. pydrake_system::

        name: PointContact
        input_ports:
        - robot_state
        output_ports:
        - constraints

    Args:
        name: Contact name.
        model: Shared robot model.
        frame: Name of the frame F (OCRA's ``segment``).
        p_FC: (3,) position of C in F, m.
        R_FC: (3, 3) orientation of the contact frame C in F; its z axis
            points from the robot into the environment (OCRA's convention;
            for a sole, downward). Default: z_C = −z_F.
        mu: Friction coefficient, > 0.
        margin: Friction cone margin, N, ≥ 0.
        num_facets: Number of facets of the linearized cone, ≥ 3.
        active: Initial activation.
    """

    def __init__(
        self,
        *,
        name,
        model: RobotModel,
        frame: str,
        p_FC=(0.0, 0.0, 0.0),
        R_FC=None,
        mu: float = 1.0,
        margin: float = 0.0,
        num_facets: int = 6,
        active: bool = True,
    ):
        if not (np.isfinite(mu) and mu > 0):
            raise InvalidInputError(f"contact {name!r}: mu={mu!r}: expected a positive number")
        if not (np.isfinite(margin) and margin >= 0):
            raise InvalidInputError(f"contact {name!r}: margin={margin!r}: expected a number >= 0")
        if int(num_facets) < 3:
            raise InvalidInputError(f"contact {name!r}: num_facets={num_facets!r}: expected >= 3")
        self.force_block = force_block(name)
        self.blocks = {self.force_block: 3}
        super().__init__(name=name, model=model)
        self.frame_name = frame
        self.p_FC = np.asarray(p_FC, dtype=float).reshape(3)
        self.R_FC = np.diag([1.0, -1.0, -1.0]) if R_FC is None else np.asarray(R_FC, float)
        self.mu = float(mu)
        self.margin = float(margin)
        self.num_facets = int(num_facets)
        self.point_key = model.register_point(frame, self.p_FC)
        # Per-Context parameters: [active, mu, margin].
        self._params_index = self.DeclareNumericParameter(
            BasicVector([1.0 if active else 0.0, self.mu, self.margin])
        )
        self._lower_cone = np.full(self.num_facets, -_INF)
        # G_C depends on the mu parameter only: a per-Context cache entry.
        self._cone_rows_cache = self.DeclareCacheEntry(
            "friction_cone_rows_in_contact_frame",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros((self.num_facets, 3))),
                calc=self._calc_cone_rows,
            ),
            {self.numeric_parameter_ticket(NumericParameterIndex(self._params_index))},
        )
        model.register_frame_motion(frame)
        self._free3 = (np.full(3, -_INF), np.full(3, _INF))
        self._eye3 = np.eye(3)

    def _params(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._params_index).get_value()

    def set_active(self, context, active: bool) -> None:
        """Activates (may push, may not move) or deactivates (no force) the contact."""
        context.get_mutable_numeric_parameter(self._params_index).SetAtIndex(
            0, 1.0 if active else 0.0
        )

    def is_active(self, context) -> bool:
        return bool(self._params(context)[0] > 0.5)

    def set_friction(self, context, *, mu: float | None = None, margin: float | None = None):
        """Changes the friction coefficient and/or the cone margin (N) in this context."""
        params = context.get_mutable_numeric_parameter(self._params_index)
        if mu is not None:
            if not (np.isfinite(mu) and mu > 0):
                raise InvalidInputError(f"contact {self.get_name()!r}: mu={mu!r}: expected > 0")
            params.SetAtIndex(1, float(mu))
        if margin is not None:
            if not (np.isfinite(margin) and margin >= 0):
                raise InvalidInputError(
                    f"contact {self.get_name()!r}: margin={margin!r}: expected >= 0"
                )
            params.SetAtIndex(2, float(margin))

    def friction(self, context) -> tuple[float, float]:
        """(mu, margin in N) in this context."""
        p = self._params(context)
        return float(p[1]), float(p[2])

    def _calc_cone_rows(self, context, value) -> None:
        value.set_value(
            friction_cone_rows_in_contact_frame(self._params(context)[1], self.num_facets)
        )

    def calc_constraints(self, context, robot_state):
        name = self.get_name()
        point = robot_state.point_kinematics(self.point_key)
        R_WF, p_WFo, w_WF = robot_state.frame_motion(self.frame_name)
        r = point.p_WP - p_WFo
        active, _, margin = self._params(context)  # mu enters through the cone rows
        G = self._cone_rows_cache.Eval(context) @ (R_WF @ self.R_FC).T
        fb = self.force_block
        if active > 0.5:
            cone = LinearConstraint(
                f"{name}/friction_cone",
                {fb: G},
                self._lower_cone,
                np.full(self.num_facets, -margin),
            )
            zero = LinearConstraint(f"{name}/inactive_force", {fb: self._eye3}, *self._free3)
            # ω × (ω × r) = ω (ω·r) − r (ω·ω); np.cross costs ~40 µs here.
            target = w_WF * (w_WF @ r) - r * (w_WF @ w_WF) - point.Jdot_v
            no_motion = LinearConstraint(f"{name}/no_motion", {DV: point.J_WP}, target, target)
        else:
            free = np.full(self.num_facets, _INF)
            cone = LinearConstraint(f"{name}/friction_cone", {fb: G}, -free, free)
            zero = LinearConstraint(
                f"{name}/inactive_force", {fb: self._eye3}, np.zeros(3), np.zeros(3)
            )
            no_motion = LinearConstraint(f"{name}/no_motion", {DV: point.J_WP}, *self._free3)
        return [cone, zero, no_motion]

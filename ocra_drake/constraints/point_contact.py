"""Point contact (OCRA's ``PointContact``): a force at a point, its friction cone, no motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.contact import CONTACT_PARAMS, ContactConfig, ContactSystem, ContactTerm
from ocra_drake.constraints.friction_cone import cone_rows, exact_cone_map
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, XmlRules
from ocra_drake.rotations import cross
from ocra_drake.terms import (
    DV,
    ConeConstraint,
    ConstraintSet,
    ContactJacobian,
    LinearConstraint,
    RowBlock,
)

_INF = np.inf


@dataclass(frozen=True, kw_only=True)
class PointContactConfig(ContactConfig):
    """A point contact: the point is the origin of the contact frame C (``p_FC`` in F).

    See :class:`~ocra_drake.constraints.contact.ContactConfig` for the fields.
    """


class PointContactTerm(ContactTerm):
    """The force f_C (3, world axes, on the robot) at a point C fixed in frame F.

    When active: f_C in the friction cone (linearized, ``num_facets`` unit
    rows, G f ≤ −margin; or exact), and no motion of C,
    J_C ν̇ = ω_F × v_C − J̇_C ν. When inactive: f_C = 0 and C may move.
    """

    force_size = 3

    def __init__(self, config: PointContactConfig, model, build=None):
        super().__init__(config, model, build)
        self.point_key = Requirements.point(config.frame, config.p_FC)
        self.requirements = Requirements(points=(self.point_key,))
        name, fb = config.name, self.force_block
        n = config.num_facets
        shape = [
            RowBlock(f"{name}/inactive_force", 3, (fb,), bounds=(0, 1, 2)),
            RowBlock(f"{name}/no_motion", 3, (DV,)),
        ]
        if self.exact_cone:
            shape.append(RowBlock(f"{name}/friction_cone", 3, (fb,), cone=True))
        else:
            shape.insert(0, RowBlock(f"{name}/friction_cone", n, (fb,)))
        if self.ramped:
            shape.insert(len(shape) - int(self.exact_cone), self.cap_row_block())
        self.shape = tuple(shape)
        self._eye3 = np.eye(3)
        self._zero3 = np.zeros(3)
        self._free3 = (np.full(3, -_INF), np.full(3, _INF))
        self._cone_lower = np.full(n, -_INF)
        self._cone_free = np.full(n, _INF)
        self._names = tuple(f"{name}/{part}" for part in ("inactive_force", "no_motion"))
        self._cone_name = f"{name}/friction_cone"

    def R_WC(self, state) -> np.ndarray:
        """Orientation of the contact frame in the world this tick."""
        return state.point(self.point_key).R_WF @ self.R_FC

    def no_motion_target(self, state) -> np.ndarray:
        """ω_F × v_C − J̇_C ν − kd v_C: the acceleration of C that keeps its body's
        spatial acceleration zero (frame independent), with the contact's velocity
        feedback kd (0 by default)."""
        point = state.point(self.point_key)
        return cross(point.w_WF, point.v_WP) - point.Jdot_v - self._kd * point.v_WP

    def jacobian(self, state) -> ContactJacobian:
        return ContactJacobian(self.force_block, state.point(self.point_key).J_WP)

    def kernel_entry(self):
        """The kernel's "point_contact": the point's J, J̇ν, ω × v inputs."""
        nv, key = self.model.nv, self.point_key

        def pack(state, views):
            point = state.point(key)
            views["R"][...] = point.R_WF
            views["J"][...] = point.J_WP
            views["jd"][:] = point.Jdot_v
            views["w"][:] = point.w_WF
            views["v"][:] = point.v_WP

        inputs = {"R": (3, 3), "J": (3, nv), "jd": 3, "w": 3, "v": 3}
        return self.kernel_contact("point_contact", inputs, {}, pack)

    def constraints(self, state, params) -> ConstraintSet:
        name, fb = self.config.name, self.force_block
        zero_name, no_motion_name = self._names
        point = state.point(self.point_key)
        R_WC = point.R_WF @ self.R_FC
        activity = float(params["active"][0])
        active = activity > 0.0
        mu, margin = float(params["mu"][0]), float(params["margin"][0])
        # The margin keeps every force off the cone's surface, so it asks each force for
        # a normal component: it fades with the normal-force cap, or a contact being
        # switched off would need more force than its cap allows near the ramp's end.
        margin *= min(activity, 1.0)
        extra = [self.normal_force_cap(R_WC, activity)] if self.ramped else []
        if active:
            zero = LinearConstraint(zero_name, {fb: self._eye3}, *self._free3)
            target = self.no_motion_target(state)
            no_motion = LinearConstraint(no_motion_name, {DV: point.J_WP}, target, target)
        else:
            zero = LinearConstraint(zero_name, {fb: self._eye3}, self._zero3, self._zero3)
            no_motion = LinearConstraint(no_motion_name, {DV: point.J_WP}, *self._free3)
        if self.exact_cone:
            if active:
                A, c = exact_cone_map(R_WC, mu, margin)
            else:
                A, c = np.zeros((3, 3)), np.array([1.0, 0.0, 0.0])
            return ConstraintSet(
                name,
                [zero, no_motion, *extra],
                [ConeConstraint(self._cone_name, {fb: A}, c)],
            )
        G = cone_rows(R_WC, mu, self.config.num_facets)
        if active:
            upper = np.full(self.config.num_facets, -margin)
            cone = LinearConstraint(self._cone_name, {fb: G}, self._cone_lower, upper)
        else:
            cone = LinearConstraint(self._cone_name, {fb: G}, -self._cone_free, self._cone_free)
        return ConstraintSet(name, [cone, zero, no_motion, *extra])


class PointContact(ContactSystem):
    """A point C fixed in a robot frame F that touches the environment.

    Ports: those of every contact (:class:`~ocra_drake.constraints.contact.ContactSystem`).
    Introduces the force block ``force_block(NAME)`` (3: the force on the
    robot at C, world axes, N). See :class:`PointContactTerm`.
    """

    Config = PointContactConfig
    Term = PointContactTerm

    @property
    def p_FC(self) -> np.ndarray:
        return np.asarray(self.config.p_FC)

    @property
    def R_FC(self) -> np.ndarray:
        return self.term.R_FC


INFO = registry.register(
    registry.TypeInfo(
        name="PointContact",
        kind=Kind.CONTACT,
        config=PointContactConfig,
        system=PointContact,
        summary="force at a point, linearized or exact friction cone, no motion while active",
        xml=XmlRules(params=CONTACT_PARAMS, segment=True),
        aliases={
            "ContactTaskManager": registry.AliasRule(),
            "ContactSetTaskManager": registry.AliasRule(one_per_offset=True),
        },
        example='<task name="LeftToe" type="{type}"><segment>l_sole</segment>'
        '<params mu="1" margin="0.05"/><offset x="0.06" y="0.02" z="0" qw="0" qx="0.707107" '
        'qy="0.707107" qz="0"/></task>',
    )
)

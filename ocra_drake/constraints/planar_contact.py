"""Planar contact: a rectangle of a robot frame (a sole) on the environment.

The rectangle lies in the (x_C, y_C) plane of the contact frame C, centred
on its origin Co, ``length`` along x_C and ``width`` along y_C. Its forces
are the four corner forces f_1 … f_4 (world axes, on the robot, N), each in
its own friction cone, which keeps the centre of pressure inside the
rectangle. They act on the robot through one generator matrix G (6 × 12)
that maps them to the wrench at Co, [Σ r_i × f_i; Σ f_i] (r_i the corner
offsets from Co, world axes): the generalized force is J_Cᵀ G f with J_C
the spatial Jacobian of C, i.e. the contact publishes Gᵀ J_C as its
Jacobian (equal, row block by row block, to the corner points' Jacobians).

While active the body may not move: its spatial acceleration is zero, 6
rows J_C ν̇ = [−J̇_ω ν; ω × v_Co − J̇_v ν] instead of the 12 rows of four
point contacts (the same condition: for a rigid body those 12 rows have
rank 6). Inactive: zero forces (bounds), free motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.contact import CONTACT_PARAMS, ContactConfig, ContactSystem, ContactTerm
from ocra_drake.constraints.friction_cone import cone_rows, exact_cone_map
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, ParamKind, XmlParam, XmlRules
from ocra_drake.rotations import cross, skew
from ocra_drake.terms import (
    DV,
    ConeConstraint,
    ConstraintSet,
    ContactJacobian,
    LinearConstraint,
    RowBlock,
)

_INF = np.inf

#: Largest rectangle side accepted, m (a larger one is a unit mistake, e.g. mm).
MAX_SIDE = 5.0

#: Corners in units of the half sides, in the (x_C, y_C) plane: (−,−), (+,−), (+,+), (−,+).
CORNER_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
NUM_CORNERS = 4


@dataclass(frozen=True, kw_only=True)
class PlanarContactConfig(ContactConfig):
    """A rectangle centred on the contact frame's origin Co (``p_FC`` in F).

    See :class:`~ocra_drake.constraints.contact.ContactConfig` for the
    common fields (the friction cone, margin and facets apply to each
    corner force).

    Attributes:
        length: Side of the rectangle along x_C, m, in (0, 5]. The default,
            0.08, is OCRA's iCub sole rectangle along the foot (with the
            default contact frame, x_C = x_F).
        width: Side along y_C, m, in (0, 5]. Default 0.04 (OCRA's iCub sole).
    """

    length: float = 0.08
    width: float = 0.04

    def validate(self) -> None:
        super().validate()
        for name in ("length", "width"):
            value = getattr(self, name)
            if np.ndim(value) != 0:
                raise self.fail(name, f"{name}={value!r}: expected one number (m)")
            self.normalize_rows(name, minimum=0.0, strict=True, maximum=MAX_SIDE, unit="m")


@dataclass(frozen=True)
class ContactFrameKinematics:
    """Kinematics of the contact frame C (at its origin Co), world axes.

    Attributes:
        R_WC: (3, 3) orientation of C.
        p_WC: (3,) position of Co, m.
        w_WC: (3,) angular velocity, rad/s.
        v_WC: (3,) velocity of Co, m/s.
        J: (6, nv) spatial velocity Jacobian [J_ω; J_v] of C at Co.
        Jdot_v: (6,) spatial bias acceleration [α_bias; a_bias] at Co.
    """

    R_WC: np.ndarray
    p_WC: np.ndarray
    w_WC: np.ndarray
    v_WC: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


def corner_wrench_map(p_CoCi_W: np.ndarray) -> np.ndarray:
    """G (6 × 3k): corner forces (world axes, stacked) → wrench at Co [Σ r_i × f_i; Σ f_i].

    Args:
        p_CoCi_W: (k, 3) corner positions relative to Co, world axes, m.
    """
    k = p_CoCi_W.shape[0]
    G = np.zeros((6, 3 * k))
    x, y, z = p_CoCi_W[:, 0], p_CoCi_W[:, 1], p_CoCi_W[:, 2]
    # Row blocks [r]× for each corner: [[0, -z, y], [z, 0, -x], [-y, x, 0]].
    G[0, 1::3], G[0, 2::3] = -z, y
    G[1, 0::3], G[1, 2::3] = z, -x
    G[2, 0::3], G[2, 1::3] = -y, x
    G[3, 0::3] = G[4, 1::3] = G[5, 2::3] = 1.0
    return G


class PlanarContactTerm(ContactTerm):
    """The four corner forces f = [f_1; …; f_4] (12, world axes, on the robot, N).

    When active: each f_i in the friction cone (linearized, ``num_facets``
    unit rows, G_cone f_i ≤ −margin; or exact), and zero spatial
    acceleration of the body, J_C ν̇ = [−J̇_ω ν; ω × v_Co − J̇_v ν] (6 rows).
    When inactive: f = 0 and the body may move.
    """

    force_size = 3 * NUM_CORNERS

    def __init__(self, config: PlanarContactConfig, model, build=None):
        super().__init__(config, model, build)
        self.requirements = Requirements(frames=(config.frame,))
        half = 0.5 * np.array([config.length, config.width])
        #: (4, 3) corners relative to Co in C, m.
        self.p_CoCi_C = np.column_stack([CORNER_SIGNS * half, np.zeros(NUM_CORNERS)])
        self.p_FC = np.asarray(config.p_FC, dtype=float)
        #: (4, 3) corners in F, m.
        self.p_FCi = self.p_FC + self.p_CoCi_C @ self.R_FC.T
        name, fb = config.name, self.force_block
        n = config.num_facets
        shape = [
            RowBlock(
                f"{name}/inactive_force",
                self.force_size,
                (fb,),
                bounds=tuple(range(self.force_size)),
            ),
            RowBlock(f"{name}/no_motion", 6, (DV,)),
        ]
        if self.exact_cone:
            shape += [
                RowBlock(f"{name}/friction_cone_{i}", 3, (fb,), cone=True)
                for i in range(NUM_CORNERS)
            ]
        else:
            shape.insert(0, RowBlock(f"{name}/friction_cone", NUM_CORNERS * n, (fb,)))
        if self.ramped:
            shape.insert(len(shape) - (NUM_CORNERS if self.exact_cone else 0), self.cap_row_block())
        self.shape = tuple(shape)
        self._eye = np.eye(self.force_size)
        self._zero = np.zeros(self.force_size)
        self._free = (np.full(self.force_size, -_INF), np.full(self.force_size, _INF))
        self._free6 = (np.full(6, -_INF), np.full(6, _INF))
        self._cone_lower = np.full(NUM_CORNERS * n, -_INF)
        self._cone_free = np.full(NUM_CORNERS * n, _INF)
        self._last = None
        self._stacked_skew = np.zeros((3 * NUM_CORNERS, 3))

    def support_points(self) -> np.ndarray:
        """(4, 3) corners of the rectangle in F, m, in the order of the force block."""
        return self.p_FCi.copy()

    def contact_kinematics(self, state) -> ContactFrameKinematics:
        """The contact frame's pose, velocity, spatial Jacobian and bias at Co, this tick.

        Both outputs of the system (constraints and Jacobian) need it at every
        tick: it is remembered for the last robot state it was computed for (a
        pure function of that read-only value, so the memo is the same for any
        Context).
        """
        last = self._last
        if last is not None and last[0] is state:
            return last[1]
        kin = self._contact_kinematics(state)
        self._last = (state, kin)
        return kin

    def _contact_kinematics(self, state) -> ContactFrameKinematics:
        frame = state.frame(self.config.frame)
        R_WF, w = frame.R_WF, frame.w_WF
        p_FoCo_W = R_WF @ self.p_FC
        J = frame.J.copy()
        J[3:] -= skew(p_FoCo_W) @ frame.J[:3]
        alpha_bias = frame.Jdot_v[:3]
        a_bias = frame.Jdot_v[3:] + cross(alpha_bias, p_FoCo_W) + cross(w, cross(w, p_FoCo_W))
        return ContactFrameKinematics(
            R_WC=R_WF @ self.R_FC,
            p_WC=frame.p_WF + p_FoCo_W,
            w_WC=w,
            v_WC=frame.v_WF + cross(w, p_FoCo_W),
            J=J,
            Jdot_v=np.concatenate([alpha_bias, a_bias]),
        )

    def R_WC(self, state) -> np.ndarray:
        """Orientation of the contact frame in the world this tick."""
        return state.frame(self.config.frame).R_WF @ self.R_FC

    def wrench_map(self, R_WC: np.ndarray) -> np.ndarray:
        """G (6 × 12): the corner forces → the wrench at Co, for this orientation of C."""
        return corner_wrench_map(self.p_CoCi_C @ R_WC.T)

    def no_motion_target(self, kin: ContactFrameKinematics) -> np.ndarray:
        """[−J̇_ω ν; ω × v_Co − J̇_v ν]: J_C ν̇ that keeps the body's spatial acceleration
        zero, minus kd × [ω; v_Co] (the contact's velocity feedback, when kd > 0)."""
        target = np.concatenate([-kin.Jdot_v[:3], cross(kin.w_WC, kin.v_WC) - kin.Jdot_v[3:]])
        if self._kd:
            target -= self._kd * np.concatenate([kin.w_WC, kin.v_WC])
        return target

    def jacobian(self, state) -> ContactJacobian:
        """Gᵀ J_C: the stacked corner Jacobians J_Ci = J_v − [r_i]× J_ω (12 × nv)."""
        kin = self.contact_kinematics(state)
        r = self.p_CoCi_C @ kin.R_WC.T  # (4, 3) corner offsets, world axes
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        stacked = self._stacked_skew
        # Rows 3i..3i+2 hold [r_i]× = [[0, -z, y], [z, 0, -x], [-y, x, 0]].
        stacked[0::3, 1], stacked[0::3, 2] = -z, y
        stacked[1::3, 0], stacked[1::3, 2] = z, -x
        stacked[2::3, 0], stacked[2::3, 1] = -y, x
        J = np.tile(kin.J[3:], (NUM_CORNERS, 1))
        J -= stacked @ kin.J[:3]
        return ContactJacobian(self.force_block, J)

    def kernel_entry(self):
        """The kernel's "planar_contact": the frame's pose, velocity, J and bias."""
        nv, frame_name = self.model.nv, self.config.frame

        def pack(state, views):
            frame = state.frame(frame_name)
            views["R"][...] = frame.R_WF
            views["p"][:] = frame.p_WF
            views["w"][:] = frame.w_WF
            views["v"][:] = frame.v_WF
            views["J"][...] = frame.J
            views["jd"][:] = frame.Jdot_v

        inputs = {"R": (3, 3), "p": 3, "w": 3, "v": 3, "J": (6, nv), "jd": 6}
        fields = {"p_FC": self.p_FC.tolist(), "corners_C": self.p_CoCi_C.ravel().tolist()}
        return self.kernel_contact("planar_contact", inputs, fields, pack)

    def constraints(self, state, params) -> ConstraintSet:
        name, fb = self.config.name, self.force_block
        kin = self.contact_kinematics(state)
        activity = float(params["active"][0])
        active = activity > 0.0
        mu, margin = float(params["mu"][0]), float(params["margin"][0])
        # The margin keeps every force off the cone's surface, so it asks each force for
        # a normal component: it fades with the normal-force cap, or a contact being
        # switched off would need more force than its cap allows near the ramp's end.
        margin *= min(activity, 1.0)
        extra = [self.normal_force_cap(kin.R_WC, activity)] if self.ramped else []
        if active:
            zero = LinearConstraint(f"{name}/inactive_force", {fb: self._eye}, *self._free)
            target = self.no_motion_target(kin)
            no_motion = LinearConstraint(f"{name}/no_motion", {DV: kin.J}, target, target)
        else:
            zero = LinearConstraint(
                f"{name}/inactive_force", {fb: self._eye}, self._zero, self._zero
            )
            no_motion = LinearConstraint(f"{name}/no_motion", {DV: kin.J}, *self._free6)
        if self.exact_cone:
            if active:
                A, c = exact_cone_map(kin.R_WC, mu, margin)
            else:
                A, c = np.zeros((3, 3)), np.array([1.0, 0.0, 0.0])
            cones = []
            for i in range(NUM_CORNERS):
                A_i = np.zeros((3, self.force_size))
                A_i[:, 3 * i : 3 * i + 3] = A
                cones.append(ConeConstraint(f"{name}/friction_cone_{i}", {fb: A_i}, c.copy()))
            return ConstraintSet(name, [zero, no_motion, *extra], cones)
        rows = cone_rows(kin.R_WC, mu, n := self.config.num_facets)
        G = np.zeros((NUM_CORNERS * n, self.force_size))
        for i in range(NUM_CORNERS):
            G[i * n : (i + 1) * n, 3 * i : 3 * i + 3] = rows
        if active:
            upper = np.full(G.shape[0], -margin)
            cone = LinearConstraint(f"{name}/friction_cone", {fb: G}, self._cone_lower, upper)
        else:
            cone = LinearConstraint(
                f"{name}/friction_cone", {fb: G}, -self._cone_free, self._cone_free
            )
        return ConstraintSet(name, [cone, zero, no_motion, *extra])


class PlanarContact(ContactSystem):
    """A rectangle of a robot frame F (a sole) that touches the environment.

    Ports: those of every contact (:class:`~ocra_drake.constraints.contact.ContactSystem`).
    Introduces the force block ``force_block(NAME)`` (12: the forces on the
    robot at the four corners, world axes, N, corner order of
    :data:`CORNER_SIGNS`). See :class:`PlanarContactTerm`.
    """

    Config = PlanarContactConfig
    Term = PlanarContactTerm

    @property
    def p_FC(self) -> np.ndarray:
        return self.term.p_FC.copy()

    @property
    def R_FC(self) -> np.ndarray:
        return self.term.R_FC

    @property
    def corners_F(self) -> np.ndarray:
        """(4, 3) corners of the rectangle in F, m."""
        return self.term.support_points()


INFO = registry.register(
    registry.TypeInfo(
        name="PlanarContact",
        kind=Kind.CONTACT,
        config=PlanarContactConfig,
        system=PlanarContact,
        summary="a rectangle (sole): 4 corner forces, a friction cone each, 6 no-motion rows",
        xml=XmlRules(
            params={
                **CONTACT_PARAMS,
                "length": XmlParam(ParamKind.POSITIVE, unit="m"),
                "width": XmlParam(ParamKind.POSITIVE, unit="m"),
            },
            segment=True,
        ),
        example='<task name="LeftSole" type="{type}"><segment>l_sole</segment>'
        '<params mu="1" margin="0.05" length="0.08" width="0.04"/>'
        '<offset x="0.02" y="0" z="0"/></task>',
    )
)

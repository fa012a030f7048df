"""The base of contact types: a frame that touches the environment and its forces.

A contact introduces force variables (its block of x), constrains them to a
friction cone (:mod:`ocra_drake.constraints.friction_cone`), and, while it
is active, forbids the contact frame to move ("no motion"). An inactive
contact has zero force and may move; activation changes bounds only, never
the problem's shape.

"No motion" is the frame-independent condition that the body's *spatial*
acceleration (Featherstone's, at a fixed point of space) is zero: for a
point C of the body, J_C ν̇ + J̇_C ν = ω × v_C. The target is the same for
the same physical point whatever frame it is declared on, and the rows of
several points of one body are consistent with each other even when the
body turns (the classical "J_C ν̇ + J̇_C ν = 0" asks a point at rest on a
turning body to accelerate, and several points of one rocking foot to do
incompatible things).

A contact system has two outputs: ``constraints`` (its rows) and
``jacobian`` (the :class:`~ocra_drake.terms.ContactJacobian` through which
its forces enter the equation of motion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue

from ocra_drake.config import EntryConfig
from ocra_drake.constraints.base import ConstraintSystem, ConstraintTerm
from ocra_drake.constraints.friction_cone import FRICTION_CONES
from ocra_drake.parameters import (
    DEFAULT_TRANSITION_TIME,
    ParameterSpec,
    check_flag,
    check_nonnegative,
    check_positive,
)
from ocra_drake.registry import ParamKind, XmlParam
from ocra_drake.rotations import quaternion_to_matrix
from ocra_drake.terms import ContactJacobian, KernelEntry, force_block

#: The cap row's lower bound (shared, read-only).
_NO_LOWER = np.array([-np.inf])
_NO_LOWER.setflags(write=False)

#: Largest friction-cone margin accepted, N (a margin near the robot's weight
#: empties the cone; the controller cannot push at all).
MAX_MARGIN = 1e3

#: The ``<params>`` of every contact type.
CONTACT_PARAMS = {
    "mu": XmlParam(ParamKind.POSITIVE, unit="-"),
    "margin": XmlParam(ParamKind.NONNEGATIVE, unit="N"),
    "frictionCone": XmlParam(ParamKind.CHOICE, field="friction_cone", choices=FRICTION_CONES),
    "numFacets": XmlParam(ParamKind.INTEGER, field="num_facets"),
    "transitionTime": XmlParam(ParamKind.NONNEGATIVE, field="transition_time", unit="s"),
    "maxNormalForce": XmlParam(ParamKind.POSITIVE, field="max_normal_force", unit="N"),
    "kd": XmlParam(ParamKind.NONNEGATIVE, unit="1/s"),
    # An ocra_drake extension: false starts the contact off (a client activates it).
    "active": XmlParam(ParamKind.BOOL),
}

#: OCRA's contact-frame orientation when none is given: z_C = −z_F (a sole
#: frame with z up gives a contact frame with z into the ground).
DEFAULT_R_FC = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, kw_only=True)
class ContactConfig(EntryConfig):
    """Fields of every contact.

    Attributes:
        frame: Name of the robot frame F the contact is fixed in (OCRA's ``segment``).
        p_FC: (3,) origin of the contact frame C in F, m (OCRA's offset).
        quaternion_FC: (w, x, y, z) orientation of the contact frame C in F;
            its z axis points from the robot into the environment. None:
            z_C = −z_F (rotation of π about x_F).
        mu: Friction coefficient, > 0.
        margin: Friction-cone margin, N, in [0, 1000]: the distance every
            force keeps from the cone's surface.
        num_facets: Facets of the linearized cone, ≥ 3.
        friction_cone: "linear" (a polygon inscribed in the cone; every
            solver) or "exact" (the second-order cone; needs Clarabel).
        active: Whether the contact is a support at the start.
        transition_time: How long activating or deactivating the contact takes,
            s. Meanwhile the contact is a support (it may not move) whose total
            normal force is capped at s·``max_normal_force``, s the smooth step
            from 0 to 1 (activation) or 1 to 0 (deactivation), so that the load
            moves on or off it without a jump in the torques; 0: at once (OCRA).
        max_normal_force: The cap's full value, N (None: the robot's weight).
        kd: Velocity feedback of the no-motion rows, 1/s: they ask the contact
            frame's acceleration to be −kd × its velocity instead of 0, so that a
            support that moves (a foot that lands with some velocity, or slips)
            is brought to rest rather than kept moving at its velocity in the
            controller's model (TSID's contact tasks do the same with their Kd).
            0 (the default): OCRA's zero acceleration.
    """

    frame: str = ""
    p_FC: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion_FC: tuple[float, float, float, float] | None = None
    mu: float = 1.0
    margin: float = 0.0
    num_facets: int = 6
    friction_cone: str = "linear"
    active: bool = True
    transition_time: float = DEFAULT_TRANSITION_TIME
    max_normal_force: float | None = None
    kd: float = 0.0

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.frame, str) or not self.frame:
            raise self.fail("frame", f"frame={self.frame!r}: name the robot frame")
        self.normalize_rows("kd", maximum=1000.0, unit="1/s")
        if np.ndim(self.kd):
            raise self.fail("kd", "kd is a scalar")
        self.normalize_rows("transition_time", maximum=60.0, unit="s")
        self.normalize_rows("max_normal_force", strict=True, allow_none=True, unit="N")
        self.normalize_vector("p_FC", 3)
        self.normalize_quaternion("quaternion_FC")
        self.normalize_rows("mu", minimum=0.0, strict=True, maximum=10.0)
        self.normalize_rows("margin", maximum=MAX_MARGIN, unit="N")
        if np.ndim(self.mu) or np.ndim(self.margin):
            raise self.fail("mu", "mu and margin are scalars")
        if isinstance(self.num_facets, bool) or int(self.num_facets) != self.num_facets:
            raise self.fail("num_facets", f"num_facets={self.num_facets!r}: expected an integer")
        if self.num_facets < 3:
            raise self.fail("num_facets", f"num_facets={self.num_facets!r}: expected >= 3")
        self._set("num_facets", int(self.num_facets))
        if self.friction_cone not in FRICTION_CONES:
            raise self.fail(
                "friction_cone",
                f"friction_cone={self.friction_cone!r}: valid choices are {FRICTION_CONES}",
            )
        self._set("active", bool(self.active))

    @classmethod
    def spec_fields(cls, spec) -> dict:
        fields = {"name": spec.name, "source": spec.source, "lines": dict(spec.lines)}
        fields.update(spec.params)
        fields["frame"] = spec.segment
        if spec.offset is not None:
            fields["p_FC"] = spec.offset.position
            fields["quaternion_FC"] = spec.offset.quaternion
        return fields

    @classmethod
    def from_spec(cls, spec):
        return cls(**cls.spec_fields(spec))


class ContactTerm(ConstraintTerm):
    """The base of contact terms: one force block, the friction and activation parameters.

    Subclasses set :attr:`force_size` before calling this constructor and
    implement :meth:`jacobian` and :meth:`constraints`.
    """

    force_size: int

    def __init__(self, config: ContactConfig, model, build=None):
        super().__init__(config, model, build)
        self.force_block = force_block(config.name)
        self.blocks = {self.force_block: self.force_size}
        q_FC = config.quaternion_FC
        self.R_FC = DEFAULT_R_FC.copy() if q_FC is None else quaternion_to_matrix(q_FC)
        if build is not None and build.friction_cone is not None:
            self.friction_cone = build.friction_cone
        else:
            self.friction_cone = config.friction_cone
        self.exact_cone = self.friction_cone == "exact"
        #: Whether (de)activation ramps through a normal-force cap row.
        self.ramped = config.transition_time > 0
        self._kd = float(config.kd)
        if config.max_normal_force is not None:
            self.max_normal_force = float(config.max_normal_force)
        else:  # the robot's weight (no model: a term made alone, for its geometry)
            self.max_normal_force = np.inf if model is None else model.total_mass * 9.81

    def parameter_specs(self) -> list[ParameterSpec]:
        c = self.config
        return [
            ParameterSpec(
                "active",
                np.array([1.0 if c.active else 0.0]),
                "-",
                check_flag,
                port=True,
                doc="1: a support (pushes, does not move); 0: no force, free to move",
                ramp=True,
            ),
            ParameterSpec("mu", np.array([c.mu]), "-", check_positive, doc="friction coefficient"),
            ParameterSpec(
                "margin", np.array([c.margin]), "N", check_nonnegative, doc="cone margin"
            ),
        ]

    def jacobian(self, state) -> ContactJacobian:
        """How this contact's forces enter the equation of motion, this tick."""
        raise NotImplementedError

    def cap_row_block(self):
        """The declared shape of the normal-force cap (when (de)activation ramps)."""
        from ocra_drake.terms import RowBlock

        return RowBlock(f"{self.config.name}/normal_force_cap", 1, (self.force_block,))

    def normal_force_cap(self, R_WC: np.ndarray, activity: float):
        """Σ_i (−z_C)·f_i ≤ activity · max_normal_force (free when activity is 1)."""
        from ocra_drake.terms import LinearConstraint

        points = self.force_size // 3
        row = -R_WC[:, 2]
        row = (np.tile(row, points) if points > 1 else row)[None, :]
        upper = np.inf if activity >= 1.0 else activity * self.max_normal_force
        return LinearConstraint(
            f"{self.config.name}/normal_force_cap",
            {self.force_block: row},
            _NO_LOWER,
            np.array([upper]),
        )

    def kernel_contact(self, kind: str, inputs: dict, fields: dict, pack) -> KernelEntry | None:
        """A contact's entry in the compiled assembly: its own inputs and fields plus the
        ones every contact has (activation, friction, cone, cap); None for an exact
        cone (a second-order cone: the Python assembly, for Clarabel)."""
        if self.exact_cone:
            return None

        def pack_all(state, params, views):
            views["active"][0] = params["active"][0]
            views["mu"][0] = params["mu"][0]
            views["margin"][0] = params["margin"][0]
            pack(state, views)

        roles = ["cone", "zero", "no_motion"] + (["cap"] if self.ramped else [])
        return KernelEntry(
            kind,
            {**inputs, "active": 1, "mu": 1, "margin": 1},
            {
                **fields,
                "facets": int(self.config.num_facets),
                "kd": float(self._kd),
                "ramped": bool(self.ramped),
                "max_normal": float(self.max_normal_force),
                "R_FC": self.R_FC.ravel().tolist(),
            },
            pack_all,
            tuple(roles),
        )

    def support_points(self) -> np.ndarray:
        """(k, 3) points of F, m, where this contact may push (its support region's
        corners); the monitor of ``ocra_drake.sim`` checks the centre of pressure
        against their convex hull."""
        return np.asarray(self.config.p_FC, dtype=float).reshape(1, 3)


class ContactSystem(ConstraintSystem):
    """The Drake system of a contact: constraints and Jacobian outputs.

    .. pydrake_system::

        name: ContactSystem
        input_ports:
        - robot_state
        - active (optional)
        output_ports:
        - command
        - constraints
        - jacobian

    ``active`` (1: support, 0: no force) overrides the parameter of the
    same name when connected.
    """

    def __init__(self, *, model, config=None, build=None, **fields):
        super().__init__(model=model, config=config, build=build, **fields)
        term = self.term
        self.transition_time = self.config.transition_time
        self.force_block = term.force_block
        self.jacobian_output = self.DeclareAbstractOutputPort(
            "jacobian",
            alloc=lambda: AbstractValue.Make(
                ContactJacobian(term.force_block, np.zeros((term.force_size, model.nv)))
            ),
            calc=self._calc_jacobian,
        )

    @property
    def frame_name(self) -> str:
        return self.config.frame

    def _calc_jacobian(self, context, output) -> None:
        output.set_value(self.term.jacobian(self.robot_state_input.Eval(context)))

    def set_active(self, context, active: bool) -> None:
        """Activates (may push, may not move) or deactivates (no force) the contact."""
        self.set_parameter(context, "active", 1.0 if active else 0.0)

    def is_active(self, context) -> bool:
        return bool(self.parameters.get(context, "active")[0] > 0.0)

    def set_friction(self, context, *, mu: float | None = None, margin: float | None = None):
        """Changes the friction coefficient and/or the cone margin (N) in this context."""
        if mu is not None:
            self.set_parameter(context, "mu", mu)
        if margin is not None:
            self.set_parameter(context, "margin", margin)

    def friction(self, context) -> tuple[float, float]:
        """(mu, margin in N) in this context."""
        return (
            float(self.parameters.get(context, "mu")[0]),
            float(self.parameters.get(context, "margin")[0]),
        )

"""Joint velocity limits as bounds on the actuated joints' accelerations (on by default).

With the acceleration a held for one control period Δt, the next velocity
is v + Δt a, so keeping it within s·[v_min, v_max] (s = ``scale``) is

    (s v_min − v) / Δt ≤ a ≤ (s v_max − v) / Δt,

one row on the ``DV`` block per actuated joint with a finite velocity limit
(the unlimited side is ±inf).

Feasibility: inside the limits the bounds contain a = 0 and cost nothing.
A joint that is already faster than its limit (a push, a model error) would
be asked to lose the excess in one period, e.g. 0.1 rad/s in 1 ms is
100 rad/s², more than a heavy joint can do, and the QP would be infeasible.
So the demanded deceleration is capped by the maximal braking deceleration
Ā⁺, Ā⁻ of :mod:`~ocra_drake.constraints.joint_position_limits` (from the
torque limits, the mass matrix and the bias at the current state):
upper = max((s v_max − v)/Δt, −Ā⁺) and lower = min((s v_min − v)/Δt, Ā⁻).
The joint then slows down at Ā per period until it is back within its
limit; lower ≤ upper always holds (s v_min ≤ s v_max and −Ā⁺ < 0 < Ā⁻).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.base import ConstraintConfig, ConstraintSystem
from ocra_drake.constraints.joint_position_limits import (
    DEFAULT_BRAKING_FRACTION,
    DEFAULT_MIN_DECELERATION,
    JointBoundsTerm,
    check_scalar_field,
    inertia_scaled_rows_key,
    joint_chains,
    joint_limits_entry,
    predicted_joint_state,
)
from ocra_drake.model import Requirements
from ocra_drake.registry import Kind, ParamKind, XmlParam, XmlRules
from ocra_drake.terms import DV, RowBlock


@dataclass(frozen=True, kw_only=True)
class JointVelocityLimitsConfig(ConstraintConfig):
    """Joint velocity limits as acceleration bounds.

    Attributes:
        scale: Fraction s ∈ (0, 1] of the model's velocity limits to keep to.
        braking_fraction: Fraction ∈ (0, 1] of the torque left after the bias
            that the cap on the demanded deceleration counts on.
        min_deceleration: Floor of that cap, rad/s² (> 0).

    v is the velocity the command will act on
    (:func:`~ocra_drake.constraints.joint_position_limits.predicted_joint_state`).
    """

    #: Left out by ``WholeBodyController(joint_limits=False)``.
    joint_limit: ClassVar[bool] = True

    scale: float = 1.0
    braking_fraction: float = DEFAULT_BRAKING_FRACTION
    min_deceleration: float = DEFAULT_MIN_DECELERATION

    def validate(self) -> None:
        super().validate()
        check_scalar_field(self, "scale", minimum=0.0, strict=True, maximum=1.0)
        check_scalar_field(self, "braking_fraction", minimum=0.0, strict=True, maximum=1.0)
        check_scalar_field(self, "min_deceleration", minimum=0.0, strict=True, unit="rad/s²")


class JointVelocityLimitsTerm(JointBoundsTerm):
    """(s v_min − v)/Δt ≤ ν̇_j ≤ (s v_max − v)/Δt for each actuated joint j with a velocity limit."""

    requirements = Requirements(dynamics=True)

    def __init__(self, config: JointVelocityLimitsConfig, model, build=None):
        super().__init__(config, model, build)
        build = registry.BuildContext() if build is None else build
        self.period = float(build.period)
        #: The loop's command delay (the rows of the commands in flight it packs).
        self.command_delay_periods = int(build.command_delay_periods)
        v_index = model.actuated_velocity_indices
        lower = config.scale * model.velocity_lower[v_index]
        upper = config.scale * model.velocity_upper[v_index]
        #: τ indices of the constrained joints (one row each).
        self.joints = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
        self.v_index = v_index[self.joints]
        self.q_index = model.actuated_position_indices[self.joints]
        self.v_lower, self.v_upper = lower[self.joints], upper[self.joints]
        scale = float(build.torque_limit_scale)
        #: The scaled torque limits of every actuated joint, N·m.
        self.tau_min, self.tau_max = scale * model.torque_min, scale * model.torque_max
        self.chains = joint_chains(model)
        m = len(self.joints)
        self.shape = (
            RowBlock(config.name, m, (DV,), shared_rows=inertia_scaled_rows_key(self.v_index)),
        )

    def bounds(self, state) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) acceleration bounds of the constrained joints, rad/s²."""
        c = self.config
        _, _, v = predicted_joint_state(state, self.q_index, self.v_index, self.period)
        A = self.chains.decelerations(
            state, self.tau_min, self.tau_max, c.braking_fraction, c.min_deceleration
        ).select(self.joints)
        upper = np.maximum((self.v_upper - v) / self.period, -A.maximal_plus)
        lower = np.minimum((self.v_lower - v) / self.period, A.maximal_minus)
        return lower, upper

    def kernel_entry(self):
        """The kernel's "joint_velocity_limits" (the same bounds, computed in C++)."""
        return joint_limits_entry(self, "joint_velocity_limits", {})


class JointVelocityLimits(ConstraintSystem):
    """Keeps every actuated joint within (a fraction of) its velocity limits.

    Ports: those of every constraint (:class:`~ocra_drake.constraints.base.ConstraintSystem`).
    """

    Config = JointVelocityLimitsConfig
    Term = JointVelocityLimitsTerm


INFO = registry.register(
    registry.TypeInfo(
        name="JointVelocityLimits",
        kind=Kind.CONSTRAINT,
        config=JointVelocityLimitsConfig,
        system=JointVelocityLimits,
        summary="joint velocity limits as one-step acceleration bounds, optionally scaled "
        "(on by default)",
        xml=XmlRules(
            params={
                "scale": XmlParam(ParamKind.POSITIVE),
                "brakingFraction": XmlParam(ParamKind.POSITIVE, field="braking_fraction"),
                "minDeceleration": XmlParam(
                    ParamKind.POSITIVE, field="min_deceleration", unit="rad/s²"
                ),
                "enabled": XmlParam(ParamKind.BOOL),
            }
        ),
        default=True,
        example='<constraint type="{type}"><params scale="0.9"/></constraint>',
    )
)

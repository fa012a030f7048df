"""Actuator torque limits τ_min ≤ τ ≤ τ_max (OCRA's torque limits, on by default)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.constraints.base import ConstraintConfig, ConstraintSystem, ConstraintTerm
from ocra_drake.registry import Kind, ParamKind, XmlParam, XmlRules
from ocra_drake.terms import TAU, ConstraintSet, KernelEntry, LinearConstraint, RowBlock


@dataclass(frozen=True, kw_only=True)
class TorqueLimitsConfig(ConstraintConfig):
    """Torque limits.

    Attributes:
        scale: Fraction of the actuators' effort limits the controller may
            use, in (0, 1]; None: the controller's ``torque_limit_scale``. The
            smaller of the two applies (the controller's output clip uses its own).
    """

    scale: float | None = None

    def validate(self) -> None:
        super().validate()
        if self.scale is not None:
            self.normalize_rows("scale", minimum=0.0, strict=True, maximum=1.0)


class TorqueLimitsTerm(ConstraintTerm):
    """scale·τ_min ≤ τ ≤ scale·τ_max, from the model's effort limits."""

    def __init__(self, config: TorqueLimitsConfig, model, build=None):
        super().__init__(config, model, build)
        scale = config.scale
        controller_scale = 1.0 if build is None else build.torque_limit_scale
        # The controller clips its output (and its fallback) at its own scale: a task
        # set's larger scale would let the QP plan torques the clip then cuts.
        scale = controller_scale if scale is None else min(float(scale), controller_scale)
        self.scale = float(scale)
        self.lower = scale * model.torque_min
        self.upper = scale * model.torque_max
        self.shape = (RowBlock(config.name, model.na, (TAU,), bounds=tuple(range(model.na))),)
        self._set = ConstraintSet(
            config.name,
            [LinearConstraint(config.name, {TAU: np.eye(model.na)}, self.lower, self.upper)],
        )

    def constraints(self, state, params) -> ConstraintSet:
        return self._set

    def kernel_entry(self):
        """The kernel's "fixed" constraint on τ (constant rows and bounds)."""
        fields = {
            "block": 1,
            "A": np.eye(self.model.na),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
        }
        return KernelEntry("fixed", {}, fields, lambda state, params, views: None, ("where",))


class TorqueLimits(ConstraintSystem):
    """Bounds every actuator torque by (a fraction of) the model's effort limits.

    Ports: those of every constraint (:class:`~ocra_drake.constraints.base.ConstraintSystem`).
    """

    Config = TorqueLimitsConfig
    Term = TorqueLimitsTerm


INFO = registry.register(
    registry.TypeInfo(
        name="TorqueLimits",
        kind=Kind.CONSTRAINT,
        config=TorqueLimitsConfig,
        system=TorqueLimits,
        summary="actuator effort limits, optionally scaled (on by default)",
        xml=XmlRules(
            params={"scale": XmlParam(ParamKind.POSITIVE), "enabled": XmlParam(ParamKind.BOOL)}
        ),
        default=True,
        example='<constraint type="{type}"><params scale="0.8"/></constraint>',
    )
)

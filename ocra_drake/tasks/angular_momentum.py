"""Centroidal angular-momentum task: ‖A ν̇ + Ȧν − k̇_des‖² (a standard of humanoid balance).

k is the robot's angular momentum about its center of mass G, in world
axes, N·m·s: k = A(q) ν with A the rotational rows of the centroidal
momentum matrix, and k̇ = A ν̇ + Ȧν (see
:class:`~ocra_drake.model.CentroidalKinematics`). The task asks

    k̇_des = k̇_ref + Kp (k_ref − k),      Kp in 1/s,

a first-order law (k is itself a rate, so no derivative gain). With the
default k_ref = 0 it damps the whole-body rotation (time constant 1/Kp),
the complement of a CoM task on the linear momentum. OCRA had no such task.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.config import rows_of
from ocra_drake.model import Requirements
from ocra_drake.parameters import ParameterSpec, check_nonnegative
from ocra_drake.registry import (
    AXES_PARAM,
    TASK_PARAMS,
    VECTOR3,
    Kind,
    ParamKind,
    XmlParam,
    XmlRules,
)
from ocra_drake.tasks.base import TaskConfig, TaskSystem, TaskTerm, parse_axes
from ocra_drake.terms import DV


@dataclass(frozen=True, kw_only=True)
class AngularMomentumTaskConfig(TaskConfig):
    """An angular-momentum task.

    Attributes:
        kp: Gain of the law, 1/s, scalar or one per row (required).
        axes: World axes to control, e.g. "XY"; None for all three.
        desired: (3,) desired k_ref, N·m·s, world axes (all three whatever
            ``axes`` selects); None: 0.
    """

    kp: float | tuple[float, ...] | None = None
    axes: str | None = None
    desired: tuple[float, float, float] | None = None

    def validate(self) -> None:
        super().validate()
        self.normalize_rows("kp", unit="1/s")
        parse_axes(self)
        self.normalize_vector("desired", 3)
        m = len(self.axes or "XYZ")
        for name in ("kp", "weight"):
            value = getattr(self, name)
            if np.ndim(value) and np.size(value) != m:
                raise self.fail(
                    name, f"{name}={value!r}: expected a scalar or one value per axis ({m})"
                )

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        if spec.desired is not None:
            # An attribute that is not given is 0.
            fields["desired"] = np.nan_to_num(spec.desired.values, nan=0.0)
        return cls(**fields)


class AngularMomentumTerm(TaskTerm):
    """‖A ν̇ + Ȧν − (k̇_ref + Kp (k_ref − k))‖² on the selected world axes.

    The reference is [k_ref (3) N·m·s; k̇_ref (3) N·m], all three axes.
    """

    reference_size = 6

    def __init__(self, config: AngularMomentumTaskConfig, model, build=None):
        super().__init__(config, model, build)
        self.rows = parse_axes(config)
        self.num_rows = len(self.rows)
        self.requirements = Requirements(centroidal=True)

    def parameter_specs(self) -> list[ParameterSpec]:
        return [
            ParameterSpec(
                "kp", rows_of(self.config.kp, self.num_rows), "1/s", check_nonnegative, doc="gain"
            ),
            *super().parameter_specs(),
        ]

    def initial_reference(self, state) -> np.ndarray:
        desired = self.config.desired
        k_ref = np.zeros(3) if desired is None else np.asarray(desired, dtype=float)
        return np.concatenate([k_ref, np.zeros(3)])

    def desired_rate(self, state, reference, kp) -> np.ndarray:
        """k̇_des = k̇_ref + Kp (k_ref − k), selected rows, N·m."""
        k = state.centroidal.k
        rows = self.rows
        return reference[3:][rows] + kp * (reference[:3] - k)[rows]

    def objective(self, state, reference, params):
        centroidal = state.centroidal
        rows = self.rows
        b = self.desired_rate(state, reference, params["kp"]) - centroidal.Adot_v[rows]
        A = centroidal.A if rows.size == 3 else centroidal.A[rows]
        return self.make_objective({DV: A}, b, params)

    def error(self, state, reference) -> np.ndarray:
        """k_ref − k on the selected rows, N·m·s."""
        return (reference[:3] - state.centroidal.k)[self.rows]


class AngularMomentumTask(TaskSystem):
    """Tracks the centroidal angular momentum k (about the CoM, world axes).

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [k_ref (3) N·m·s; k̇_ref (3) N·m] (all three axes);
    unconnected, the task holds its desired k (0 by default, i.e. it damps
    the angular momentum). ``error`` is k_ref − k (selected axes, N·m·s).
    """

    Config = AngularMomentumTaskConfig
    Term = AngularMomentumTerm


INFO = registry.register(
    registry.TypeInfo(
        name="AngularMomentum",
        kind=Kind.TASK,
        config=AngularMomentumTaskConfig,
        system=AngularMomentumTask,
        summary="centroidal angular momentum about the CoM, world axes subset (1st-order law)",
        xml=XmlRules(
            params={"kp": XmlParam(ParamKind.NONNEGATIVE, unit="1/s"), **TASK_PARAMS, **AXES_PARAM},
            desired=VECTOR3,
        ),
        example='<task name="MomentumDamping" type="{type}"><params kp="10" weight="0.01"/></task>',
    )
)

"""Disturbances applied to the simulated robot: pushes on a body."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from ocra_drake.exceptions import InvalidInputError


class PushSource(LeafSystem):
    """Pushes: constant forces on bodies of a plant during time windows.

    .. pydrake_system::

        name: PushSource
        output_ports:
        - spatial_forces

    ``spatial_forces`` is a list of ``ExternallyAppliedSpatialForce`` for the
    plant's ``applied_spatial_force`` input: each push acting at the current
    time, at its body's origin, in world axes.

    Args:
        plant: The simulated plant.
        pushes: (body name, force (3,) N in world axes, start s, duration s), each.

    Raises:
        InvalidInputError: naming a bad push (unknown body, non-finite force,
            negative time).
    """

    def __init__(self, *, plant, pushes):
        super().__init__()
        self._pushes = []
        for body_name, force, start, duration in pushes:
            if not plant.HasBodyNamed(body_name):
                raise InvalidInputError(f"push: no body {body_name!r} in the simulated plant")
            force = np.asarray(force, dtype=float).reshape(-1)
            if force.shape != (3,) or not np.all(np.isfinite(force)):
                raise InvalidInputError(f"push on {body_name!r}: force={force!r}: expected 3 N")
            if not (np.isfinite(start) and start >= 0 and np.isfinite(duration) and duration > 0):
                raise InvalidInputError(
                    f"push on {body_name!r}: start={start!r}, duration={duration!r}: expected "
                    "start >= 0 and duration > 0 s"
                )
            body = plant.GetBodyByName(body_name)
            self._pushes.append((body.index(), force, float(start), float(start + duration)))
        self.spatial_forces_output = self.DeclareAbstractOutputPort(
            "spatial_forces",
            alloc=lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            calc=self._calc_forces,
        )

    def _calc_forces(self, context, output) -> None:
        t = context.get_time()
        forces = []
        for body_index, force, start, stop in self._pushes:
            if start <= t < stop:
                applied = ExternallyAppliedSpatialForce()
                applied.body_index = body_index
                applied.p_BoBq_B = np.zeros(3)
                applied.F_Bq_W = SpatialForce(np.zeros(3), force)
                forces.append(applied)
        output.set_value(forces)


class QpOutage(LeafSystem):
    """A solver outage on purpose: 0 on the ``qp_enabled`` output during a time window.

    .. pydrake_system::

        name: QpOutage
        output_ports:
        - qp_enabled

    Args:
        start: When the outage starts, s (≥ 0).
        duration: How long it lasts, s (> 0).
    """

    def __init__(self, *, start: float, duration: float):
        super().__init__()
        if not (np.isfinite(start) and start >= 0 and np.isfinite(duration) and duration > 0):
            raise InvalidInputError(
                f"solver outage: start={start!r}, duration={duration!r}: expected start >= 0 "
                "and duration > 0 s"
            )
        self._window = (float(start), float(start + duration))
        self.qp_enabled_output = self.DeclareVectorOutputPort("qp_enabled", 1, self._calc)

    def _calc(self, context, output) -> None:
        start, stop = self._window
        output.SetAtIndex(0, 0.0 if start <= context.get_time() < stop else 1.0)

"""Sensors of a simulated plant, shaped like what the controller's tasks measure.

:class:`ContactWrenchSensor` sums the contact forces that a simulated
:class:`~pydrake.multibody.plant.MultibodyPlant` applies to one body: the
reading a :class:`~ocra_drake.tasks.contact_wrench.ContactWrenchTask`
expects on its ``measured`` input (``ocra_drake.sim`` wires one per task).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from ocra_drake.exceptions import InvalidInputError, ModelError
from ocra_drake.rotations import cross


class ContactWrenchSensor(LeafSystem):
    """The total contact wrench on the body of a frame F, from the plant's contact results.

    .. pydrake_system::

        name: ContactWrenchSensor
        input_ports:
        - contact_results
        - body_poses
        output_ports:
        - wrench

    - ``contact_results``: the plant's ``contact_results`` output.
    - ``body_poses``: the plant's ``body_poses`` output (for F's origin Fo).
    - ``wrench``: [M (3) N·m; F (3) N] with ``moment``, else [F (3) N]: the
      sum of the point-contact forces on F's body (force *on the robot*,
      world axes) and their moment about Fo, M = Σ (p_WC − p_WFo) × f_C.

    Every contact of F's body counts, whatever robot frame a task declared
    it on. Only point-pair contact results are summed (Drake's point contact
    model, which ``ocra_drake.robots.icub.add_icub_simulation`` uses); a
    hydroelastic contact raises :class:`~ocra_drake.exceptions.InvalidInputError`
    rather than being left out silently. With a discrete plant the results
    are those of the last plant step.

    Args:
        plant: The simulated plant (finalized).
        frame: The frame F, or its name.
        moment: Also output the moment about Fo.
        model_instance: The model instance to look ``frame`` up in, or None
            for a name unique in the plant.

    Raises:
        ModelError: when the plant has no frame of that name.
    """

    def __init__(self, *, plant, frame, moment: bool = False, model_instance=None):
        super().__init__()
        if isinstance(frame, str):
            has = (
                plant.HasFrameNamed(frame)
                if model_instance is None
                else plant.HasFrameNamed(frame, model_instance)
            )
            if not has:
                raise ModelError(f"ContactWrenchSensor: the plant has no frame {frame!r}")
            frame = (
                plant.GetFrameByName(frame)
                if model_instance is None
                else plant.GetFrameByName(frame, model_instance)
            )
        self.frame_name = frame.name()
        self.moment = bool(moment)
        self._body = frame.body().index()
        self._X_BF = frame.GetFixedPoseInBodyFrame()
        self.set_name(f"ContactWrenchSensor({self.frame_name})")
        self.contact_results_input = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self.body_poses_input = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.wrench_output = self.DeclareVectorOutputPort(
            "wrench", 6 if self.moment else 3, self._calc_wrench
        )

    def connect(self, builder, plant) -> None:
        """Connects the inputs to ``plant``'s outputs in ``builder``."""
        builder.Connect(plant.get_contact_results_output_port(), self.contact_results_input)
        builder.Connect(plant.get_body_poses_output_port(), self.body_poses_input)

    def _calc_wrench(self, context, output) -> None:
        results = self.contact_results_input.Eval(context)
        if results.num_hydroelastic_contacts() > 0:
            raise InvalidInputError(
                f"{self.get_name()}: the plant reports hydroelastic contacts; this sensor sums "
                "point-pair contact results only"
            )
        force = np.zeros(3)
        moment = np.zeros(3)
        p_WFo = None
        if self.moment:
            X_WB: RigidTransform = self.body_poses_input.Eval(context)[int(self._body)]
            p_WFo = X_WB.multiply(self._X_BF).translation()
        body = self._body
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            # contact_force() is the force on body B, at the contact point.
            if info.bodyB_index() == body:
                f = info.contact_force()
            elif info.bodyA_index() == body:
                f = -info.contact_force()
            else:
                continue
            force += f
            if p_WFo is not None:
                moment += cross(info.contact_point() - p_WFo, f)
        output.SetFromVector(np.concatenate([moment, force]) if self.moment else force)

"""Orientation task of a frame (OCRA's ``Orientation``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import Requirements
from ocra_drake.registry import AXES_PARAM, GAIN_PARAMS, QUATERNION, TASK_PARAMS, Kind, XmlRules
from ocra_drake.rotations import matrix_to_quaternion, quaternion_to_matrix, rotation_error
from ocra_drake.tasks.base import (
    AccelerationTerm,
    ServoTaskConfig,
    TaskKinematics,
    TaskSystem,
    parse_axes,
)
from ocra_drake.terms import KernelEntry, pack_servo, servo_inputs


def check_reference_quaternion(task_name: str, quat: np.ndarray) -> None:
    if not np.linalg.norm(quat) > 1e-9:
        raise InvalidInputError(
            f"task {task_name!r}: the reference quaternion {quat!r} (input port "
            f"'reference' or desired value) has zero norm"
        )


@dataclass(frozen=True, kw_only=True)
class OrientationTaskConfig(ServoTaskConfig):
    """An orientation task.

    Attributes:
        frame: Name of the robot frame F (OCRA's ``segment``).
        quaternion_FB: (w, x, y, z) orientation of the controlled frame B in
            F (OCRA's offset orientation); None for B = F.
        axes: World rotation axes to control; None for all three.
        desired: (w, x, y, z) desired orientation of B in the world, or None
            to hold the start orientation.
    """

    frame: str = ""
    quaternion_FB: tuple[float, float, float, float] | None = None
    axes: str | None = None
    desired: tuple[float, float, float, float] | None = None

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.frame, str) or not self.frame:
            raise self.fail("frame", f"frame={self.frame!r}: name the robot frame")
        self.normalize_quaternion("quaternion_FB")
        self.normalize_quaternion("desired")

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        fields["frame"] = spec.segment
        if spec.offset is not None:
            fields["quaternion_FB"] = spec.offset.quaternion
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
        return cls(**fields)


class OrientationTerm(AccelerationTerm):
    """ε = log(R_WD R_WBᵀ) (rotation vector, world axes), ε̇ = ω_ref − ω_WB,
    rows ω̇_WB = J_ω ν̇ + J̇_ω ν on the selected axes.

    The reference is [quaternion of D in W (w, x, y, z) (4); ω_ref (3)
    rad/s; ω̇_ref (3) rad/s²].
    """

    value_size = 4
    rate_size = 3

    def __init__(self, config: OrientationTaskConfig, model, build=None):
        self.rows = parse_axes(config)
        self.num_rows = len(self.rows)
        super().__init__(config, model, build)
        q_FB = config.quaternion_FB
        self.R_FB = np.eye(3) if q_FB is None else quaternion_to_matrix(q_FB)
        self.requirements = Requirements(frames=(config.frame,))

    def kinematics(self, state) -> TaskKinematics:
        frame = state.frame(self.config.frame)
        rows = self.rows
        return TaskKinematics(
            value=frame.R_WF @ self.R_FB,
            velocity=frame.w_WF[rows],
            J=frame.J[rows],
            Jdot_v=frame.Jdot_v[rows],
        )

    def hold_value(self, kinematics):
        return matrix_to_quaternion(kinematics.value)

    def value_difference(self, value_a, value_b):
        return rotation_error(value_a, value_b)

    def resolve_desired(self, current, desired, relative):
        return desired / np.linalg.norm(desired)

    def kernel_entry(self):
        """The kernel's "rotation_task": R_WF, ω, J_ω, J̇_ω ν of the frame."""
        nv, frame_name, name = self.model.nv, self.config.frame, self.config.name

        def pack(state, command, views):
            frame = state.frame(frame_name)
            check_reference_quaternion(name, command.reference[:4])
            views["R"][...] = frame.R_WF
            views["w"][:] = frame.w_WF
            views["J"][...] = frame.J[:3]
            views["jd"][:] = frame.Jdot_v[:3]
            pack_servo(command, views)

        return KernelEntry(
            "rotation_task",
            {"R": (3, 3), "w": 3, "J": (3, nv), "jd": 3, **servo_inputs(self)},
            {"axes": [int(i) for i in self.rows], "R_FB": self.R_FB.ravel().tolist()},
            pack,
        )

    def error_terms(self, kinematics, reference):
        quat, w_ref, dw_ref = self.split_reference(reference)
        check_reference_quaternion(self.config.name, quat)
        rows = self.rows
        e = rotation_error(quaternion_to_matrix(quat), kinematics.value)
        return e[rows], w_ref[rows] - kinematics.velocity, dw_ref[rows]


class OrientationTask(TaskSystem):
    """Tracks the orientation R_WB of a frame B fixed in a robot frame F.

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [quaternion of D in W (w, x, y, z) (4); ω_ref (3) rad/s;
    ω̇_ref (3) rad/s²].
    """

    Config = OrientationTaskConfig
    Term = OrientationTerm


INFO = registry.register(
    registry.TypeInfo(
        name="Orientation",
        kind=Kind.TASK,
        config=OrientationTaskConfig,
        system=OrientationTask,
        summary="orientation of a frame, log-map error in world axes (PD law)",
        xml=XmlRules(
            params={**GAIN_PARAMS, **TASK_PARAMS, **AXES_PARAM}, segment=True, desired=QUATERNION
        ),
        aliases={"SegOrientationTaskManager": registry.AliasRule()},
        example='<task name="Torso" type="{type}"><segment>torso</segment>'
        '<params kp="10" weight="0.002"/></task>',
    )
)

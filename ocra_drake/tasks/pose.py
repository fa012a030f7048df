"""Pose task: position (axes subset) and orientation of a frame with an offset (OCRA's ``Pose``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake import registry
from ocra_drake.model import Requirements
from ocra_drake.registry import AXES_PARAM, GAIN_PARAMS, POSE, TASK_PARAMS, Kind, XmlRules
from ocra_drake.rotations import matrix_to_quaternion, quaternion_to_matrix, rotation_error
from ocra_drake.tasks.base import (
    AccelerationTerm,
    ServoTaskConfig,
    TaskKinematics,
    TaskSystem,
    parse_axes,
)
from ocra_drake.tasks.orientation import check_reference_quaternion
from ocra_drake.terms import KernelEntry, pack_servo, servo_inputs


@dataclass(frozen=True, kw_only=True)
class PoseTaskConfig(ServoTaskConfig):
    """A pose task: the point P (origin of B) and the orientation of B, fixed in frame F.

    Attributes:
        frame: Name of the robot frame F (OCRA's ``segment``).
        p_FP: (3,) position of the controlled frame B's origin P in F, m.
        quaternion_FB: (w, x, y, z) orientation of B in F; None for B = F.
        axes: World axes of the position rows, e.g. "XZ"; None for all three.
            The orientation rows are always the three world rotation axes.
        desired: (7,) desired pose of B in the world: position (m; NaN
            entries: the start value) then (w, x, y, z) (NaN: the start
            orientation), or None to hold the start pose.
    """

    frame: str = ""
    p_FP: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion_FB: tuple[float, float, float, float] | None = None
    axes: str | None = None
    desired: tuple[float, ...] | None = None

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.frame, str) or not self.frame:
            raise self.fail("frame", f"frame={self.frame!r}: name the robot frame")
        self.normalize_vector("p_FP", 3)
        self.normalize_quaternion("quaternion_FB")
        self.normalize_vector("desired", 7, nan_ok=True)
        if self.desired is not None:
            quat = np.asarray(self.desired[3:])
            if not np.isnan(quat).any():
                norm = np.linalg.norm(quat)
                if not norm > 1e-9:
                    raise self.fail("desired", f"desired quaternion {tuple(quat)!r} has zero norm")
                self._set("desired", (*self.desired[:3], *(quat / norm).tolist()))

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        fields["frame"] = spec.segment
        if spec.offset is not None:
            fields["p_FP"] = spec.offset.position
            fields["quaternion_FB"] = spec.offset.quaternion
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
        return cls(**fields)


class PoseTerm(AccelerationTerm):
    """Rows [selected position axes of P; the three rotation axes of B], world axes.

    ε = [(p_ref − p_WP)[axes]; log(R_WD R_WBᵀ)], ε̇ = [(v_ref − v_WP)[axes];
    ω_ref − ω_WB]. The reference is [p (3) m; quaternion (w, x, y, z) (4);
    v (3) m/s; ω (3) rad/s; a (3) m/s²; ω̇ (3) rad/s²].
    """

    value_size = 7
    rate_size = 6

    def __init__(self, config: PoseTaskConfig, model, build=None):
        self.axes = parse_axes(config)
        self.rows = np.concatenate([self.axes, np.arange(3, 6)])
        self.num_rows = len(self.rows)
        super().__init__(config, model, build)
        q_FB = config.quaternion_FB
        self.R_FB = np.eye(3) if q_FB is None else quaternion_to_matrix(q_FB)
        self.point_key = Requirements.point(config.frame, config.p_FP)
        self.requirements = Requirements(points=(self.point_key,), frames=(config.frame,))

    def kinematics(self, state) -> TaskKinematics:
        point = state.point(self.point_key)
        frame = state.frame(self.config.frame)
        axes = self.axes
        return TaskKinematics(
            value=(point.p_WP, frame.R_WF @ self.R_FB),
            velocity=np.concatenate([point.v_WP[axes], frame.w_WF]),
            J=np.vstack([point.J_WP[axes], frame.J[:3]]),
            Jdot_v=np.concatenate([point.Jdot_v[axes], frame.Jdot_v[:3]]),
        )

    def value_difference(self, value_a, value_b):
        return np.concatenate([value_a[0] - value_b[0], rotation_error(value_a[1], value_b[1])])

    def hold_value(self, kinematics):
        p, R = kinematics.value
        return np.concatenate([p, matrix_to_quaternion(R)])

    def resolve_desired(self, current, desired, relative):
        out = current.copy()
        position = desired[:3]
        out[:3] = np.where(np.isnan(position), current[:3], position)
        if not np.isnan(desired[3:]).any():
            out[3:] = desired[3:] / np.linalg.norm(desired[3:])
        return out

    def kernel_entry(self):
        """The kernel's "pose_task": the point's p, v, J, J̇ν and the frame's R_WF, ω,
        J_ω, J̇_ω ν."""
        nv, key, frame_name, name = (
            self.model.nv,
            self.point_key,
            self.config.frame,
            self.config.name,
        )

        def pack(state, command, views):
            point, frame = state.point(key), state.frame(frame_name)
            check_reference_quaternion(name, command.reference[3:7])
            views["p"][:] = point.p_WP
            views["v"][:] = point.v_WP
            views["Jp"][...] = point.J_WP
            views["jdp"][:] = point.Jdot_v
            views["R"][...] = frame.R_WF
            views["w"][:] = frame.w_WF
            views["Jw"][...] = frame.J[:3]
            views["jdw"][:] = frame.Jdot_v[:3]
            pack_servo(command, views)

        inputs = {"p": 3, "v": 3, "Jp": (3, nv), "jdp": 3, "R": (3, 3), "w": 3}
        inputs.update({"Jw": (3, nv), "jdw": 3, **servo_inputs(self)})
        return KernelEntry(
            "pose_task",
            inputs,
            {"axes": [int(i) for i in self.axes], "R_FB": self.R_FB.ravel().tolist()},
            pack,
        )

    def error_terms(self, kinematics, reference):
        value, rate, acc = self.split_reference(reference)
        check_reference_quaternion(self.config.name, value[3:])
        p, R = kinematics.value
        axes = self.axes
        e = np.concatenate(
            [(value[:3] - p)[axes], rotation_error(quaternion_to_matrix(value[3:]), R)]
        )
        reference_rate = np.concatenate([rate[:3][axes], rate[3:]])
        return e, reference_rate - kinematics.velocity, np.concatenate([acc[:3][axes], acc[3:]])


class PoseTask(TaskSystem):
    """Tracks the pose of a frame B fixed in a robot frame F: position and orientation.

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [p (3) m; quaternion (w, x, y, z) (4); v (3) m/s; ω (3)
    rad/s; a (3) m/s²; ω̇ (3) rad/s²]; the ``error`` rows are the selected
    position axes then the three rotation axes.
    """

    Config = PoseTaskConfig
    Term = PoseTerm


INFO = registry.register(
    registry.TypeInfo(
        name="Pose",
        kind=Kind.TASK,
        config=PoseTaskConfig,
        system=PoseTask,
        summary="position (world axes subset) and orientation of a frame with an offset (PD law)",
        xml=XmlRules(
            params={**GAIN_PARAMS, **TASK_PARAMS, **AXES_PARAM}, segment=True, desired=POSE
        ),
        aliases={"SegPoseTaskManager": registry.AliasRule()},
        example='<task name="RightHandPose" type="{type}"><segment>r_hand</segment>'
        '<offset x="0.05" y="0" z="0" qw="1" qx="0" qy="0" qz="0"/>'
        '<params kp="20" weight="0.1" axes="XYZ"/></task>',
    )
)

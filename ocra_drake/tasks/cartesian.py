"""Cartesian position task of a point fixed in a frame (OCRA's ``Cartesian``)."""

from __future__ import annotations

from dataclasses import dataclass

from ocra_drake import registry
from ocra_drake.model import Requirements
from ocra_drake.registry import AXES_PARAM, GAIN_PARAMS, POSITION, TASK_PARAMS, Kind, XmlRules
from ocra_drake.tasks.base import PositionTerm, ServoTaskConfig, TaskSystem


@dataclass(frozen=True, kw_only=True)
class CartesianTaskConfig(ServoTaskConfig):
    """A Cartesian task.

    Attributes:
        frame: Name of the robot frame F the point is fixed in (OCRA's ``segment``).
        p_FP: (3,) position of the point P in F, m (OCRA's offset).
        axes: World axes to control, e.g. "XZ"; None for all three.
        desired: (3,) desired p_WP in m (NaN entries: the start value), or None.
        desired_relative: ``desired`` is an offset from the start value.
    """

    frame: str = ""
    p_FP: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axes: str | None = None
    desired: tuple[float, float, float] | None = None
    desired_relative: bool = False

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.frame, str) or not self.frame:
            raise self.fail("frame", f"frame={self.frame!r}: name the robot frame")
        self.normalize_vector("p_FP", 3)
        self.normalize_vector("desired", 3, nan_ok=True)

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        fields["frame"] = spec.segment
        if spec.offset is not None:
            fields["p_FP"] = spec.offset.position
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
            fields["desired_relative"] = spec.desired.relative
        return cls(**fields)


class CartesianTerm(PositionTerm):
    """‖J_WP ν̇ + J̇ν − p̈_des‖² for the point P, on the selected world axes."""

    def __init__(self, config: CartesianTaskConfig, model, build=None):
        super().__init__(config, model, build)
        self.point_key = Requirements.point(config.frame, config.p_FP)
        self.requirements = Requirements(points=(self.point_key,))

    def point_kinematics(self, state):
        point = state.point(self.point_key)
        return point.p_WP, point.v_WP, point.J_WP, point.Jdot_v


class CartesianTask(TaskSystem):
    """Tracks the world position p_WP of a point P fixed in frame F (OCRA's segment + offset).

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [p_WP_ref (3); v_ref (3); a_ref (3)] in m, m/s, m/s².
    """

    Config = CartesianTaskConfig
    Term = CartesianTerm


INFO = registry.register(
    registry.TypeInfo(
        name="Cartesian",
        kind=Kind.TASK,
        config=CartesianTaskConfig,
        system=CartesianTask,
        summary="position of a point of a frame, world axes subset (PD law)",
        xml=XmlRules(
            params={**GAIN_PARAMS, **TASK_PARAMS, **AXES_PARAM}, segment=True, desired=POSITION
        ),
        aliases={"SegCartesianTaskManager": registry.AliasRule()},
        example='<task name="LeftHand" type="{type}"><segment>l_hand</segment>'
        '<offset x="0.05" y="0" z="0"/><params kp="30" weight="1"/>'
        '<desired relative="true" x="0.03"/></task>',
    )
)

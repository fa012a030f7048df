"""Center-of-mass position task (OCRA's ``CoM``)."""

from __future__ import annotations

from dataclasses import dataclass

from ocra_drake import registry
from ocra_drake.model import Requirements
from ocra_drake.registry import AXES_PARAM, GAIN_PARAMS, POSITION, TASK_PARAMS, Kind, XmlRules
from ocra_drake.tasks.base import PositionTerm, ServoTaskConfig, TaskSystem


@dataclass(frozen=True, kw_only=True)
class ComTaskConfig(ServoTaskConfig):
    """A CoM task.

    Attributes:
        axes: World axes to control, e.g. "XY"; None for all three.
        desired: (3,) desired p_WCom in m (NaN entries: the start value), or
            None to hold the start value.
        desired_relative: ``desired`` is an offset from the start value
            (world axes; NaN entries: no offset).
    """

    name: str = "ComTask"
    axes: str | None = None
    desired: tuple[float, float, float] | None = None
    desired_relative: bool = False

    def validate(self) -> None:
        super().validate()
        self.normalize_vector("desired", 3, nan_ok=True)

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
            fields["desired_relative"] = spec.desired.relative
        return cls(**fields)


class ComTerm(PositionTerm):
    """‖J_WCom ν̇ + J̇ν − p̈_des‖² on the selected world axes."""

    def __init__(self, config: ComTaskConfig, model, build=None):
        super().__init__(config, model, build)
        self.requirements = Requirements(com=True)

    def point_kinematics(self, state):
        com = state.com
        return com.p_WCom, com.v_WCom, com.J, com.Jdot_v


class ComTask(TaskSystem):
    """Tracks the robot's center of mass p_WCom (world frame), on a subset of axes.

    Ports: those of every task (:class:`~ocra_drake.tasks.base.TaskSystem`).
    ``reference`` is [p_WCom_ref (3); v_ref (3); a_ref (3)] in m, m/s, m/s²
    (all three axes, whatever ``axes`` selects).
    """

    Config = ComTaskConfig
    Term = ComTerm


INFO = registry.register(
    registry.TypeInfo(
        name="CoM",
        kind=Kind.TASK,
        config=ComTaskConfig,
        system=ComTask,
        summary="center-of-mass position, world axes subset (PD law)",
        xml=XmlRules(params={**GAIN_PARAMS, **TASK_PARAMS, **AXES_PARAM}, desired=POSITION),
        aliases={"CoMTaskManager": registry.AliasRule()},
        example='<task name="ComTask" type="{type}"><params kp="60" weight="1" axes="XY"/>'
        '<desired relative="true" y="0.01"/></task>',
    )
)

"""Center-of-mass position task."""

from __future__ import annotations

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import Task, TaskKinematics, select_axes


class ComTask(Task):
    """Tracks the robot's center of mass p_WCom (world frame), on a subset of axes.

    .. pydrake_system::

        name: ComTask
        input_ports:
        - robot_state
        - reference
        output_ports:
        - objective

    ``reference`` is [p_WCom_ref (3); v_ref (3); a_ref (3)] in m, m/s,
    m/s² (all three axes, whatever ``axes`` selects).

    Args:
        name: Task name.
        model: Shared robot model.
        kp: Gain(s), 1/s². kd: gain(s), 1/s (None: 2√kp).
        weight: Weight(s). axes: e.g. "XY" (None: "XYZ").
        level: Hierarchy level. active: initial activation.
        desired: (3,) desired p_WCom in m (NaN entries: the start value), or None.
    """

    def __init__(
        self,
        *,
        name="CoM",
        model: RobotModel,
        kp,
        kd=None,
        weight=1.0,
        axes=None,
        level=0,
        active=True,
        desired=None,
        desired_relative=False,
    ):
        self.rows = select_axes(axes)
        super().__init__(
            name=name,
            model=model,
            num_rows=len(self.rows),
            value_size=3,
            rate_size=3,
            kp=kp,
            kd=kd,
            weight=weight,
            level=level,
            active=active,
            desired=desired,
            desired_relative=desired_relative,
        )

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        p_WCom, J, Jdot_v = robot_state.com()
        return TaskKinematics(
            value=p_WCom, velocity=J @ robot_state.v, J=J[self.rows], Jdot_v=Jdot_v[self.rows]
        )

    def calc_error(self, kinematics, reference):
        p_ref, v_ref, a_ref = self.split_reference(reference)
        rows = self.rows
        return ((p_ref - kinematics.value)[rows], (v_ref - kinematics.velocity)[rows], a_ref[rows])

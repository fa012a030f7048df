"""Center-of-mass position task."""

from __future__ import annotations

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.tasks.base import PositionTask, TaskKinematics


class ComTask(PositionTask):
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
        **task_args: kp (1/s²), kd (1/s; None: 2√kp), weight, axes (e.g.
            "XY"), level, active, desired ((3,) p_WCom in m, NaN entries: the
            start value), desired_relative.
    """

    def __init__(self, *, name: str = "CoM", model: RobotModel, **task_args):
        super().__init__(name=name, model=model, **task_args)

    def calc_kinematics(self, robot_state: RobotState) -> TaskKinematics:
        p_WCom, J, Jdot_v = robot_state.com()
        return TaskKinematics(
            value=p_WCom, velocity=J @ robot_state.v, J=J[self.rows], Jdot_v=Jdot_v[self.rows]
        )

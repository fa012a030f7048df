"""Constraints: one file per constraint type, all derived from
:class:`~ocra_drake.constraints.base.Constraint`."""

from ocra_drake.constraints.base import Constraint
from ocra_drake.constraints.equation_of_motion import EquationOfMotion
from ocra_drake.constraints.point_contact import PointContact, friction_cone_rows
from ocra_drake.constraints.torque_limits import TorqueLimits

__all__ = ["Constraint", "EquationOfMotion", "PointContact", "TorqueLimits", "friction_cone_rows"]

"""The base class of every constraint system."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from ocra_drake.model import RobotModel, RobotState
from ocra_drake.terms import ConstraintSet


class Constraint(LeafSystem):
    """A system that outputs linear constraints on the controller's variables.

    Ports: ``robot_state`` (abstract :class:`~ocra_drake.model.RobotState`)
    in, ``constraints`` (abstract :class:`~ocra_drake.terms.ConstraintSet`)
    out. Subclasses implement :meth:`calc_constraints` and may declare the
    variable blocks they introduce in :attr:`blocks` (name → size).

    Args:
        name: System name.
        model: Shared robot model.
    """

    #: Variable blocks this constraint introduces (e.g. a contact force).
    blocks: dict[str, int]

    def __init__(self, *, name: str, model: RobotModel):
        super().__init__()
        self.set_name(name)
        self.model = model
        if not hasattr(self, "blocks"):
            self.blocks = {}
        self.robot_state_input = self.DeclareAbstractInputPort(
            "robot_state", AbstractValue.Make(object())
        )
        self.constraints_output = self.DeclareAbstractOutputPort(
            "constraints",
            alloc=lambda: AbstractValue.Make(ConstraintSet(name)),
            calc=self._calc_output,
        )

    def _calc_output(self, context, output) -> None:
        robot_state = self.robot_state_input.Eval(context)
        output.set_value(
            ConstraintSet(self.get_name(), self.calc_constraints(context, robot_state))
        )

    def calc_constraints(self, context, robot_state: RobotState):
        """Returns this tick's list of :class:`~ocra_drake.terms.LinearConstraint`."""
        raise NotImplementedError

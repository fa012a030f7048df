"""The base classes of every constraint: configuration, term and system.

As for tasks (:mod:`ocra_drake.tasks.base`), a constraint type has a
configuration (:class:`ConstraintConfig`), a term (:class:`ConstraintTerm`,
its mathematics as a plain object evaluated on a
:class:`~ocra_drake.model.RobotState`) and a system
(:class:`ConstraintSystem`, the Drake adapter that owns the ports and the
run-time parameters).

A term declares, when it is built, the variable blocks it introduces
(:attr:`ConstraintTerm.blocks`, e.g. a contact's forces) and the shape of
every constraint it contributes (:attr:`ConstraintTerm.shape`), so that the
controller lays out its QP once; each tick it returns a
:class:`~ocra_drake.terms.ConstraintSet` with the same rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from ocra_drake.config import EntryConfig, config_of
from ocra_drake.model import Requirements, RobotModel, RobotState
from ocra_drake.parameters import ParameterSpec, RuntimeParameters
from ocra_drake.registry import DEFAULT_PERIOD
from ocra_drake.terms import Block, ConstraintSet, RowBlock


@dataclass(frozen=True, kw_only=True)
class ConstraintConfig(EntryConfig):
    """Fields of every whole-robot constraint.

    Attributes:
        enabled: False leaves a default constraint out of the controller.
    """

    enabled: bool = True

    def validate(self) -> None:
        super().validate()
        self._set("enabled", bool(self.enabled))

    @classmethod
    def spec_fields(cls, spec) -> dict:
        """The fields read from a parsed task-set entry."""
        return {"name": spec.name, "source": spec.source, "lines": dict(spec.lines), **spec.params}

    @classmethod
    def from_spec(cls, spec):
        return cls(**cls.spec_fields(spec))


class ConstraintTerm:
    """The mathematics of one constraint system, evaluated on a robot state.

    Subclasses set :attr:`shape` (and :attr:`blocks` when they introduce
    variables, :attr:`requirements` when they read kinematics) in their
    constructor and implement :meth:`constraints`.

    Args:
        config: The configuration.
        model: The robot model.
        build: What the server knows while building (period, scale,
            contacts), or None.
    """

    #: What the term reads from the robot state.
    requirements: Requirements = Requirements()
    #: Variable blocks it introduces (block → size).
    blocks: dict[Block, int]
    #: The constraints it contributes, in order.
    shape: tuple[RowBlock, ...] = ()

    def __init__(self, config: ConstraintConfig, model: RobotModel, build=None):
        self.config = config
        self.model = model
        self.blocks = {}

    def parameter_specs(self) -> list[ParameterSpec]:
        """Its run-time parameters (none by default)."""
        return []

    def constraints(self, state: RobotState, params) -> ConstraintSet:
        """This tick's constraints, in the order and sizes of :attr:`shape`."""
        raise NotImplementedError

    def kernel_entry(self):
        """This term's part of the compiled assembly (:class:`~ocra_drake.terms.KernelEntry`),
        or None: the whole problem is then assembled by the Python terms."""
        return None


class ConstraintSystem(LeafSystem):
    """The Drake system of a constraint: robot state in, constraints out.

    .. pydrake_system::

        name: ConstraintSystem
        input_ports:
        - robot_state
        output_ports:
        - command
        - constraints

    ``command`` is the run-time parameters in effect (name → read-only array):
    what the controller reads each tick, evaluating the term itself;
    ``constraints`` is the term at this Context (for tests and inspection).
    Subclasses (one per type) set :attr:`Config` and :attr:`Term`.

    Args:
        model: The shared robot model.
        config: The configuration (or its fields as keywords).
        build: What the server knows while building, or None.
    """

    Config: type = ConstraintConfig
    Term: type = ConstraintTerm

    def __init__(self, *, model: RobotModel, config=None, build=None, **fields):
        super().__init__()
        config = config_of(type(self).__name__, self.Config, config, fields)
        self.config = config
        self.model = model
        self.term = self.Term(config, model, build)
        self.set_name(config.name)
        self.robot_state_input = self.DeclareAbstractInputPort(
            "robot_state", AbstractValue.Make(object())
        )
        self.parameters = RuntimeParameters(
            self,
            self.term.parameter_specs(),
            owner=f"constraint {config.name!r}",
            transition_time=getattr(config, "transition_time", 0.0),
            period=DEFAULT_PERIOD if build is None else build.period,
        )
        self._param_names = self.parameters.names
        self.command_output = self.DeclareAbstractOutputPort(
            "command", alloc=lambda: AbstractValue.Make(dict()), calc=self._calc_command
        )
        self.constraints_output = self.DeclareAbstractOutputPort(
            "constraints",
            alloc=lambda: AbstractValue.Make(ConstraintSet(config.name)),
            calc=self._calc_constraints,
        )

    @property
    def blocks(self) -> dict[Block, int]:
        return self.term.blocks

    @property
    def shape(self) -> tuple[RowBlock, ...]:
        return self.term.shape

    def get_parameter(self, context, name: str) -> np.ndarray:
        return self.parameters.get(context, name).copy()

    def set_parameter(self, context, name: str, value) -> None:
        self.parameters.set(context, name, value)

    def _params(self, context) -> dict:
        return self.parameters.values(context)

    def _calc_command(self, context, output) -> None:
        output.set_value(self._params(context))

    def _calc_constraints(self, context, output) -> None:
        state = self.robot_state_input.Eval(context)
        output.set_value(self.term.constraints(state, self.command_output.Eval(context)))

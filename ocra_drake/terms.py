"""The values that travel on the wires between tasks, constraints and the controller.

The controller's decision variable is x = [ν̇; τ; f_1; …; f_k] (full
problem). Each part is a *block* named by a :class:`Block` key:

- :data:`DV`: generalized accelerations ν̇ (nv), rad/s² or m/s²;
- :data:`TAU`: actuator torques τ (na, actuator order), N·m;
- ``force_block(NAME)``: the force variables of contact NAME (a point
  contact: 3, the force on the robot in world axes, N; a planar contact: 3
  per corner).

An :class:`Objective` is a weighted least-squares term over some blocks, a
:class:`LinearConstraint` a two-sided linear constraint (equality when
``lower == upper``), a :class:`ConeConstraint` a second-order cone. Every
constraint system declares its rows when the controller is built
(:class:`RowBlock`); activation changes numbers (weights, bounds), never
shapes.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


class BlockKind:
    """What a block of the decision variable holds (plain strings: cheap to hash)."""

    ACCELERATION = "dv"
    TORQUE = "tau"
    FORCE = "f"


class Block(NamedTuple):
    """The key of one block of the decision variable x.

    A named tuple of two strings, so that the per-tick dictionary lookups by
    block hash in C.

    Attributes:
        kind: What the block holds (a :class:`BlockKind` value).
        contact: For a force block, the name of its contact; else "".
    """

    kind: str
    contact: str = ""

    def __str__(self) -> str:
        return f"f:{self.contact}" if self.kind == BlockKind.FORCE else self.kind


#: Generalized accelerations ν̇.
DV = Block(BlockKind.ACCELERATION)
#: Actuator torques τ.
TAU = Block(BlockKind.TORQUE)


def force_block(contact_name: str) -> Block:
    """The force block of the contact called ``contact_name``."""
    return Block(BlockKind.FORCE, contact_name)


@dataclass
class Objective:
    """The task term ‖Σ_blocks A_b x_b − b‖²_W, with W = diag(weight).

    Attributes:
        name: Task name.
        A: Block → (m, block size) matrix.
        b: (m,) target.
        weight: (m,) non-negative weights.
        level: Hierarchy level (0 is the highest priority).
        active: False removes the term from the problem (weights act as 0).
        selection: When every row of the single block's A selects one variable
            (a posture), the index of that variable row by row; the assembler
            then adds a diagonal instead of AᵀWA. None otherwise.
    """

    name: str
    A: dict[Block, np.ndarray]
    b: np.ndarray
    weight: np.ndarray
    level: int = 0
    active: bool = True
    selection: np.ndarray | None = None

    @property
    def num_rows(self) -> int:
        return self.b.shape[0]

    def residual(self, x_blocks: dict[Block, np.ndarray]) -> np.ndarray:
        """Σ A_b x_b − b for the given block values (for checks and reports)."""
        r = -self.b.copy()
        for block, A in self.A.items():
            r += A @ x_blocks[block]
        return r


@dataclass
class LinearConstraint:
    """lower ≤ Σ_blocks A_b x_b ≤ upper (an equality where lower == upper).

    Attributes:
        name: Constraint name.
        A: Block → (m, block size) matrix.
        lower, upper: (m,) bounds; ±inf for a free side.
    """

    name: str
    A: dict[Block, np.ndarray]
    lower: np.ndarray
    upper: np.ndarray

    @property
    def num_rows(self) -> int:
        return self.lower.shape[0]


@dataclass
class ConeConstraint:
    """The second-order cone z₀ ≥ ‖(z₁, z₂, …)‖ with z = Σ_blocks A_b x_b + c.

    Attributes:
        name: Constraint name.
        A: Block → (k, block size) matrix (k ≥ 2 rows of z).
        c: (k,) offset.
    """

    name: str
    A: dict[Block, np.ndarray]
    c: np.ndarray

    @property
    def num_rows(self) -> int:
        return self.c.shape[0]


@dataclass(frozen=True)
class RowBlock:
    """The shape of one constraint a system contributes, declared at build time.

    Attributes:
        name: Constraint name (as in the :class:`LinearConstraint` or
            :class:`ConeConstraint` it announces).
        num_rows: Its number of rows.
        blocks: The blocks its rows may touch.
        cone: True for a :class:`ConeConstraint`.
        dynamics: True for the equation of motion, which a formulation may
            solve for a block of variables instead of keeping as rows.
        bounds: For a constraint whose rows each select one variable of its
            single block (lower ≤ x_b[i] ≤ upper), the indices i in that block,
            row by row: the QP then takes them as variable bounds, not rows
            (when the formulation keeps the block as solver variables).
        shared_rows: A key (any hashable) saying that every constraint declaring
            the same key, number of rows and blocks has the same rows A every
            tick and differs only in its bounds (e.g. one row M_jj ν̇_j per joint
            j of a joint set): the QP then keeps one copy of the rows with the
            intersection of the bounds (when the formulation keeps the blocks as
            solver variables). The rows of such a constraint must be the same
            as the other's: only their bounds are read.
    """

    name: str
    num_rows: int
    blocks: tuple[Block, ...]
    cone: bool = False
    dynamics: bool = False
    bounds: tuple[int, ...] | None = None
    shared_rows: Hashable | None = None


@dataclass
class ConstraintSet:
    """What one constraint system contributes this tick, in its declared order.

    Attributes:
        name: Name of the contributing system.
        linear: Its linear constraints (the order and sizes of its
            declared non-cone :class:`RowBlock`).
        cones: Its cone constraints (the order and sizes of its declared
            cone :class:`RowBlock`).
    """

    name: str
    linear: list[LinearConstraint] = field(default_factory=list)
    cones: list[ConeConstraint] = field(default_factory=list)


@dataclass(frozen=True)
class TaskCommand:
    """What a task system hands its controller at a tick (its ``command`` output).

    Attributes:
        reference: [value; rate; acceleration] in effect (the port's, or the
            held one).
        params: Each run-time parameter's value in effect (name → read-only array).
        extras: Further keyword inputs of the task's term (e.g. a measured wrench),
            passed to :meth:`~ocra_drake.tasks.base.TaskTerm.objective`.
    """

    reference: np.ndarray
    params: dict
    extras: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ContactJacobian:
    """How a contact's force variables enter the equation of motion.

    The generalized force the contact applies on the robot is ``Jᵀ f`` with
    f its force block.

    Attributes:
        block: The contact's force block.
        J: (block size, nv) Jacobian, in the units of the force variables.
    """

    block: Block
    J: np.ndarray


# ----- the compiled assembly's view of a term ----------------------------------------------------
@dataclass
class KernelEntry:
    """A term's part of the compiled assembly (what ``term.kernel_entry()`` returns).

    Attributes:
        kind: The C++ term it is (e.g. "point_task", "point_contact").
        inputs: Each per-tick input's name and shape (an int or a (rows, cols) pair).
        fields: Build-time fields of the C++ term (ints, lists, small arrays).
        pack: ``pack(state, command, views)`` copies this tick's inputs into
            ``views`` (name → a view of the input buffer of the declared shape);
            ``command`` is a task's :class:`~ocra_drake.terms.TaskCommand` or a
            constraint's parameter values.
        roles: For a constraint: the name of each of its linear constraints in
            the order of its declared shape (the kernel places each by name).
    """

    kind: str
    inputs: dict
    fields: dict = field(default_factory=dict)
    pack: Callable = None
    roles: tuple[str, ...] = ()


def servo_inputs(term) -> dict:
    """The inputs every acceleration task packs: its reference and parameters."""
    m = term.num_rows
    return {"ref": term.reference_size, "kp": m, "kd": m, "weight": m, "active": 1}


def pack_servo(command, views) -> None:
    """Copies a task command's reference, gains, weight and activation."""
    params = command.params
    views["ref"][:] = command.reference
    views["kp"][:] = params["kp"]
    views["kd"][:] = params["kd"]
    views["weight"][:] = params["weight"]
    views["active"][0] = params["active"][0]

"""The values that travel on the wires between tasks, constraints and the controller.

The controller's decision variable is x = [ν̇; τ; f_1; …; f_k] (full
problem). Each part is a *block* named by a string:

- ``"dv"``: generalized accelerations ν̇ (nv), rad/s² or m/s²;
- ``"tau"``: actuator torques τ (na, actuator order), N·m;
- ``"f:NAME"``: force (3, world frame, N) applied **on the robot** by the
  environment at point contact NAME.

An :class:`Objective` is a weighted least-squares term over some blocks, a
:class:`LinearConstraint` a two-sided linear constraint (equality when
``lower == upper``). Both have a fixed number of rows for the life of a
controller: activation changes numbers (weights, bounds), never shapes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DV = "dv"
TAU = "tau"


def force_block(contact_name: str) -> str:
    """Name of the force block of the point contact ``contact_name``."""
    return f"f:{contact_name}"


@dataclass
class Objective:
    """The task term ‖Σ_blocks A_b x_b − b‖²_W, with W = diag(weight).

    Attributes:
        name: Task name.
        A: Block name → (m, block size) matrix.
        b: (m,) target.
        weight: (m,) non-negative weights (a scalar weight is broadcast).
        level: Hierarchy level (0 is the highest priority).
        active: False removes the term from the problem (weights act as 0).
    """

    name: str
    A: dict[str, np.ndarray]
    b: np.ndarray
    weight: np.ndarray
    level: int = 0
    active: bool = True

    @property
    def num_rows(self) -> int:
        return self.b.shape[0]


@dataclass
class LinearConstraint:
    """lower ≤ Σ_blocks A_b x_b ≤ upper (an equality where lower == upper).

    Attributes:
        name: Constraint name.
        A: Block name → (m, block size) matrix.
        lower, upper: (m,) bounds; ±inf for a free side.
        level: Hierarchy level it belongs to (used by hierarchical
            controllers; every level carries it in the weighted one).
    """

    name: str
    A: dict[str, np.ndarray]
    lower: np.ndarray
    upper: np.ndarray
    level: int = 0

    @property
    def num_rows(self) -> int:
        return self.lower.shape[0]

    @property
    def is_equality(self) -> bool:
        return bool(np.array_equal(self.lower, self.upper))


@dataclass
class ConstraintSet:
    """What one constraint system contributes this tick.

    Attributes:
        name: Name of the contributing system.
        constraints: Its constraints, in a fixed order with fixed sizes.
    """

    name: str
    constraints: list[LinearConstraint] = field(default_factory=list)

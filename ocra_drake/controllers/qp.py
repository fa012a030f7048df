"""Assembly of the controller's QP from the tasks' and constraints' terms.

The QP has the fixed form

    minimize ½ xᵀ H x + gᵀ x
    subject to   lower ≤ A x ≤ upper,   z_k = A_k x + c_k ∈ Lorentz cone

(equalities are rows with lower == upper). Its shape is declared when the
controller is built: the variable blocks (:class:`VariableLayout`) and every
constraint's rows (:class:`~ocra_drake.terms.RowBlock`). :class:`QpAssembler`
turns one tick's objectives and constraints into :class:`QpMatrices`,
reusing preallocated arrays; solving is the business of a backend
(:mod:`ocra_drake.controllers.solvers`), so that assembling and solving can
be timed and swapped separately.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.terms import DV, TAU, Block, BlockKind, ConstraintSet, Objective, RowBlock


class VariableLayout:
    """Where each block sits in x.

    Args:
        blocks: Block → size, in order (ν̇ first, then τ, then the contacts' forces).
    """

    def __init__(self, blocks: dict[Block, int]):
        self.sizes = dict(blocks)
        self.slices: dict[Block, slice] = {}
        start = 0
        for block, size in self.sizes.items():
            self.slices[block] = slice(start, start + size)
            start += size
        self.num_variables = start

    def __getitem__(self, block: Block) -> slice:
        try:
            return self.slices[block]
        except KeyError:
            raise OcraDrakeError(
                f"unknown variable block {block}; blocks are {[str(b) for b in self.slices]}"
            ) from None

    def force_blocks(self) -> list[Block]:
        return [b for b in self.slices if b.kind == BlockKind.FORCE]


@dataclass
class QpMatrices:
    """One tick's QP (arrays owned by the assembler, overwritten at the next tick).

    Attributes:
        H, g: The cost ½ xᵀHx + gᵀx.
        A, lower, upper: The linear constraints.
        cone_A, cone_c: One (k, n) matrix and (k,) offset per cone constraint.
        constraint_names, constraint_rows: Name and rows of each linear
            constraint in A.
        cone_names: Name of each cone constraint.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    constraint_names: list[str]
    constraint_rows: list[slice]
    cone_A: list[np.ndarray] = field(default_factory=list)
    cone_c: list[np.ndarray] = field(default_factory=list)
    cone_names: list[str] = field(default_factory=list)

    @property
    def has_cones(self) -> bool:
        return bool(self.cone_A)


@dataclass(frozen=True)
class Regularization:
    """Small diagonal weights that make the QP strictly convex.

    They must stay small against the task weights (OCRA's posture weights
    go down to 1e-5): forces of ~50 N with a 1e-6 weight already trade
    against a posture task and make a robot at rest accelerate.

    Attributes:
        dv: weight on ‖ν̇‖². tau: on ‖τ‖². force: on ‖f‖².
    """

    dv: float = 1e-8
    tau: float = 1e-9
    force: float = 1e-9


class QpAssembler:
    """Stacks objectives and constraints into :class:`QpMatrices` of a declared shape.

    Args:
        layout: The variable layout.
        shapes: For each constraint system, in input order, its declared
            :class:`~ocra_drake.terms.RowBlock` tuple.
        regularization: Diagonal regularization.
    """

    def __init__(
        self,
        layout: VariableLayout,
        shapes: list[tuple[RowBlock, ...]],
        regularization: Regularization = Regularization(),
    ):
        self.layout = layout
        n = layout.num_variables
        self._reg = np.zeros(n)
        for block, sl in layout.slices.items():
            if block == DV:
                self._reg[sl] = regularization.dv
            elif block == TAU:
                self._reg[sl] = regularization.tau
            else:
                self._reg[sl] = regularization.force
        self._diag = np.diag_indices(n)
        names, rows, cone_names, cone_sizes = [], [], [], []
        start = 0
        for shape in shapes:
            for row_block in shape:
                for block in row_block.blocks:
                    layout[block]
                if row_block.cone:
                    cone_names.append(row_block.name)
                    cone_sizes.append(row_block.num_rows)
                else:
                    names.append(row_block.name)
                    rows.append(slice(start, start + row_block.num_rows))
                    start += row_block.num_rows
        self._linear_counts = [sum(not r.cone for r in s) for s in shapes]
        self._cone_counts = [sum(r.cone for r in s) for s in shapes]
        self.qp = QpMatrices(
            H=np.zeros((n, n)),
            g=np.zeros(n),
            A=np.zeros((start, n)),
            lower=np.zeros(start),
            upper=np.zeros(start),
            constraint_names=names,
            constraint_rows=rows,
            cone_A=[np.zeros((k, n)) for k in cone_sizes],
            cone_c=[np.zeros(k) for k in cone_sizes],
            cone_names=cone_names,
        )

    def objective_terms(self, objectives: list[Objective]) -> tuple[np.ndarray, np.ndarray]:
        """H and g of Σ ‖A x − b‖²_W over the active objectives, plus regularization."""
        qp, layout = self.qp, self.layout
        H, g = qp.H, qp.g
        H[:] = 0.0
        H[self._diag] = self._reg
        g[:] = 0.0
        for obj in objectives:
            if not obj.active:
                continue
            w = obj.weight
            if len(obj.A) == 1:
                ((block, A),) = obj.A.items()
                sl = layout[block]
                WA = A * w[:, None]
                H[sl, sl] += A.T @ WA
                g[sl] -= WA.T @ obj.b
            else:
                for bi, Ai in obj.A.items():
                    si = layout[bi]
                    WAi = Ai * w[:, None]
                    g[si] -= WAi.T @ obj.b
                    for bj, Aj in obj.A.items():
                        H[si, layout[bj]] += WAi.T @ Aj
        return H, g

    def assemble(
        self, objectives: list[Objective], constraint_sets: list[ConstraintSet]
    ) -> QpMatrices:
        """Fills and returns this tick's QP matrices.

        Raises:
            OcraDrakeError: when a constraint system returned other rows than it declared.
            InvalidInputError: naming the term whose numbers are NaN or infinite.
        """
        self.objective_terms(objectives)
        qp, layout = self.qp, self.layout
        A = qp.A
        i = k = 0
        for s, cset in enumerate(constraint_sets):
            linear, cones = cset.linear, cset.cones
            if len(linear) != self._linear_counts[s] or len(cones) != self._cone_counts[s]:
                raise OcraDrakeError(
                    f"constraint system {cset.name!r} returned {len(linear)} linear and "
                    f"{len(cones)} cone constraints; it declared {self._linear_counts[s]} and "
                    f"{self._cone_counts[s]}"
                )
            for c in linear:
                sl = qp.constraint_rows[i]
                A[sl] = 0.0
                try:
                    for block, Ab in c.A.items():
                        A[sl, layout[block]] = Ab
                    qp.lower[sl] = c.lower
                    qp.upper[sl] = c.upper
                except ValueError as e:
                    raise OcraDrakeError(
                        f"constraint {c.name!r} does not have its declared shape "
                        f"({sl.stop - sl.start} rows as {qp.constraint_names[i]!r}): {e}"
                    ) from None
                i += 1
            for c in cones:
                cone_A = qp.cone_A[k]
                cone_A[:] = 0.0
                for block, Ab in c.A.items():
                    cone_A[:, layout[block]] = Ab
                qp.cone_c[k][:] = c.c
                k += 1
        # Cheap whole-array checks (sums propagate NaN/inf); the slow search for
        # the culprit runs only when one fails.
        if not (
            np.isfinite(qp.H.sum() + qp.g.sum() + A.sum())
            and not np.isnan(qp.lower).any()
            and not np.isnan(qp.upper).any()
        ):
            raise InvalidInputError(_find_non_finite(objectives, constraint_sets))
        return qp


def _find_non_finite(objectives: list[Objective], constraint_sets: list[ConstraintSet]) -> str:
    """Names the term whose numbers are NaN or infinite (for the error message)."""
    for obj in objectives:
        for what, value in (("b", obj.b), ("weight", obj.weight), *obj.A.items()):
            if not np.all(np.isfinite(value)):
                return f"task {obj.name!r}: its objective has NaN or inf in {str(what)!r}"
    for cset in constraint_sets:
        for c in cset.linear:
            if np.isnan(c.lower).any() or np.isnan(c.upper).any():
                return f"constraint {c.name!r}: NaN bound"
            for block, value in c.A.items():
                if not np.all(np.isfinite(value)):
                    return f"constraint {c.name!r}: NaN or inf in its {str(block)!r} rows"
    return "the QP has NaN or inf coefficients (regularization or a cost overflow)"

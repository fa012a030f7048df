"""Assembly of the controller's QP from the tasks' and constraints' terms.

The QP has the fixed form

    minimize ½ xᵀ H x + gᵀ x   subject to   lower ≤ A x ≤ upper

(equalities are rows with lower == upper). :class:`QpAssembler` turns one
tick's objectives and constraints into :class:`QpMatrices`, reusing
preallocated arrays; solving is the business of a backend
(:mod:`ocra_drake.controllers.solvers`), so that assembling and solving can
be timed and swapped separately.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.terms import DV, TAU, ConstraintSet, Objective


class VariableLayout:
    """Where each block (``"dv"``, ``"tau"``, ``"f:NAME"``) sits in x.

    Args:
        blocks: Block name → size, in order.
    """

    def __init__(self, blocks: dict[str, int]):
        self.sizes = dict(blocks)
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in self.sizes.items():
            self.slices[name] = slice(start, start + size)
            start += size
        self.num_variables = start

    def __getitem__(self, block: str) -> slice:
        try:
            return self.slices[block]
        except KeyError:
            raise OcraDrakeError(
                f"unknown variable block {block!r}; blocks are {list(self.slices)}"
            ) from None

    def force_blocks(self) -> list[str]:
        return [b for b in self.slices if b.startswith("f:")]


@dataclass
class QpMatrices:
    """One tick's QP: ½ xᵀHx + gᵀx, lower ≤ A x ≤ upper.

    The arrays are owned by the assembler and overwritten at the next tick.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    constraint_names: list[str]
    constraint_rows: list[slice]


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
    """Stacks objectives and constraints into :class:`QpMatrices`.

    The number of constraint rows is learned from the first tick and must
    stay the same afterwards.

    Args:
        layout: The variable layout.
        regularization: Diagonal regularization.
    """

    def __init__(self, layout: VariableLayout, regularization: Regularization = Regularization()):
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
        self._H = np.zeros((n, n))
        self._g = np.zeros(n)
        self._qp: QpMatrices | None = None

    def objective_terms(self, objectives: list[Objective]) -> tuple[np.ndarray, np.ndarray]:
        """H and g of Σ ‖A x − b‖²_W over the active objectives, plus regularization."""
        H, g, layout = self._H, self._g, self.layout
        H[:] = 0.0
        H[np.diag_indices_from(H)] = self._reg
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

    def _allocate(self, constraint_sets: list[ConstraintSet]) -> QpMatrices:
        names, rows = [], []
        start = 0
        for cset in constraint_sets:
            for c in cset.constraints:
                names.append(c.name)
                rows.append(slice(start, start + c.num_rows))
                start += c.num_rows
        n = self.layout.num_variables
        return QpMatrices(
            H=self._H,
            g=self._g,
            A=np.zeros((start, n)),
            lower=np.zeros(start),
            upper=np.zeros(start),
            constraint_names=names,
            constraint_rows=rows,
        )

    def assemble(
        self, objectives: list[Objective], constraint_sets: list[ConstraintSet]
    ) -> QpMatrices:
        """Fills and returns this tick's QP matrices."""
        self.objective_terms(objectives)
        qp = self._qp
        if qp is None:
            qp = self._qp = self._allocate(constraint_sets)
        layout, A = self.layout, qp.A
        i = 0
        for cset in constraint_sets:
            for c in cset.constraints:
                sl = qp.constraint_rows[i]
                if c.name != qp.constraint_names[i] or c.num_rows != sl.stop - sl.start:
                    raise OcraDrakeError(
                        f"constraint {c.name!r} changed shape after the first tick "
                        f"(expected {qp.constraint_names[i]!r} with {sl.stop - sl.start} "
                        f"rows); activation must change bounds, not sizes"
                    )
                A[sl] = 0.0
                for block, Ab in c.A.items():
                    A[sl, layout[block]] = Ab
                qp.lower[sl] = c.lower
                qp.upper[sl] = c.upper
                i += 1
        if i != len(qp.constraint_names):
            raise OcraDrakeError(
                f"the number of constraints changed from {len(qp.constraint_names)} to {i}"
            )
        # Cheap whole-array checks (sums propagate NaN/inf); the slow search for
        # the culprit runs only when one fails.
        if not (
            np.isfinite(qp.H.sum() + qp.g.sum() + qp.A.sum())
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
                return f"task {obj.name!r}: its objective has NaN or inf in {what!r}"
    for cset in constraint_sets:
        for c in cset.constraints:
            if np.isnan(c.lower).any() or np.isnan(c.upper).any():
                return f"constraint {c.name!r}: NaN bound"
            for block, value in c.A.items():
                if not np.all(np.isfinite(value)):
                    return f"constraint {c.name!r}: NaN or inf in its {block!r} rows"
    return "the QP has NaN or inf coefficients (regularization or a cost overflow)"

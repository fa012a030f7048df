"""Assembly of the controller's QP from the tasks' and constraints' terms.

The QP has the fixed form

    minimize ½ xᵀ H x + gᵀ x
    subject to   lower ≤ A x ≤ upper,   z_k = A_k x + c_k ∈ Lorentz cone

(equalities are rows with lower == upper). Its shape is declared when the
controller is built: the variable blocks (:class:`VariableLayout`) and every
constraint's rows (:class:`~ocra_drake.terms.RowBlock`). :class:`QpAssembler`
turns one tick's objectives and constraints into :class:`QpMatrices`,
reusing preallocated arrays, and the tasks' objectives into their weighted
rows: together a :class:`~ocra_drake.controllers.problem.TickProblem`, which
a strategy (:mod:`ocra_drake.controllers.strategies`) turns into one or
several QPs for a backend (:mod:`ocra_drake.controllers.solvers`), so that
assembling and solving can be timed and swapped separately.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field

import numpy as np

from ocra_drake.controllers.problem import TaskRows, TickProblem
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
        var_lower, var_upper: Bounds on the variables (±inf where free).
        bounded_variables: The variables whose bounds may be finite.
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
    var_lower: np.ndarray = None
    var_upper: np.ndarray = None
    cone_A: list[np.ndarray] = field(default_factory=list)
    cone_c: list[np.ndarray] = field(default_factory=list)
    cone_names: list[str] = field(default_factory=list)
    #: Indices of the variables whose bounds can be finite (declared by the
    #: constraints; every other variable is always free), or None: any of them.
    bounded_variables: np.ndarray | None = None

    @property
    def has_cones(self) -> bool:
        return bool(self.cone_A)

    def with_cost(self, H: np.ndarray, g: np.ndarray) -> QpMatrices:
        """The same constraints (shared arrays) with the cost ½ zᵀHz + gᵀz."""
        return dataclasses.replace(self, H=H, g=g)


@dataclass(frozen=True)
class Regularization:
    """Small weights that make the QP strictly convex and well posed.

    With several contacts the forces are not decided by the dynamics: any
    internal force (one that changes no joint-free, i.e. floating-base,
    generalized force, such as two feet pushing against each other) can be
    added. Those directions are decided by the regularization alone, so it
    must be large enough for every solver to find the same solution (at 1e-9
    the torques of two correct solvers differ by up to 1 N·m) but it must not
    bias the motion: a plain ``force`` ‖f‖² term also acts on the total
    contact wrench, which the dynamics tie to ν̇ (a lighter push needs a
    downward acceleration), and at 1e-5 it drags OCRA's 1e-4 posture task
    by 2 rad within 2 s. So by default the force weight applies to the
    internal forces only: ``force`` ‖P f‖², with P the projector onto the
    null space of the contact forces' floating-base rows of the equation of
    motion (P = I for a fixed base). 1e-5 is the peers' force weight (TSID,
    placo); on iCub's standing problem every formulation and solver then
    give the same torques to 1e-6 N·m.

    Attributes:
        dv: weight on ‖ν̇‖². tau: on ‖τ‖². force: on the (internal) forces.
        internal_forces_only: Whether ``force`` weighs only the internal
            forces (default) or all of ‖f‖².
    """

    dv: float = 1e-8
    tau: float = 1e-9
    force: float = 1e-5
    internal_forces_only: bool = True
    #: Weight on all of ‖f‖² besides the internal-force term, so that the
    #: Hessian itself is positive definite (dual active-set solvers need it).
    force_total: float = 1e-9


class QpAssembler:
    """Stacks objectives and constraints into :class:`QpMatrices` of a declared shape,
    in the variables of a :class:`~ocra_drake.controllers.formulations.Formulation`.

    Args:
        layout: The full variables' layout.
        shapes: For each constraint system, in input order, its declared
            :class:`~ocra_drake.terms.RowBlock` tuple.
        regularization: Diagonal regularization of the full variables.
        formulation: The change of variables (None: the full problem).
    """

    def __init__(
        self,
        layout: VariableLayout,
        shapes: list[tuple[RowBlock, ...]],
        regularization: Regularization = Regularization(),
        formulation=None,
    ):
        from ocra_drake.controllers.formulations import Formulation

        self.layout = layout
        if formulation is None:
            formulation = Formulation("full", layout, _LayoutModel(layout))
        self.formulation = form = formulation
        n = form.num_z
        self._reg_blocks = []
        reg = np.zeros(n)
        forces = layout.force_blocks()
        self._internal = regularization.internal_forces_only and bool(forces)
        self._force_weight = regularization.force
        for block in layout.slices:
            weight = {DV: regularization.dv, TAU: regularization.tau}.get(
                block, regularization.force
            )
            if block in forces and self._internal:
                # The internal-force term is added each tick (projector P);
                # the total force keeps a tiny weight for a definite Hessian.
                weight = regularization.force_total
            if form.is_identity(block):
                reg[form.z_slices[block]] = weight
            elif weight > 0:
                self._reg_blocks.append(weight)
        self._reg = reg
        if forces:
            first, last = form.z_slices[forces[0]], form.z_slices[forces[-1]]
            self._force_slice = slice(first.start, last.stop)
            self._force_blocks = forces
            self._force_diagonal = np.diag_indices(last.stop - first.start)
        #: Which force blocks are active → (those blocks, their index in H's force block).
        self._active_index: dict[tuple[bool, ...], tuple] = {}
        #: The tasks' weighted rows, laid out at the first :meth:`task_rows`.
        self._task_rows: TaskRows | None = None
        self._unactuated = getattr(formulation, "unactuated_rows", None)
        self._diag = np.diag_indices(n)
        names, rows, cone_names, cone_sizes = [], [], [], []
        self._dynamics_at = None
        self._kept = form.kept_dynamics_rows()
        #: (constraint system index, linear index) → z indices it bounds.
        self._bounds: dict[tuple[int, int], np.ndarray] = {}
        #: (key, rows, blocks) of RowBlock.shared_rows → the rows that key owns.
        shared_at: dict[tuple, slice] = {}
        #: (constraint system index, linear index) of the constraints that only
        #: intersect their bounds with rows another one owns.
        self._sharers: set[tuple[int, int]] = set()
        start = 0
        for s_index, shape in enumerate(shapes):
            linear_index = 0
            for row_block in shape:
                for block in row_block.blocks:
                    layout[block]  # raises for a block nobody declared
                if row_block.cone:
                    cone_names.append(row_block.name)
                    cone_sizes.append(row_block.num_rows)
                    continue
                if row_block.bounds is not None and form.is_identity(row_block.blocks[0]):
                    first = form.z_slices[row_block.blocks[0]].start
                    self._bounds[(s_index, linear_index)] = first + np.asarray(
                        row_block.bounds, dtype=int
                    )
                    linear_index += 1
                    continue
                count = row_block.num_rows
                if row_block.dynamics:
                    self._dynamics_at = (s_index, linear_index)
                    count = len(self._kept)
                elif row_block.shared_rows is not None and all(
                    form.is_identity(b) for b in row_block.blocks
                ):
                    key = (row_block.shared_rows, count, row_block.blocks)
                    if key in shared_at:  # the same rows as an earlier constraint
                        names.append(row_block.name)
                        rows.append((s_index, linear_index, shared_at[key]))
                        self._sharers.add((s_index, linear_index))
                        linear_index += 1
                        continue
                    shared_at[key] = slice(start, start + count)
                names.append(row_block.name)
                rows.append((s_index, linear_index, slice(start, start + count)))
                start += count
                linear_index += 1
        if self._dynamics_at is None and form.eliminated is not None:
            raise InvalidInputError(
                f"formulation={form.name!r} needs the equation of motion among the constraints"
            )
        row_of = {(s_i, c_i): sl for s_i, c_i, sl in rows}
        #: Per constraint system, per linear constraint: (z indices it bounds or
        #: None, its rows in A or None, whether its rows map straight into z (no
        #: eliminated block, not the equation of motion), whether it is the
        #: equation of motion of which only some rows are kept, whether it only
        #: intersects its bounds with shared rows), so that each tick walks a
        #: list instead of looking every constraint up.
        self._plan = []
        for s_index, shape in enumerate(shapes):
            steps = []
            for c_index, row_block in enumerate(r for r in shape if not r.cone):
                key = (s_index, c_index)
                direct = self._dynamics_at != key and all(
                    form.is_identity(b) for b in row_block.blocks
                )
                dynamics = self._dynamics_at == key and form.name != "full"
                steps.append(
                    (
                        self._bounds.get(key),
                        row_of.get(key),
                        direct,
                        dynamics,
                        key in self._sharers,
                    )
                )
            self._plan.append(steps)
        self._linear_counts = [sum(not r.cone for r in s) for s in shapes]
        self._cone_counts = [sum(r.cone for r in s) for s in shapes]
        self.qp = QpMatrices(
            H=np.zeros((n, n)),
            g=np.zeros(n),
            A=np.zeros((start, n)),
            lower=np.zeros(start),
            upper=np.zeros(start),
            constraint_names=names,
            constraint_rows=[sl for _, _, sl in rows],
            var_lower=np.full(n, -np.inf),
            var_upper=np.full(n, np.inf),
            cone_A=[np.zeros((k, n)) for k in cone_sizes],
            cone_c=[np.zeros(k) for k in cone_sizes],
            cone_names=cone_names,
            bounded_variables=np.unique(
                np.concatenate([np.zeros(0, dtype=int), *self._bounds.values()])
            ),
        )

    def _map(self, A: dict, out: np.ndarray) -> np.ndarray:
        """Writes Σ_b A_b S_b into ``out`` (m × n_z); returns the shift Σ_b A_b s_b."""
        form = self.formulation
        out[:] = 0.0
        shift = None
        for block, Ab in A.items():
            if form.is_identity(block):
                out[:, form.z_slices[block]] += Ab
            else:
                out += Ab @ form.S
                shift = Ab @ form.s
        return shift

    def objective_rows(self, objective: Objective) -> tuple[np.ndarray, np.ndarray]:
        """One objective's rows in the solver's variables: (A_z, b_z) with
        Σ_b A_b x_b − b = A_z z − b_z for x = S z + s (unweighted; new arrays).

        Uses this tick's change of variables: call it after :meth:`assemble`
        (which updates the formulation from the equation of motion).
        """
        A_z = np.empty((objective.b.shape[0], self.formulation.num_z))
        shift = self._map(objective.A, A_z)
        b_z = objective.b.copy() if shift is None else objective.b - shift
        return A_z, b_z

    def weighted_objective_rows(self, objective: Objective):
        """One objective's rows scaled by the square roots of its weights, the rows of
        weight 0 left out: (√W A_z, √W b_z), or None when no row has a weight.

        Raises:
            InvalidInputError: for a negative weight.
        """
        w = np.asarray(objective.weight, dtype=float)
        if np.any(w < 0):
            raise InvalidInputError(f"task {objective.name!r}: negative weight in {w!r}")
        keep = w > 0
        if not keep.any():
            return None
        A_z, b_z = self.objective_rows(objective)
        sw = np.sqrt(w[keep])
        return A_z[keep] * sw[:, None], b_z[keep] * sw

    def task_rows(self, objectives: list[Objective]) -> TaskRows:
        """Writes each objective's weighted rows W^½ A_z, W^½ b_z into this tick's
        :class:`~ocra_drake.controllers.problem.TaskRows` (inactive ones and rows of
        weight 0: zero rows). Call after the formulation was updated (:meth:`assemble`).

        The rows are laid out at the first call (the objectives' names and sizes);
        later ticks must bring the same objectives in the same order.

        Raises:
            InvalidInputError: for a negative weight or level, or other objectives than
                at the first call.
        """
        rows = self._task_rows
        names = tuple(o.name for o in objectives)
        if rows is None:
            rows = self.lay_out_tasks(names, [o.b.shape[0] for o in objectives])
        elif rows.names != names:
            raise InvalidInputError(
                f"objectives {names!r}: this assembler's tasks are {rows.names!r}"
            )
        levels = []
        for obj in objectives:
            level = obj.level
            if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level < 0:
                raise InvalidInputError(
                    f"task {obj.name!r}: level={level!r}: expected an integer >= 0"
                )
            levels.append(int(level))
        rows.levels = tuple(levels)
        for i, obj in enumerate(objectives):
            self.write_task_rows(i, obj)
        return rows

    def write_task_rows(self, i: int, obj: Objective) -> None:
        """Writes task i's weighted rows (see :meth:`task_rows`; the rows laid out)."""
        rows = self._task_rows
        sl = rows.slices[i]
        A, b = rows.A[sl], rows.b[sl]
        if obj.b.shape[0] != sl.stop - sl.start:
            raise InvalidInputError(
                f"task {obj.name!r}: {obj.b.shape[0]} objective rows, it declared "
                f"{sl.stop - sl.start}"
            )
        w = np.asarray(obj.weight, dtype=float)
        if np.any(w < 0):
            raise InvalidInputError(f"task {obj.name!r}: negative weight in {w!r}")
        counts = bool(obj.active) and bool(np.any(w > 0))
        rows.active[i] = counts
        if not counts:
            A[:] = 0.0
            b[:] = 0.0
            return
        shift = self._map(obj.A, A)
        if shift is None:
            b[:] = obj.b
        else:
            np.subtract(obj.b, shift, out=b)
        sw = np.sqrt(w)
        A *= sw[:, None]
        b *= sw

    # ----- the layout, for the compiled kernel ------------------------------------------------
    def placement(self, s_index: int, c_index: int) -> dict:
        """Where linear constraint ``c_index`` of constraint system ``s_index`` goes:
        {"row", "count"} (its rows of A; row −1 when it is variable bounds),
        "bounds" (the z indices it bounds, or []), "sharer" (it only intersects the
        bounds of rows another constraint writes)."""
        index, sl, _, _, sharer = self._plan[s_index][c_index]
        if index is not None:
            return {"row": -1, "count": len(index), "bounds": [int(i) for i in index]}
        return {
            "row": sl.start,
            "count": sl.stop - sl.start,
            "bounds": [],
            "sharer": bool(sharer),
        }

    def kept_dynamics_rows(self) -> np.ndarray:
        """The rows of the equation of motion that stay equalities in z."""
        return np.asarray(self._kept, dtype=int)

    def regularization_layout(self) -> dict:
        """The regularization as the kernel computes it: the diagonal on the identity
        blocks, the eliminated block's weight, and the internal-force term's weight and
        force range in z (see :meth:`_add_internal_force_regularization`)."""
        layout = {
            "reg_diag": self._reg.copy(),
            "elim_reg": float(self._reg_blocks[0]) if self._reg_blocks else 0.0,
            "internal": bool(self._internal),
            "force_weight": float(self._force_weight),
            "f0": 0,
            "f1": 0,
        }
        if self._internal:
            layout["f0"], layout["f1"] = self._force_slice.start, self._force_slice.stop
        return layout

    def lay_out_tasks(self, names, sizes) -> TaskRows:
        """Lays out the tasks' rows (each task's name and number of rows, in order) and
        returns them, unwritten; :meth:`task_rows` then expects these tasks."""
        names = tuple(names)
        rows = self._task_rows
        if rows is not None and rows.names == names:
            return rows
        starts = np.cumsum([0, *sizes])
        rows = self._task_rows = TaskRows(
            A=np.zeros((int(starts[-1]), self.formulation.num_z)),
            b=np.zeros(int(starts[-1])),
            names=names,
            slices=tuple(slice(int(a), int(c)) for a, c in itertools.pairwise(starts)),
            levels=(),
            active=np.zeros(len(names), dtype=bool),
        )
        return rows

    def objective_terms(self, objectives: list[Objective]) -> tuple[np.ndarray, np.ndarray]:
        """H and g of Σ ‖A x − b‖²_W over the active objectives, plus regularization, in z."""
        qp, form = self.qp, self.formulation
        H, g = qp.H, qp.g
        H[:] = 0.0
        H[self._diag] = self._reg
        g[:] = 0.0
        if self._reg_blocks:  # the eliminated block's regularization: r ‖S z + s‖²
            r = self._reg_blocks[0]
            H += r * (form.S.T @ form.S)
            g += r * (form.S.T @ form.s)
        for obj in objectives:
            if not obj.active:
                continue
            w = obj.weight
            if len(obj.A) == 1:
                ((block, A),) = obj.A.items()
                if form.is_identity(block):
                    sl = form.z_slices[block]
                    if obj.selection is not None:  # A = rows of the identity
                        index = sl.start + obj.selection
                        H[index, index] += w
                        g[index] -= w * obj.b
                        continue
                    WA = A * w[:, None]
                    H[sl, sl] += A.T @ WA
                    g[sl] -= WA.T @ obj.b
                    continue
            Az = np.empty((obj.b.shape[0], form.num_z))
            shift = self._map(obj.A, Az)
            b = obj.b if shift is None else obj.b - shift
            WA = Az * w[:, None]
            H += Az.T @ WA
            g -= WA.T @ b
        return H, g

    def assemble(
        self, objectives: list[Objective], constraint_sets: list[ConstraintSet]
    ) -> TickProblem:
        """Fills and returns this tick's problem (in the formulation's variables): the
        constraints and the regularization (``qp``; its H and g hold the
        regularization only) and the tasks' weighted rows.

        Raises:
            OcraDrakeError: when a constraint system returned other rows than it declared.
            InvalidInputError: naming the term whose numbers are NaN or infinite.
        """
        qp, form = self.qp, self.formulation
        for s, cset in enumerate(constraint_sets):
            if (
                len(cset.linear) != self._linear_counts[s]
                or len(cset.cones) != self._cone_counts[s]
            ):
                raise OcraDrakeError(
                    f"constraint system {cset.name!r} returned {len(cset.linear)} linear and "
                    f"{len(cset.cones)} cone constraints; it declared {self._linear_counts[s]} "
                    f"and {self._cone_counts[s]}"
                )
        dynamics = None
        if self._dynamics_at is not None:
            s_index, c_index = self._dynamics_at
            dynamics = constraint_sets[s_index].linear[c_index]
            form.update(dynamics)
        self.objective_terms([])
        A = qp.A
        var_lower, var_upper = qp.var_lower, qp.var_upper
        var_lower[:] = -np.inf
        var_upper[:] = np.inf
        z_slices = form.z_slices
        lower_z, upper_z = qp.lower, qp.upper
        k = 0
        for s, cset in enumerate(constraint_sets):
            for c, (index, sl, direct, kept_rows, sharer) in zip(
                cset.linear, self._plan[s], strict=True
            ):
                if index is not None:  # variable bounds: intersect with the others'
                    var_lower[index] = np.maximum(var_lower[index], c.lower)
                    var_upper[index] = np.minimum(var_upper[index], c.upper)
                    continue
                if sharer:  # rows written by their owner: intersect the bounds
                    np.maximum(lower_z[sl], c.lower, out=lower_z[sl])
                    np.minimum(upper_z[sl], c.upper, out=upper_z[sl])
                    continue
                try:
                    if direct:  # every block is a block of z: copy the rows in place
                        rows = A[sl]
                        rows[:] = 0.0
                        for block, Ab in c.A.items():
                            rows[:, z_slices[block]] = Ab
                        lower_z[sl] = c.lower
                        upper_z[sl] = c.upper
                        continue
                    lower, upper, blocks = c.lower, c.upper, c.A
                    if kept_rows:
                        kept = self._kept
                        lower, upper = lower[kept], upper[kept]
                        blocks = {b: Ab[kept] for b, Ab in blocks.items()}
                    shift = self._map(blocks, A[sl])
                    if shift is None:
                        lower_z[sl] = lower
                        upper_z[sl] = upper
                    else:
                        lower_z[sl] = lower - shift
                        upper_z[sl] = upper - shift
                except (ValueError, KeyError) as e:
                    raise OcraDrakeError(
                        f"constraint {c.name!r} does not have its declared shape "
                        f"({sl.stop - sl.start} rows, blocks of z): {e!r}"
                    ) from None
            for c in cset.cones:
                shift = self._map(c.A, qp.cone_A[k])
                qp.cone_c[k][:] = c.c if shift is None else c.c + shift
                k += 1
        if self._internal:  # after the bounds: it reads which contacts are active
            self._add_internal_force_regularization(dynamics)
        # Cheap whole-array checks (sums propagate NaN/inf); the slow search for
        # the culprit runs only when one fails.
        if not (
            np.isfinite(qp.H.sum() + qp.g.sum() + A.sum())
            and not np.isnan(qp.lower).any()
            and not np.isnan(qp.upper).any()
            and not np.isnan(var_lower).any()
            and not np.isnan(var_upper).any()
        ):
            raise InvalidInputError(_find_non_finite(objectives, constraint_sets))
        tasks = self.task_rows(objectives)
        if not np.isfinite(tasks.A.sum() + tasks.b.sum()):
            raise InvalidInputError(_find_non_finite(objectives, constraint_sets))
        return TickProblem(qp=qp, tasks=tasks)

    def dynamics_constraint(self, constraint_sets: list[ConstraintSet]):
        """The equation of motion among this tick's constraint sets, or None."""
        if self._dynamics_at is None:
            return None
        s_index, c_index = self._dynamics_at
        return constraint_sets[s_index].linear[c_index]

    def _add_internal_force_regularization(self, dynamics) -> None:
        """H_ff += w P on the active contacts' forces, P = I − C⁺C, C their columns of
        the floating-base rows of the equation of motion.

        Only the contacts active at this tick count: an inactive contact's
        forces are held at zero by their bounds, and a projector built with its
        columns would penalize part of the active forces' net wrench (with one
        sole's contacts off, eigenvalues up to 0.97 of w on that subspace).
        The inactive forces keep the plain w ‖f‖² (they are zero anyway).

        C⁺C = Cᵀ (C Cᵀ)⁻¹ C through a Cholesky factor L of the small C Cᵀ
        (6 × 6): the rows of L⁻¹ C are an orthonormal basis of C's row space.
        When C Cᵀ is (nearly) singular (a single point contact, collinear
        points) the eigen-decomposition is used instead, and directions below
        1e-12 of its largest eigenvalue are left out.
        """
        sl = self._force_slice
        block = self.qp.H[sl, sl]  # a view of H
        weight = self._force_weight
        block[self._force_diagonal] += weight
        rows = None if dynamics is None else self._floating_base_rows(dynamics)
        if rows is None:
            return
        active, index = self._active_force_blocks()
        if not active:
            return
        C = np.concatenate([dynamics.A[b][rows] for b in active], axis=1)
        if index is None:  # every contact active: the whole block
            block -= weight * _row_space_projector(C)
        else:
            block[index] -= weight * _row_space_projector(C)

    def _active_force_blocks(self):
        """(the force blocks not held at zero by this tick's bounds, their index into
        the force block of H: None when all are active, else an ``np.ix_`` pair)."""
        qp, z_slices = self.qp, self.formulation.z_slices
        flags = tuple(
            not (
                np.all(qp.var_lower[z_slices[b]] == 0.0)
                and np.all(qp.var_upper[z_slices[b]] == 0.0)
            )
            for b in self._force_blocks
        )
        cached = self._active_index.get(flags)
        if cached is None:
            active = [b for b, on in zip(self._force_blocks, flags, strict=True) if on]
            index = None
            if len(active) < len(self._force_blocks):
                start = self._force_slice.start
                offsets = np.concatenate(
                    [np.arange(z_slices[b].start, z_slices[b].stop) - start for b in active]
                    or [np.zeros(0, dtype=int)]
                )
                index = np.ix_(offsets, offsets)
            cached = self._active_index[flags] = (active, index)
        return cached

    def _floating_base_rows(self, dynamics):
        """The rows of the equation of motion with no torque (a slice when contiguous),
        or None when there is none (a fixed base)."""
        rows = self._unactuated
        if rows is None:
            # Rows of the equation of motion with no torque: -B has a zero row.
            rows = np.flatnonzero(~np.any(dynamics.A[TAU] != 0.0, axis=1))
        if not isinstance(rows, slice):
            rows = np.asarray(rows, dtype=int)
            if rows.size and np.array_equal(rows, np.arange(rows[0], rows[-1] + 1)):
                rows = slice(int(rows[0]), int(rows[-1]) + 1)  # a view, not a copy
            self._unactuated = rows
        if isinstance(rows, slice):
            return rows
        return rows if rows.size else None


def _row_space_projector(C: np.ndarray) -> np.ndarray:
    """C⁺C, the orthogonal projector onto the row space of C (k × n, k ≤ n small)."""
    gram = C @ C.T
    scale = max(float(np.max(np.diag(gram))), 1e-300)
    try:
        L = np.linalg.cholesky(gram)
    except np.linalg.LinAlgError:
        L = None
    if L is not None and np.min(np.diag(L)) ** 2 > 1e-10 * scale:
        W = np.linalg.solve(L, C)  # W Wᵀ = L⁻¹ C Cᵀ L⁻ᵀ = I
        return W.T @ W
    eigenvalues, V = np.linalg.eigh(gram)
    keep = eigenvalues > 1e-12 * max(eigenvalues[-1], 1e-300)
    W = (V[:, keep] / np.sqrt(eigenvalues[keep])).T @ C  # rows: an orthonormal basis
    return W.T @ W


class _LayoutModel:
    """The little a full formulation needs of a robot model, from a layout alone."""

    def __init__(self, layout: VariableLayout):
        self.nv = layout.sizes.get(DV, 0)
        self.na = layout.sizes.get(TAU, 0)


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

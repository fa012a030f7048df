"""The compiled assembly: every term's rows written by one C++ call per tick.

A term type the kernel implements hands it a :class:`~ocra_drake.terms.KernelEntry`
(``term.kernel_entry()``): its kind, its build-time fields and a ``pack``
function copying this tick's model quantities (the arrays pydrake computes) and
its command into one flat input buffer. The kernel (``_kernel``, C++ with
Eigen) writes the whole problem into the Python assembler's own arrays, in its
layout, so that both assemblies give the same
:class:`~ocra_drake.controllers.problem.TickProblem` (a test compares them on
every type). A task without an entry runs through its Python term; a
constraint without one (an exact friction cone) makes the whole assembly
Python's. The design is in ``docs/controller.md``.
"""

from __future__ import annotations

import numpy as np

from ocra_drake.controllers.problem import TickProblem
from ocra_drake.controllers.qp import QpAssembler
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.terms import DV, TAU

try:
    from ocra_drake.controllers import _kernel
except ImportError as error:  # pragma: no cover - the package's build makes it
    _kernel = None
    _IMPORT_ERROR = error
else:
    _IMPORT_ERROR = None

#: The assemblies a controller can use (``kernel=`` of the controller, ``--kernel``).
KERNELS = ("compiled", "python")
#: The default: the compiled kernel.
DEFAULT_KERNEL = "compiled"
_FORMULATION_CODES = {"full": 0, "acc-force": 1, "reduced": 2}


def kernel_available() -> bool:
    """Whether the compiled kernel was built (``pip install`` builds it)."""
    return _kernel is not None


def require_kernel() -> None:
    """Raises an error that says how to build the kernel when it is missing.

    Raises:
        OcraDrakeError: naming the compiler and packages the build needs.
    """
    if _kernel is None:
        raise OcraDrakeError(
            "the compiled kernel ocra_drake.controllers._kernel is not built "
            f"({_IMPORT_ERROR}): reinstall the package (pip install -e .) with a C++17 "
            "compiler (Debian: g++) on the machine; pip takes its build requirements "
            "pybind11 and cmeel-eigen (Eigen's headers) from PyPI. Or choose "
            "kernel='python' (--kernel python), the slower assembly of the Python terms."
        )


class CompiledAssembly:
    """Fills a :class:`~ocra_drake.controllers.problem.TickProblem` through the kernel.

    Args:
        assembler: The Python assembler whose arrays (and layout) it writes.
        task_terms: The tasks' terms, in the controller's order.
        constraint_terms: The constraints' terms, in the controller's order.
        model: The robot model.
        relaxable_rows: The rows the controller may relax, or None.

    Attributes:
        compiled: Whether the kernel assembles this problem (False when a
            constraint has no kernel entry: then :meth:`assemble` is Python's).
        where: Type name → "compiled" or "python", for every term's type.

    Raises:
        OcraDrakeError: when the kernel is not built.
    """

    def __init__(
        self,
        assembler: QpAssembler,
        task_terms,
        constraint_terms,
        model,
        relaxable_rows=None,
    ):
        require_kernel()
        self.assembler = assembler
        self.task_terms = tuple(task_terms)
        self.constraint_terms = tuple(constraint_terms)
        self.relaxable_rows = relaxable_rows
        self.model = model
        form = assembler.formulation
        task_entries = [t.kernel_entry() for t in self.task_terms]
        constraint_entries = [c.kernel_entry() for c in self.constraint_terms]
        self.compiled = all(e is not None for e in constraint_entries)
        self.where = {}
        for term, entry in zip(self.task_terms, task_entries, strict=True):
            compiled = entry is not None and self.compiled
            self.where[type(term).__name__] = "compiled" if compiled else "python"
        for term, entry in zip(self.constraint_terms, constraint_entries, strict=True):
            compiled = entry is not None and self.compiled
            self.where[type(term).__name__] = "compiled" if compiled else "python"
        if not self.compiled:
            return
        nv = model.nv
        # The input buffer: M and n, then each entry's inputs.
        offset = [nv * nv + nv]

        def allocate(entry):
            views = {}
            for name, shape in entry.inputs.items():
                count = int(np.prod(shape))
                views[name] = (offset[0], shape)
                offset[0] += count
            return views

        task_plan = [None if e is None else allocate(e) for e in task_entries]
        constraint_plan = [allocate(e) for e in constraint_entries]
        self._input = np.zeros(offset[0])
        buffer = self._input
        self._M = buffer[: nv * nv].reshape(nv, nv)
        self._n = buffer[nv * nv : nv * nv + nv]

        def views_of(plan):
            return {
                name: buffer[o : o + int(np.prod(shape))].reshape(shape)
                for name, (o, shape) in plan.items()
            }

        # Lay out the task rows (names, sizes) as the Python path would.
        rows = assembler.lay_out_tasks(
            [t.config.name for t in self.task_terms], [t.num_rows for t in self.task_terms]
        )
        rows.levels = tuple(int(t.level) for t in self.task_terms)
        self._rows = rows
        force_blocks = assembler.layout.force_blocks()
        kernel_terms = []
        self._packers = []
        self._fallback = []
        for i, (entry, plan) in enumerate(zip(task_entries, task_plan, strict=True)):
            if entry is None:
                self._fallback.append(i)
                continue
            fields = dict(entry.fields)
            fields.update({name: o for name, (o, _) in plan.items()})
            sl = rows.slices[i]
            fields.update(kind=entry.kind, row=sl.start, rows=sl.stop - sl.start, index=i)
            kernel_terms.append(fields)
            self._packers.append((entry.pack, views_of(plan), i, True))
        dynamics_first = []
        for s_index, (term, entry, plan) in enumerate(
            zip(self.constraint_terms, constraint_entries, constraint_plan, strict=True)
        ):
            fields = dict(entry.fields)
            fields.update({name: o for name, (o, _) in plan.items()})
            linear = [r for r in term.shape if not r.cone]
            if len(entry.roles) != len(linear):
                raise OcraDrakeError(
                    f"{type(term).__name__}: kernel roles {entry.roles!r} for "
                    f"{len(linear)} linear constraints"
                )
            for c_index, role in enumerate(entry.roles):
                fields[role] = assembler.placement(s_index, c_index)
            if hasattr(term, "force_block"):
                fields["block"] = force_blocks.index(term.force_block)
            if entry.kind == "dynamics":
                fields["kept"] = [int(r) for r in assembler.kept_dynamics_rows()]
                if fields["rows"]["count"] == 0:
                    del fields["rows"]
            fields["kind"] = entry.kind
            (dynamics_first if entry.kind == "dynamics" else kernel_terms).append(fields)
            self._packers.append((entry.pack, views_of(plan), s_index, False))
        qp = assembler.qp
        B = np.asarray(model.B)
        layout = assembler.regularization_layout()
        z = form.z_slices
        spec = {
            "nv": nv,
            "na": model.na,
            "nz": form.num_z,
            "formulation": _FORMULATION_CODES[form.name],
            "dv0": z[DV].start if form.is_identity(DV) else -1,
            "tau0": z[TAU].start if form.is_identity(TAU) else -1,
            "actuated": [int(i) for i in model.actuated_velocity_indices],
            "unactuated": [
                int(i) for i in np.setdiff1d(np.arange(nv), model.actuated_velocity_indices)
            ],
            "fb_rows": [int(i) for i in np.flatnonzero(~np.any(B != 0.0, axis=1))],
            "forces": [(z[b].start, z[b].stop - z[b].start) for b in force_blocks],
            "B": np.ascontiguousarray(B),
            "input": buffer,
            "M": 0,
            "n": nv * nv,
            "H": qp.H,
            "g": qp.g,
            "A": qp.A,
            "lower": qp.lower,
            "upper": qp.upper,
            "var_lower": qp.var_lower,
            "var_upper": qp.var_upper,
            "TA": rows.A,
            "tb": rows.b,
            "tactive": np.zeros(len(rows.names)),
            "S": form.S,
            "s": form.s,
            **layout,
            "terms": dynamics_first + kernel_terms,
        }
        self._tactive = spec["tactive"]
        self._kernel = _kernel.Kernel(spec)
        self._problem = TickProblem(qp=qp, tasks=rows, relaxable_rows=relaxable_rows)

    def assemble(self, state, task_commands, constraint_params) -> TickProblem:
        """This tick's problem, from the robot state and each system's command."""
        if not self.compiled:
            return self._python(state, task_commands, constraint_params)
        self._M[...] = state.mass_matrix
        self._n[...] = state.nonlinear_terms
        for pack, views, index, is_task in self._packers:
            pack(state, task_commands[index] if is_task else constraint_params[index], views)
        code = self._kernel.run()
        rows = self._rows
        np.greater(self._tactive, 0.5, out=rows.active)
        for i in self._fallback:
            term, command = self.task_terms[i], task_commands[i]
            objective = term.objective(state, command.reference, command.params, **command.extras)
            self.assembler.write_task_rows(i, objective)
        if code or not np.isfinite(rows.A.sum() + rows.b.sum()):
            # A number is not finite: the Python assembly names the term (and raises).
            self._python(state, task_commands, constraint_params)
            raise InvalidInputError("the QP has NaN or inf coefficients (compiled assembly)")
        return self._problem

    def _python(self, state, task_commands, constraint_params) -> TickProblem:
        objectives = [
            term.objective(state, c.reference, c.params, **c.extras)
            for term, c in zip(self.task_terms, task_commands, strict=True)
        ]
        constraint_sets = [
            term.constraints(state, params)
            for term, params in zip(self.constraint_terms, constraint_params, strict=True)
        ]
        problem = self.assembler.assemble(objectives, constraint_sets)
        problem.relaxable_rows = self.relaxable_rows
        return problem

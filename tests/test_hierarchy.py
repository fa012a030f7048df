"""Strict hierarchy (HOCRA) and generalized hierarchical control (GHC) at the QP level.

Oracles, written here independently of the assembler and of the solvers'
level programs, in the full variables x = [ν̇; τ; f] straight from the
objectives and constraint sets:

- a lexicographic reference: level by level, the level's weighted error
  plus the controller's regularization (rewritten here) minimized by
  Clarabel (tolerances 1e-11) with every equality eliminated through an SVD
  null-space basis, the previous levels' residual vectors kept as
  equalities, then polished by an exact KKT solve on Clarabel's active set
  whose multipliers must have the right signs (Clarabel alone stops ~1e-6
  short of the optimum on iCub's level programs);
- for problems with equality constraints only, the classical null-space
  projection solution (Nakamura; no solver, no regularization).

A level's value is its weighted residual norm ‖W^½(A x − b)‖; it must match
the reference within max(1e-6 (1 + ‖W^½ b‖), 10 × the solver's tolerance).

Run ``python tests/test_hierarchy.py`` for the timings of the iCub problem.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions
from utils import TASKSETS

from ocra_drake.controllers.qp import QpAssembler, Regularization, VariableLayout
from ocra_drake.controllers.solvers import SOLVERS, make_backend
from ocra_drake.controllers.strategies.ghc import GeneralizedHierarchy, priorities_from_levels
from ocra_drake.controllers.strategies.hierarchy import HierarchicalSolver, level_rows
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.terms import DV, TAU, ConstraintSet, LinearConstraint, Objective, RowBlock

# ----- the strategies' inputs, and the two comparisons only the tests use -----------------------


def assembled(assembler, objectives, csets):
    """This tick's problem (the assembler's arrays: use it before the next assembly)."""
    return assembler.assemble(objectives, csets)


def weighted_solution(problem, backend, x_guess=None):
    """The weighted sum (WOCRA) of the same tasks, every level summed (for comparisons)."""
    n = problem.qp.H.shape[0]
    H, g = np.zeros((n, n)), np.zeros(n)
    problem.weighted_cost(H, g)
    solution = backend.solve(problem.qp.with_cost(H, g), x_guess)
    if not solution.success:
        raise OcraDrakeError(f"the weighted QP failed: {solution.status}")
    return solution


def daqp_native_hierarchy(problem):
    """The same hierarchy by DAQP's own hierarchical mode (``break_points``): the
    constraints as its first level, each task level's weighted rows as soft equalities of
    the next ones, the Hessian given the regularization. Returns each level's value."""
    import daqp

    base = problem.qp
    levels = level_rows(problem)
    n = base.H.shape[0]
    A = np.vstack([base.A, *[lv.A for lv in levels]])
    lower = np.concatenate([base.var_lower, base.lower, *[lv.b for lv in levels]])
    upper = np.concatenate([base.var_upper, base.upper, *[lv.b for lv in levels]])
    lower = np.where(np.isfinite(lower), lower, -1e30)
    upper = np.where(np.isfinite(upper), upper, 1e30)
    sense = np.where(lower == upper, 5, 0).astype(np.int32)
    breaks = np.cumsum([n + base.A.shape[0]] + [lv.A.shape[0] for lv in levels])
    model = daqp.Model()
    model.settings = {"iter_limit": 10000}
    model.setup(base.H, base.g, A, upper, lower, sense, break_points=breaks.astype(np.int32))
    x, _, flag, _ = model.solve()
    assert int(flag) >= 1, flag
    x = np.asarray(x)
    return [lv.value(x) for lv in levels]


# ----- independent oracles ---------------------------------------------------------------------


def _x_rows(layout, blocks_A) -> np.ndarray:
    m = next(iter(blocks_A.values())).shape[0]
    A = np.zeros((m, layout.num_variables))
    for block, Ab in blocks_A.items():
        A[:, layout[block]] += Ab
    return A


def x_space(layout, objectives, constraint_sets):
    """Levels [(level, W^½A, W^½b)] and constraints (A, lower, upper) in x."""
    by_level = {}
    for obj in objectives:
        if not obj.active:
            continue
        keep = obj.weight > 0
        sw = np.sqrt(obj.weight[keep])
        by_level.setdefault(obj.level, []).append(
            (_x_rows(layout, obj.A)[keep] * sw[:, None], obj.b[keep] * sw)
        )
    levels = [
        (k, np.vstack([a for a, _ in v]), np.concatenate([b for _, b in v]))
        for k, v in sorted(by_level.items())
    ]
    rows, lower, upper = [], [], []
    for cset in constraint_sets:
        for c in cset.linear:
            rows.append(_x_rows(layout, c.A))
            lower.append(c.lower)
            upper.append(c.upper)
    return levels, np.vstack(rows), np.concatenate(lower), np.concatenate(upper)


def regularization_matrix(layout, constraint_sets, reg: Regularization) -> np.ndarray:
    """½ xᵀRx of the controller's regularization, rewritten from its definition:
    diagonal weights, plus ``force`` on the internal forces (projector from a pseudo-inverse)."""
    n = layout.num_variables
    R = np.zeros((n, n))
    forces = layout.force_blocks()
    for block, sl in layout.slices.items():
        if block == DV:
            w = reg.dv
        elif block == TAU:
            w = reg.tau
        else:
            w = reg.force_total if reg.internal_forces_only else reg.force
        R[sl, sl] += w * np.eye(sl.stop - sl.start)
    if forces and reg.internal_forces_only:
        dynamics = next(
            c for s in constraint_sets for c in s.linear if c.name == "EquationOfMotion"
        )
        floating = ~np.any(dynamics.A[TAU] != 0.0, axis=1)
        C = np.hstack([dynamics.A[b][floating] for b in forces])
        P = np.eye(C.shape[1]) - np.linalg.pinv(C, rcond=1e-10) @ C
        fs = slice(layout[forces[0]].start, layout[forces[-1]].stop)
        R[fs, fs] += reg.force * P
    return R


def lexicographic_reference(levels, A, lower, upper, R) -> list[float]:
    """Each level's value at the lexicographic optimum (see the module docstring)."""
    solver = ClarabelSolver()
    options = SolverOptions()
    for key, value in {
        "tol_gap_abs": 1e-11,
        "tol_gap_rel": 1e-11,
        "tol_feas": 1e-11,
        "max_iter": 500,
    }.items():
        options.SetOption(solver.solver_id(), key, value)
    eq = lower == upper
    kept_E, kept_e = [A[eq]], [lower[eq]]
    Ai, li, ui = A[~eq], lower[~eq], upper[~eq]
    finite = np.isfinite(li) | np.isfinite(ui)
    Ai, li, ui = Ai[finite], li[finite], ui[finite]
    values = []
    for _, Ab, bb in levels:
        E, e = np.vstack(kept_E), np.concatenate(kept_e)
        U, s, Vt = np.linalg.svd(E)
        r = int(np.sum(s > 1e-10 * s[0]))
        xp = Vt[:r].T @ ((U[:, :r].T @ e) / s[:r])
        assert np.abs(E @ xp - e).max() < 1e-8 * (1 + np.abs(e).max())
        N = Vt[r:].T
        Q = 2 * (Ab.T @ Ab + R)
        c = -2 * Ab.T @ bb
        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(N.shape[1])
        prog.AddQuadraticCost(N.T @ Q @ N, N.T @ (Q @ xp + c), u, is_convex=True)
        prog.AddLinearConstraint(Ai @ N, li - Ai @ xp, ui - Ai @ xp, u)
        result = solver.Solve(prog, None, options)
        assert result.is_success(), result.get_solution_result()
        x = _polish(xp + N @ result.GetSolution(u), Q, c, E, e, Ai, li, ui)
        values.append(float(np.linalg.norm(Ab @ x - bb)))
        kept_E.append(Ab)
        kept_e.append(Ab @ x)
    return values


def _polish(x, Q, c, E, e, Ai, li, ui, tol=1e-6):
    """The exact KKT point on x's active set, checked optimal (feasible, multiplier signs).

    Starts from the rows Clarabel's x nearly activates and corrects that set (adds a
    violated row, drops a multiplier of the wrong sign) until the KKT point is consistent.
    """
    n = x.size
    Ax = Ai @ x
    lower_set = set(np.flatnonzero(np.abs(Ax - li) < tol * (1 + np.abs(li))))
    upper_set = set(np.flatnonzero(np.abs(Ax - ui) < tol * (1 + np.abs(ui)))) - lower_set
    for _ in range(20):
        low, up = sorted(lower_set), sorted(upper_set)
        G = np.vstack([E, Ai[low], Ai[up]])
        h = np.concatenate([e, li[low], ui[up]])
        K = np.block([[Q, G.T], [G, np.zeros((G.shape[0], G.shape[0]))]])
        sol = np.linalg.lstsq(K, np.concatenate([-c, h]), rcond=1e-14)[0]
        x_star, mu = sol[:n], sol[n:]
        mu_low, mu_up = mu[E.shape[0] : E.shape[0] + len(low)], mu[E.shape[0] + len(low) :]
        scale = 1e-9 * (1 + np.abs(mu).max())
        Ax = Ai @ x_star
        violation = np.maximum(li - Ax, Ax - ui) / (1 + np.minimum(np.abs(li), np.abs(ui)))
        worst = int(np.argmax(violation))
        if violation[worst] > 1e-9:
            (lower_set if li[worst] - Ax[worst] > 0 else upper_set).add(worst)
            continue
        wrong = [low[i] for i in np.flatnonzero(mu_low > scale)]
        wrong += [up[i] for i in np.flatnonzero(mu_up < -scale)]
        if wrong:
            lower_set.discard(wrong[0])
            upper_set.discard(wrong[0])
            continue
        return x_star
    raise AssertionError("the reference's active set did not settle")


def nullspace_reference(levels, E, e) -> list[float]:
    """Each level's value of the null-space projection solution (equality constraints only)."""
    x = np.linalg.pinv(E, rcond=1e-12) @ e
    _, s, Vt = np.linalg.svd(E)
    N = Vt[int(np.sum(s > 1e-10 * s[0])) :].T
    for _, Ab, bb in levels:
        AN = Ab @ N
        x = x + N @ (np.linalg.pinv(AN, rcond=1e-10) @ (bb - Ab @ x))
        _, s, Vt = np.linalg.svd(AN)
        N = N @ Vt[int(np.sum(s > 1e-10 * max(s[0], 1e-300))) :].T
    return [float(np.linalg.norm(Ab @ x - bb)) for _, Ab, bb in levels]


def tolerance(b, solver_tol=0.0) -> float:
    return max(1e-6 * (1 + np.linalg.norm(b)), 10 * solver_tol)


# ----- a synthetic problem ---------------------------------------------------------------------

NDV, NTAU = 12, 4
SYNTHETIC_REG = Regularization(dv=1e-9, tau=1e-9, force=0.0, force_total=0.0)
#: The solvers' tolerance on a level's value, relative to (1 + ‖b̄‖): their ε and stopping
#: tolerances (OSQP: 1e-6), beyond the 1e-6 floor.
SOLVER_TOL = {"daqp": 1e-9, "clarabel": 1e-9, "osqp": 1e-6}


def synthetic(seed: int, inequalities: bool = True):
    """Three conflicting levels on x = [ν̇ (12); τ (4)]: 3 equalities, 4 half-spaces and
    torque bounds. Level 0 holds two tasks on one row with different targets (it cannot be
    met); level 1 asks 5 along a direction a half-space caps at 1 (nor can it, with
    inequalities); level 2 is a posture."""
    rng = np.random.default_rng(seed)
    E_dv, E_tau, e = rng.normal(size=(3, NDV)), rng.normal(size=(3, NTAU)), rng.normal(size=3)
    csets = [ConstraintSet("Dyn", [LinearConstraint("Dyn", {DV: E_dv, TAU: E_tau}, e, e.copy())])]
    shapes = [(RowBlock("Dyn", 3, (DV, TAU)),)]
    T1 = {DV: rng.normal(size=(3, NDV)), TAU: rng.normal(size=(3, NTAU))}
    if inequalities:
        G = {
            DV: np.vstack([T1[DV][:1], rng.normal(size=(3, NDV))]),
            TAU: np.vstack([T1[TAU][:1], np.zeros((3, NTAU))]),
        }
        upper = np.array([1.0, 0.5, 0.5, 0.5])
        csets.append(
            ConstraintSet(
                "Halfspaces", [LinearConstraint("Halfspaces", G, np.full(4, -np.inf), upper)]
            )
        )
        shapes.append((RowBlock("Halfspaces", 4, (DV, TAU)),))
        limit = np.ones(NTAU)
        csets.append(
            ConstraintSet(
                "TorqueLimits",
                [LinearConstraint("TorqueLimits", {TAU: np.eye(NTAU)}, -limit, limit)],
            )
        )
        shapes.append((RowBlock("TorqueLimits", NTAU, (TAU,), bounds=tuple(range(NTAU))),))
    a = rng.normal(size=NDV)
    objectives = [
        Objective(
            "T0a", {DV: np.vstack([a, rng.normal(size=NDV)])}, np.array([2.0, 6.0]), np.ones(2)
        ),
        Objective("T0b", {DV: a[None, :]}, np.array([-1.0]), np.array([2.0])),
        Objective("T1", T1, np.concatenate([[5.0], 3 * rng.normal(size=2)]), np.ones(3), level=1),
        Objective(
            "T2",
            {DV: np.eye(NDV), TAU: np.zeros((NDV, NTAU))},
            2 * rng.normal(size=NDV),
            np.full(NDV, 0.1),
            level=2,
        ),
    ]
    layout = VariableLayout({DV: NDV, TAU: NTAU})
    return layout, shapes, objectives, csets


SEEDS = (1, 2, 3, 4)


def active_inequalities(qp, z, tol=1e-7) -> int:
    Az = qp.A @ z
    inequality = qp.lower != qp.upper
    rows = inequality & ((np.abs(Az - qp.lower) < tol) | (np.abs(Az - qp.upper) < tol))
    bounds = (np.abs(z - qp.var_lower) < tol) | (np.abs(z - qp.var_upper) < tol)
    return int(rows.sum() + bounds.sum())


# ----- HOCRA on the synthetic problems ------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", SEEDS)
def test_each_level_keeps_the_lexicographic_optimum(seed, solver):
    layout, shapes, objectives, csets = synthetic(seed)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    solution = HierarchicalSolver(solver).solve(assembled(assembler, objectives, csets))
    assert solution.complete, solution.status
    assert solution.levels == [0, 1, 2]
    levels, A, lower, upper = x_space(layout, objectives, csets)
    reference = lexicographic_reference(
        levels, A, lower, upper, regularization_matrix(layout, csets, SYNTHETIC_REG)
    )
    for (_, _, b), value, ref in zip(levels, solution.values, reference, strict=True):
        assert abs(value - ref) <= tolerance(b, SOLVER_TOL[solver] * (1 + np.linalg.norm(b)))
    # The problem is what it claims: neither level 0 nor level 1 can be met.
    assert reference[0] > 1.0 and reference[1] > 1.0


@pytest.mark.parametrize("seed", SEEDS)
def test_a_lower_level_uses_the_freedom_left_and_weights_degrade_the_top(seed):
    layout, shapes, objectives, csets = synthetic(seed)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    solution = HierarchicalSolver().solve(assembled(assembler, objectives, csets))
    rows = level_rows(assembled(assembler, objectives, csets))
    for z in solution.level_z:  # inequalities bind at every level
        assert active_inequalities(assembled(assembler, objectives, csets).qp, z) >= 1
    # Blocked (what OCRA's full-Hessian constraint left): the level above's solution.
    for k in (1, 2):
        blocked = rows[k].value(solution.level_z[k - 1])
        assert solution.values[k] < blocked - 1e-3 * (1 + blocked), (k, blocked)
    # Each level keeps its own optimum down to the last level.
    np.testing.assert_allclose(solution.values, solution.own_values, rtol=0, atol=1e-7)
    weighted = weighted_solution(assembled(assembler, objectives, csets), make_backend("daqp"))
    assert rows[0].value(weighted.x) > solution.values[0] + 1e-3


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", SEEDS)
def test_equality_only_matches_the_null_space_projection(seed, solver):
    layout, shapes, objectives, csets = synthetic(seed, inequalities=False)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    solution = HierarchicalSolver(solver).solve(assembled(assembler, objectives, csets))
    levels, A, lower, _ = x_space(layout, objectives, csets)
    reference = nullspace_reference(levels, A, lower)
    for (_, _, b), value, ref in zip(levels, solution.values, reference, strict=True):
        assert abs(value - ref) <= tolerance(b, SOLVER_TOL[solver] * (1 + np.linalg.norm(b)))
    assert reference[0] > 1.0 and reference[2] > 0.1  # the top and the bottom levels conflict


def test_warm_start_and_rank_deficient_levels():
    """Level 0's three rows span two directions (two tasks on one row): two kept rows; a
    warm-started second tick gives the same levels; programs are not rebuilt."""
    layout, shapes, objectives, csets = synthetic(SEEDS[0])
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    solver = HierarchicalSolver()
    first = solver.solve(assembled(assembler, objectives, csets))
    second = solver.solve(assembled(assembler, objectives, csets), first.level_z, first.active)
    np.testing.assert_allclose(second.values, first.values, atol=1e-9)
    rows = level_rows(assembled(assembler, objectives, csets))
    F, _ = solver._kept_rows(rows[0].A, np.zeros((0, rows[0].A.shape[1])))
    assert rows[0].A.shape[0] == 3 and F.shape[0] == 2
    assert solver.rebuilds == 0


def test_daqp_native_hierarchy_is_not_exact():
    """Why the sequence is used rather than DAQP's own hierarchy (``break_points``): on these
    problems DAQP's level 0 is far from the lexicographic optimum (if a DAQP release fixes
    this, this test fails: compare them again)."""
    for seed in SEEDS:
        layout, shapes, objectives, csets = synthetic(seed)
        assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
        native = daqp_native_hierarchy(assembled(assembler, objectives, csets))
        exact = HierarchicalSolver().solve(assembled(assembler, objectives, csets))
        assert native[0] > exact.values[0] + 1e-2


def test_bad_arguments_are_refused():
    layout, shapes, objectives, csets = synthetic(SEEDS[0])
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    with pytest.raises(InvalidInputError, match="'gurobi'"):
        HierarchicalSolver("gurobi")
    with pytest.raises(InvalidInputError, match="relaxation=-1"):
        HierarchicalSolver(relaxation=-1.0)
    bad = copy.deepcopy(objectives)
    bad[0].level = -2
    with pytest.raises(InvalidInputError, match="level=-2"):
        HierarchicalSolver().solve(assembled(assembler, bad, csets))
    ghc = GeneralizedHierarchy([o.name for o in objectives])
    with pytest.raises(InvalidInputError, match=r"1\.5"):
        ghc.solve(assembled(assembler, objectives, csets), np.full((4, 4), 1.5))
    with pytest.raises(InvalidInputError, match=r"\(3, 3\)"):
        ghc.solve(assembled(assembler, objectives, csets), np.zeros((3, 3)))


# ----- GHC on the synthetic problems --------------------------------------------------------------


def _names_levels(objectives):
    return [o.name for o in objectives], {o.name: o.level for o in objectives}


@pytest.mark.parametrize("seed", SEEDS)
def test_ghc_without_priorities_is_the_weighted_sum(seed):
    """α = 0: the metric is the identity (≤ 1e-9), so the QP is the weighted QP: same z."""
    layout, shapes, objectives, csets = synthetic(seed)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    names, _ = _names_levels(objectives)
    ghc = GeneralizedHierarchy(names).solve(
        assembled(assembler, objectives, csets), np.zeros((4, 4))
    )
    weighted = weighted_solution(assembled(assembler, objectives, csets), make_backend("daqp"))
    assert ghc.metric_deviation <= 1e-9
    np.testing.assert_allclose(
        ghc.z, weighted.x, rtol=0, atol=1e-8 * (1 + np.abs(weighted.x).max())
    )


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", SEEDS)
def test_ghc_with_strict_priorities_is_the_hierarchy_for_equalities(seed, solver):
    """α_ij = 1 for j above i, equality constraints only: HOCRA's (and the null-space
    projection's) level values."""
    layout, shapes, objectives, csets = synthetic(seed, inequalities=False)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    names, levels_of = _names_levels(objectives)
    alpha = priorities_from_levels(names, levels_of)
    ghc = GeneralizedHierarchy(names, solver).solve(assembled(assembler, objectives, csets), alpha)
    assert ghc.success
    levels, A, lower, _ = x_space(layout, objectives, csets)
    reference = nullspace_reference(levels, A, lower)
    rows = level_rows(assembled(assembler, objectives, csets))
    for lv, (_, _, b), ref in zip(rows, levels, reference, strict=True):
        assert abs(lv.value(ghc.z) - ref) <= tolerance(
            b, SOLVER_TOL[solver] * (1 + np.linalg.norm(b))
        )


def test_ghc_generalized_projectors():
    """Strict α: P_i kills the rows of the tasks above i (on the constraints' null space) and
    none below; P_i is symmetric with eigenvalues in [0, 1]; it is continuous when two
    priorities cross."""
    layout, shapes, objectives, csets = synthetic(SEEDS[0])
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    problem = assembled(assembler, objectives, csets)
    names, levels_of = _names_levels(objectives)
    ghc = GeneralizedHierarchy(names)
    alpha = priorities_from_levels(names, levels_of)
    V = ghc.equality_basis(problem.qp)
    rows = {name: problem.tasks.rows(i)[0] for i, name in enumerate(names)}
    on_null = {k: a - (a @ V.T) @ V for k, a in rows.items()}
    P = ghc.projector(problem, alpha, "T1")
    assert np.abs(P @ on_null["T0a"].T).max() < 1e-9
    assert np.abs(P @ on_null["T0b"].T).max() < 1e-9
    assert np.abs(P @ on_null["T2"].T - on_null["T2"].T).max() > 0.1  # T2 is not above T1
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    eigenvalues = np.linalg.eigvalsh(P)
    assert eigenvalues.min() > -1e-12 and eigenvalues.max() < 1 + 1e-12
    # T2 projected off T1 by a and off T0a by 1 - a: continuous through a = 0.5.
    i, j, k = names.index("T2"), names.index("T1"), names.index("T0a")
    projectors = []
    for a in (0.5 - 1e-7, 0.5, 0.5 + 1e-7):
        alpha_a = np.zeros((4, 4))
        alpha_a[i, j], alpha_a[i, k] = a, 1 - a
        projectors.append(ghc.projector(problem, alpha_a, "T2"))
    assert np.abs(projectors[0] - projectors[2]).max() < 1e-5


def _ramp_steps(ghc, problem, alphas):
    zs = []
    guess = None
    for alpha in alphas:
        solution = ghc.solve(problem, alpha, active_guess=guess)
        assert solution.success
        guess = solution.active
        zs.append(solution.z)
    return np.array(zs)


def _assert_continuous(ghc, problem, alpha_of, label):
    """Finite differences of z w.r.t. s with steps h and h/10 over s ∈ [0, 1]: a jump would
    make the small-step quotient ~10× the large-step one; both stay bounded."""
    coarse = np.linspace(0.0, 1.0, 21)
    z = _ramp_steps(ghc, problem, [alpha_of(s) for s in coarse])
    span = np.linalg.norm(z[-1] - z[0]) + np.abs(z).max() * 1e-3
    slope_h = np.linalg.norm(np.diff(z, axis=0), axis=1) / 0.05
    worst = int(np.argmax(slope_h))
    fine = np.linspace(coarse[worst], coarse[worst + 1], 11)
    zf = _ramp_steps(ghc, problem, [alpha_of(s) for s in fine])
    slope_fine = np.linalg.norm(np.diff(zf, axis=0), axis=1) / 0.005
    assert slope_fine.max() <= 3.0 * slope_h[worst] + 1e-9, (label, slope_fine.max())
    assert slope_h.max() <= 50.0 * span, (label, slope_h.max(), span)


@pytest.mark.parametrize("seed", SEEDS)
def test_ghc_varies_continuously_with_the_priorities(seed):
    layout, shapes, objectives, csets = synthetic(seed)
    assembler = QpAssembler(layout, shapes, SYNTHETIC_REG)
    names, levels_of = _names_levels(objectives)
    strict = priorities_from_levels(names, levels_of)
    ghc = GeneralizedHierarchy(names)
    _assert_continuous(ghc, assembled(assembler, objectives, csets), lambda s: s * strict, "ramp")
    i, j = names.index("T1"), names.index("T0a")

    def swap(s):  # T1 and T0a exchange their priorities
        alpha = strict.copy()
        alpha[i, j], alpha[j, i] = 1.0 - s, s
        return alpha

    _assert_continuous(ghc, assembled(assembler, objectives, csets), swap, "swap")


# ----- iCub: balance above a 45 cm reach ---------------------------------------------------------

ICUB_LEVELS = {
    "ComTask": 0,
    "LeftHandFarReach": 1,
    "LeftHandReach": 1,
    "TorsoOrientationTask": 2,
    "FullPosture": 2,
}


def icub_problem(plant, standing_q, taskset="reach_far.xml", ticks=0, formulation="full"):
    """A task set's objectives and constraint sets on iCub after ``ticks`` controller ticks
    from standing, with the CoM at level 0, the hand at level 1 and the torso and posture
    at level 2."""
    from ocra_drake.server import WholeBodyController
    from ocra_drake.taskset import read_taskset

    wbc = WholeBodyController(
        plant=plant,
        taskset=read_taskset(TASKSETS / taskset),
        solver="daqp",
        formulation=formulation,
    )
    context = wbc.CreateDefaultContext()
    state = np.concatenate([standing_q, np.zeros(plant.num_velocities())])
    wbc.GetInputPort("estimated_state").FixValue(context, state)
    wbc.ExecuteInitializationEvents(context)
    for _ in range(ticks):  # the references move on (the state is held)
        context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    controller = wbc.controller
    cc = wbc.GetSubsystemContext(controller, context)
    objectives = [
        copy.deepcopy(task.objective_output.Eval(wbc.GetSubsystemContext(task, context)))
        for task in wbc.tasks.values()
    ]
    for obj in objectives:
        obj.level = ICUB_LEVELS[obj.name]
    systems = [*wbc.constraints.values(), *wbc.contacts.values()]
    csets = [
        copy.deepcopy(system.constraints_output.Eval(wbc.GetSubsystemContext(system, context)))
        for system in systems
    ]
    assembler = controller._ws(cc).assembler
    return controller.layout, assembler, objectives, csets


@pytest.fixture(scope="module")
def icub_reach(icub_plant, standing_q):
    """reach_far.xml: standing, the left hand asked 45 cm forward."""
    return icub_problem(icub_plant, standing_q)


@pytest.fixture(scope="module")
def icub_shift(icub_plant, standing_q):
    """shift_and_reach.xml, 100 ticks in: the CoM 2 cm left, the hand 5 cm forward."""
    return icub_problem(icub_plant, standing_q, "shift_and_reach.xml", ticks=100)


def test_icub_balance_is_kept_while_the_hand_reaches(icub_reach):
    layout, assembler, objectives, csets = icub_reach
    solution = HierarchicalSolver().solve(assembled(assembler, objectives, csets))
    assert solution.complete, solution.status
    levels, A, lower, upper = x_space(layout, objectives, csets)
    reference = lexicographic_reference(
        levels, A, lower, upper, regularization_matrix(layout, csets, Regularization())
    )
    for (_, _, b), value, ref in zip(levels, solution.values, reference, strict=True):
        assert abs(value - ref) <= tolerance(b, SOLVER_TOL["daqp"] * (1 + np.linalg.norm(b)))
    rows = level_rows(assembled(assembler, objectives, csets))
    com, hand = rows[0], rows[1]
    # The CoM keeps its level-0 optimum (≈ 0: balance is feasible) ...
    assert abs(solution.values[0] - solution.own_values[0]) <= 1e-8
    assert solution.values[0] < 1e-5
    # ... while the hand gets what is left: far better than at the balance-only solution.
    assert solution.values[1] < 0.01 * hand.value(solution.level_z[0])
    # Weighted, the reach pulls the CoM off its optimum.
    weighted = weighted_solution(assembled(assembler, objectives, csets), make_backend("daqp"))
    assert com.value(weighted.x) > 0.1 and com.value(weighted.x) > 1e3 * solution.values[0]
    # Inequalities bind below level 0 (the problem is not an equality-only one).
    assert active_inequalities(assembled(assembler, objectives, csets).qp, solution.level_z[1]) >= 1


#: Agreement of each backend's level values with DAQP's on iCub, relative to
#: (1 + ‖b̄_k‖ + value_k): Clarabel and OSQP stop short of DAQP's exact active set.
ICUB_BACKEND_TOL = {"clarabel": 5e-6, "osqp": 5e-5}


def _assert_backends_agree(problem, solver, tol=None, reference=None):
    _, assembler, objectives, csets = problem
    if reference is None:
        reference = HierarchicalSolver("daqp").solve(assembled(assembler, objectives, csets)).values
    solution = HierarchicalSolver(solver).solve(assembled(assembler, objectives, csets))
    assert solution.complete, solution.status
    rows = level_rows(assembled(assembler, objectives, csets))
    tol = ICUB_BACKEND_TOL[solver] if tol is None else tol
    for lv, value, ref in zip(rows, solution.values, reference, strict=True):
        scale = 1 + np.linalg.norm(lv.b) + ref
        assert abs(value - ref) <= tol * scale, (lv.level, value, ref)


@pytest.mark.parametrize("formulation", ["reduced", "acc-force"])
def test_icub_formulations_give_the_same_levels(icub_plant, standing_q, icub_shift, formulation):
    """The levels are those of the (same) problem in other variables (DAQP, to 1e-7)."""
    _, assembler, objectives, csets = icub_shift
    full = HierarchicalSolver().solve(assembled(assembler, objectives, csets)).values
    other = icub_problem(icub_plant, standing_q, "shift_and_reach.xml", 100, formulation)
    assert other[1].formulation.name == formulation
    _assert_backends_agree(other, "daqp", tol=1e-7, reference=full)


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_icub_backends_give_the_same_levels(icub_shift, solver):
    _assert_backends_agree(icub_shift, solver)


def test_icub_clarabel_gives_the_levels_of_the_far_reach(icub_reach):
    """(OSQP fails some of the far reach's level programs from run to run, as it fails the
    weighted QP of that state: it is compared on the shift-and-reach problem only.)"""
    _assert_backends_agree(icub_reach, "clarabel")


def test_icub_ghc_limits_and_continuity(icub_reach):
    _, assembler, objectives, csets = icub_reach
    names = [o.name for o in objectives]
    strict = priorities_from_levels(names, ICUB_LEVELS)
    ghc = GeneralizedHierarchy(names)
    # α = 0: the weighted solution.
    free = ghc.solve(assembled(assembler, objectives, csets), np.zeros_like(strict))
    assert free.metric_deviation <= 1e-9
    weighted = weighted_solution(assembled(assembler, objectives, csets), make_backend("daqp"))
    np.testing.assert_allclose(free.z, weighted.x, atol=1e-8 * (1 + np.abs(weighted.x).max()))
    # Strict α without the inequalities: HOCRA's levels, to the regularization's bias (the
    # two bias the levels differently, by up to ~2e-5 here: the internal forces' 1e-5).
    equalities = copy.deepcopy(csets)
    for cset in equalities:
        for c in cset.linear:
            free_rows = c.lower != c.upper
            c.lower = np.where(free_rows, -np.inf, c.lower)
            c.upper = np.where(free_rows, np.inf, c.upper)
    hocra = HierarchicalSolver().solve(assembled(assembler, objectives, equalities))
    ghc_strict = ghc.solve(assembled(assembler, objectives, equalities), strict)
    rows = level_rows(assembled(assembler, objectives, csets))
    for lv, ref in zip(rows, hocra.values, strict=True):
        assert abs(lv.value(ghc_strict.z) - ref) <= 5e-5 * (1 + np.linalg.norm(lv.b) + ref)
    # With the inequalities, strict α favours the CoM over the weighted sum, continuously.
    ghc_full = ghc.solve(assembled(assembler, objectives, csets), strict)
    assert rows[0].value(ghc_full.z) < 0.5 * rows[0].value(weighted.x)
    _assert_continuous(ghc, assembled(assembler, objectives, csets), lambda s: s * strict, "ramp")


# ----- timings (reported, not asserted) ---------------------------------------------------------


def _timings(repeats: int = 30) -> None:  # pragma: no cover - run by hand
    """Median wall time (assembly and solves) of the weighted QP, HOCRA's three levels and
    GHC (strict α), each backend warm-started from its previous solve of the same problem."""
    from ocra_drake.robots.icub import icub_standing_positions, make_icub_control_plant

    plant = make_icub_control_plant()
    q = icub_standing_positions(plant)
    for taskset, ticks in (("reach_far.xml", 0), ("shift_and_reach.xml", 100)):
        _, assembler, objectives, csets = icub_problem(plant, q, taskset, ticks)
        names = [o.name for o in objectives]
        strict = priorities_from_levels(names, ICUB_LEVELS)
        for solver in SOLVERS:
            backend = make_backend(solver)
            hierarchy = HierarchicalSolver(solver)
            ghc = GeneralizedHierarchy(names, solver)
            times = {"weighted": [], "hocra": [], "ghc": []}
            x = x_active = warm = guess = active = None
            for _ in range(repeats):
                t = time.perf_counter()
                problem = assembled(assembler, objectives, csets)
                H, g = np.zeros_like(problem.qp.H), np.zeros_like(problem.qp.g)
                problem.weighted_cost(H, g)
                s = backend.solve(problem.qp.with_cost(H, g), x, x_active)
                times["weighted"].append(time.perf_counter() - t)
                x, x_active = (s.x, s.active) if s.success else (None, None)
                t = time.perf_counter()
                h = hierarchy.solve(problem, *warm) if warm else hierarchy.solve(problem)
                times["hocra"].append(time.perf_counter() - t)
                warm = (h.level_z, h.active)
                t = time.perf_counter()
                g = ghc.solve(problem, strict, guess, active)
                times["ghc"].append(time.perf_counter() - t)
                guess, active = g.z, g.active
            medians = {k: f"{1e3 * np.median(v):.2f} ms" for k, v in times.items()}
            print(taskset, solver, medians)


if __name__ == "__main__":  # pragma: no cover
    _timings()

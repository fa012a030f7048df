"""The BALANCE fallback's contact forces against Drake's own statics.

At iCub standing postures perturbed by 0.1 rad of joint noise, with the QP
disabled from the first tick (so BALANCE runs, with a PD of zero: the last good
posture is the current one, at rest), the torques sent and the forces the
fallback chose are checked with quantities computed here from a fresh plant
Context (gravity, the contact points' Jacobians and frames): the static
equation of motion B τ + Σ Jᵀ f + τ_g = 0, every normal force ≥ 0 and every
force inside its friction cone. Where the cones cannot hold a posture, a
second solver (Clarabel, on a program written here) says how close any forces
inside the cones can come, and the fallback must come as close. The old closed
form (no cones) is shown to fail the same checks at the same postures.

No QP is solved in these tests (the QP is disabled on every tick), so their
results do not depend on the machine's load.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import ClarabelSolver, MathematicalProgram
from utils import TASKSETS

from ocra_drake.controllers import fallback
from ocra_drake.controllers.fallback import (
    ControlMode,
    FallbackPolicy,
    contact_force_rows,
    static_balance_torques,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset
from ocra_drake.terms import TAU

KV = JacobianWrtVariable.kV
#: Joint noise of the perturbed postures, rad.
NOISE = 0.1
#: Postures at which the old closed form pulls on a corner or slides (seed 3: the
#: cones cannot hold it at all).
SEEDS = (2, 3, 5)
#: Force tolerance of the cone checks, N (DAQP's primal tolerance is 1e-6).
TOL = 1e-5


def controller(plant, taskset="standing.xml", **kwargs) -> WholeBodyController:
    kwargs.setdefault("fallback", FallbackPolicy(hold_ticks=0))
    return WholeBodyController(plant=plant, taskset=read_taskset(TASKSETS / taskset), **kwargs)


def perturbed(plant, q, seed) -> np.ndarray:
    """The state at rest at q with every joint (not the floating base) moved by noise."""
    q = q.copy()
    q[7:] += np.random.default_rng(seed).normal(scale=NOISE, size=q.size - 7)
    return np.concatenate([q, np.zeros(plant.num_velocities())])


def balance_tick(wbc, x, monkeypatch):
    """One BALANCE tick at state x from a fresh Context (QP disabled): the torques sent,
    what the fallback saw and returned ("result": (τ, {contact: forces}), "qp": a copy of
    the tick's QP, "z_slices") and the Context."""
    seen = {}
    original = wbc.controller.balance_forces

    def spy(robot_state, problem, z_slices):
        result = original(robot_state, problem, z_slices)
        seen.update(result=result, qp=copy.deepcopy(problem.qp), z_slices=dict(z_slices))
        return result

    monkeypatch.setattr(wbc.controller, "balance_forces", spy)
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    wbc.ExecuteInitializationEvents(context)
    wbc.GetInputPort("qp_enabled").FixValue(context, [0.0])
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    monkeypatch.undo()
    status = wbc.GetOutputPort("status").Eval(context)
    assert status.mode == ControlMode.BALANCE
    tau_sent = wbc.GetOutputPort("actuation").Eval(context).copy()
    return tau_sent, seen, context


class Statics:
    """Drake's gravity and contact geometry at a state, from a fresh plant Context.

    Attributes:
        tau_g: (nv,) generalized gravity force.
        B: (nv, na) actuation matrix; ``base`` its zero rows (the floating base).
        points: contact → list of (J (3, nv), R_WC) of its force points, in the
            order of its force block.
    """

    def __init__(self, plant, wbc, x):
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, x)
        W = plant.world_frame()
        self.tau_g = plant.CalcGravityGeneralizedForces(context)
        self.B = plant.MakeActuationMatrix()
        self.base = np.flatnonzero(~self.B.any(axis=1))
        self.points = {}
        for name in wbc.controller.contact_names:
            contact = wbc.contacts[name]
            frame = plant.GetFrameByName(contact.frame_name)
            R_WC = frame.CalcPoseInWorld(context).rotation().matrix() @ contact.R_FC
            self.points[name] = [
                (plant.CalcJacobianTranslationalVelocity(context, KV, frame, p, W, W), R_WC)
                for p in contact.term.support_points()
            ]

    def generalized_force(self, forces) -> np.ndarray:
        """Σ Jᵀ f of the forces (contact → its stacked point forces, world axes)."""
        total = np.zeros_like(self.tau_g)
        for name, points in self.points.items():
            for (J, _), f in zip(points, np.reshape(forces[name], (-1, 3)), strict=True):
                total += J.T @ f
        return total

    def jacobian_T(self) -> np.ndarray:
        return np.hstack([J.T for points in self.points.values() for J, _ in points])

    def split(self, f: np.ndarray) -> dict:
        """A flat force vector (in the order of :meth:`jacobian_T`) by contact."""
        out, start = {}, 0
        for name, points in self.points.items():
            out[name] = f[start : start + 3 * len(points)]
            start += 3 * len(points)
        return out

    def normal_tangential(self, forces):
        """Per force point: (contact, f_n, f_t (2,)) in its contact frame (z_C into the
        ground, so f_n = −z_C · f)."""
        for name, points in self.points.items():
            for (_, R_WC), f in zip(points, np.reshape(forces[name], (-1, 3)), strict=True):
                yield name, -R_WC[:, 2] @ f, R_WC[:, :2].T @ f


def friction(wbc, context, name):
    contact = wbc.contacts[name]
    mu, margin = contact.friction(wbc.GetSubsystemContext(contact, context))
    return mu, margin, contact.config.num_facets


def cone_violations(statics, wbc, context, forces) -> list[str]:
    """The points whose force pulls or lies outside the exact cone |f_t| ≤ μ f_n."""
    bad = []
    for name, f_n, f_t in statics.normal_tangential(forces):
        mu = friction(wbc, context, name)[0]
        if f_n < -TOL or np.linalg.norm(f_t) > mu * f_n + TOL:
            bad.append(f"{name}: f_n={f_n:.3g} N, |f_t|/f_n={np.linalg.norm(f_t) / f_n:.3g}")
    return bad


def facets(mu, num_facets):
    """(directions (n, 2) in the contact plane, μ_i): OCRA's pyramid inscribed in the cone
    of μ, its facet i bounding the tangential force along direction i by μ_i f_n."""
    theta = 2 * np.pi * np.arange(num_facets) / num_facets
    return np.column_stack([np.cos(theta), np.sin(theta)]), mu * np.cos(np.pi / num_facets)


def least_base_residual(statics, wbc, context, with_margins=True) -> float:
    """The smallest ‖J_uᵀ f + τ_g,u‖ of any forces inside the contacts' pyramids with their
    margin (each facet's unit row at least ``margin`` from the force; no margin when
    ``with_margins`` is False), by Clarabel."""
    prog = MathematicalProgram()
    C = statics.jacobian_T()[statics.base]
    f = prog.NewContinuousVariables(C.shape[1], "f")
    d = -statics.tau_g[statics.base]
    prog.AddQuadraticCost(2 * C.T @ C, -2 * C.T @ d, f, is_convex=True)
    k = 0
    for name, points in statics.points.items():
        mu, margin, n = friction(wbc, context, name)
        margin = margin if with_margins else 0.0
        directions, mu_i = facets(mu, n)
        for _, R_WC in points:
            # direction · f_t − μ_i f_n ≤ −margin √(1 + μ_i²)
            rows = directions @ R_WC[:, :2].T + mu_i * R_WC[:, 2]
            prog.AddLinearConstraint(
                rows, np.full(n, -np.inf), np.full(n, -margin * np.hypot(1, mu_i)), f[k : k + 3]
            )
            k += 3
    result = ClarabelSolver().Solve(prog)
    assert result.is_success()
    return float(np.linalg.norm(C @ result.GetSolution(f) - d))


def check_balance(plant, wbc, standing_q, seed, monkeypatch, *, pyramid=True):
    """The checks of one perturbed posture.

    Returns:
        (the floating-base residual ‖J_uᵀ f + τ_g,u‖, N and N·m; max |τ_g|, the
        scale of the problem; the tick's Context; what the fallback saw).
    """
    x = perturbed(plant, standing_q, seed)
    tau_sent, seen, context = balance_tick(wbc, x, monkeypatch)
    tau, forces = seen["result"]
    # The PD is zero (at rest on the last good posture): the torques sent are the balance's.
    np.testing.assert_array_equal(tau_sent, tau)
    statics = Statics(plant, wbc, x)
    residual = statics.B @ tau + statics.generalized_force(forces) + statics.tau_g
    scale = np.abs(statics.tau_g).max()
    actuated = np.setdiff1d(np.arange(residual.size), statics.base)
    # The joints' rows: the torques are those of these forces.
    assert np.abs(residual[actuated]).max() < 1e-9 * scale
    # Every force pushes, inside its friction cone.
    assert cone_violations(statics, wbc, context, forces) == []
    base_residual = float(np.linalg.norm(residual[statics.base]))
    # Where the cones with their margins can hold the posture the margins are kept; where
    # they cannot, the fallback drops the margins (the cones themselves stay).
    balanced = base_residual < 1e-9 * scale
    if pyramid:  # inside the contact's own pyramid, the margin away from each facet
        for name, f_n, f_t in statics.normal_tangential(forces):
            mu, margin, n = friction(wbc, context, name)
            margin = margin if balanced else 0.0
            directions, mu_i = facets(mu, n)
            assert np.all(directions @ f_t - mu_i * f_n <= -margin * np.hypot(1, mu_i) + TOL)
    # The floating base's rows: balanced as well as any forces inside the cones can.
    if pyramid:
        least = least_base_residual(statics, wbc, context, with_margins=balanced)
        assert base_residual <= least * (1 + 1e-4) + 1e-9 * scale
    # The old closed form, at the same posture (Drake's gravity and Jacobians), pulls or slides.
    _, f_old = static_balance_torques(
        statics.tau_g, statics.jacobian_T(), actuated, statics.base, 1e-6
    )
    assert cone_violations(statics, wbc, context, statics.split(f_old)) != []
    return base_residual, scale, context, seen


@pytest.fixture(scope="module")
def standing(icub_plant):
    return controller(icub_plant)


@pytest.mark.parametrize("seed", SEEDS)
def test_balance_at_perturbed_postures_pushes_inside_the_friction_cones(
    icub_plant, standing_q, standing, seed, monkeypatch
):
    """BALANCE at a perturbed posture (0.1 rad): every normal force ≥ 0, every corner inside
    its cone (and its pyramid, with the margin), the torques sent exactly those of the
    forces, and the floating base balanced (seeds 2, 5: to 1e-9 of the largest gravity
    force) or, where the cones cannot hold the posture (seed 3: the least floating-base
    residual is well above 1 N or N·m), as closely as any forces inside the cones (without
    their margins, which the fallback then drops) can.

    Broken by: the cone rows dropped from the balance QP (contact_force_rows keeping no
    row: corners pull, down to −155 N at seed 3); the infeasible case sent to the
    closed form instead of the nearest wrench (seed 3 pulls)."""
    residual, scale, _, _ = check_balance(icub_plant, standing, standing_q, seed, monkeypatch)
    if seed == 3:
        assert residual > 1.0  # out of the cones' reach: the comparison above means something
    else:
        assert residual < 1e-9 * scale


def test_balance_with_planar_soles_pushes_inside_the_corner_cones(
    icub_plant, standing_q, monkeypatch
):
    """The same checks with PlanarContact soles (4 corner forces in one block each).

    Broken by: the cone rows dropped from the balance QP."""
    wbc = controller(icub_plant, "standing_planar.xml")
    for seed in (2, 5):
        residual, scale, _, _ = check_balance(icub_plant, wbc, standing_q, seed, monkeypatch)
        assert residual < 1e-9 * scale


def test_balance_with_exact_cones_pushes_inside_them(icub_plant, standing_q, monkeypatch):
    """Exact (second-order) cones: the balance QP inscribes a pyramid in each, so every
    force is inside the exact cone with its margin, μ f_n − |f_t| ≥ margin √(1 + μ²).

    Broken by: the exact cones left out of contact_force_rows (corners pull)."""
    wbc = controller(icub_plant, solver="clarabel", friction_cone="exact")
    for seed in (2, 5):
        residual, scale, context, seen = check_balance(
            icub_plant, wbc, standing_q, seed, monkeypatch, pyramid=False
        )
        assert residual < 1e-9 * scale
        statics = Statics(icub_plant, wbc, perturbed(icub_plant, standing_q, seed))
        for name, f_n, f_t in statics.normal_tangential(seen["result"][1]):
            mu, margin, _ = friction(wbc, context, name)
            assert mu * f_n - np.linalg.norm(f_t) >= margin * np.hypot(1, mu) - TOL


@pytest.mark.parametrize("formulation", ["acc-force", "full", "reduced"])
def test_the_balance_qp_takes_exactly_the_contacts_cone_rows(
    icub_plant, standing_q, formulation, monkeypatch
):
    """In every formulation, the rows the balance QP takes from the tick's QP are exactly
    the contacts' friction-cone rows and normal-force caps (those with a finite bound), by
    the assembler's own row names; in "reduced" (z = [τ; f]) the no-motion rows, which
    mix τ and f, are left out.

    Broken by: keeping the rows that touch other variables than the forces too."""
    wbc = controller(icub_plant, formulation=formulation)
    _, seen, _ = balance_tick(wbc, perturbed(icub_plant, standing_q, 2), monkeypatch)
    qp, z_slices = seen["qp"], seen["z_slices"]
    blocks = wbc.controller.layout.force_blocks()
    slices = [z_slices[b] for b in blocks]
    rows = contact_force_rows(qp, slices, slices)
    expected, no_motion = [], []
    for name, sl in zip(qp.constraint_names, qp.constraint_rows, strict=True):
        index = np.arange(sl.start, sl.stop)
        if name.endswith(("/friction_cone", "/normal_force_cap")):
            finite = np.isfinite(qp.lower[index]) | np.isfinite(qp.upper[index])
            expected.extend(index[finite])
        elif name.endswith("/no_motion"):
            no_motion.extend(index)
    columns = np.concatenate([np.arange(s.start, s.stop) for s in slices])
    np.testing.assert_array_equal(rows.columns, columns)
    np.testing.assert_array_equal(rows.A, qp.A[np.ix_(expected, columns)])
    np.testing.assert_array_equal(rows.upper, qp.upper[expected])
    np.testing.assert_array_equal(rows.lower, qp.lower[expected])
    assert len(expected) == 6 * len(blocks)  # the 6 facets per corner (caps free at rest)
    if formulation == "reduced":  # no-motion rows on τ and f: there to be left out
        tau = z_slices[TAU]
        assert np.abs(qp.A[no_motion][:, tau]).max() > 0
        assert np.abs(qp.A[no_motion][:, columns]).max() > 0


def test_balance_falls_back_to_the_closed_form_when_daqp_fails(
    icub_plant, standing_q, standing, monkeypatch
):
    """If DAQP reports a failure (here its iteration limit, emulated), BALANCE still sends
    finite torques: the closed form's, whose forces balance every row of Drake's static
    equation of motion (and, without cones, pull on some corners at this posture).

    Broken by: no closed form behind the balance QP (a failed solve's NaN sent on)."""

    def failing(H, f, A, bupper, blower, sense, **settings):
        return np.full(H.shape[0], np.nan), np.nan, -4, {}

    monkeypatch.setattr(fallback.daqp, "solve", failing)
    x = perturbed(icub_plant, standing_q, 2)
    tau_sent, seen, context = balance_tick(standing, x, monkeypatch)  # (undoes the patch)
    tau, forces = seen["result"]
    assert np.all(np.isfinite(tau_sent))
    np.testing.assert_array_equal(tau_sent, tau)
    statics = Statics(icub_plant, standing, x)
    residual = statics.B @ tau + statics.generalized_force(forces) + statics.tau_g
    assert np.abs(residual).max() < 1e-9 * np.abs(statics.tau_g).max()
    assert cone_violations(statics, standing, context, forces) != []

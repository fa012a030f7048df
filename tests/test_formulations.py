"""Every formulation and every solver backend gives the torques of the full problem.

On a set of recorded states (the standing robot perturbed and moving), each
(formulation, solver) pair must return the torques of the full problem
solved by an exact active-set method within 1e-3 N·m, with a solution that
satisfies the equation of motion to 1e-6 (checked on the recovered
[ν̇; τ; f] against the robot state, independently of the formulation).
"""

from __future__ import annotations

import numpy as np
import pytest
from utils import TASKSETS

from ocra_drake.constraints.equation_of_motion import EquationOfMotionTerm
from ocra_drake.controllers.formulations import FORMULATIONS
from ocra_drake.controllers.qp import _row_space_projector
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset
from ocra_drake.terms import force_block

TASKSET_FILES = ("standing.xml", "standing_planar.xml")


def recorded_states(plant, standing_q, count=4, seed=5):
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = standing_q.copy()
        q[7:] += rng.normal(scale=0.02, size=q.size - 7)
        v = np.zeros(plant.num_velocities())
        v[6:] = rng.normal(scale=0.1, size=v.size - 6)
        states.append(np.concatenate([q, v]))
    return states


def solve_states(plant, standing_q, taskset_file, formulation, solver):
    wbc = WholeBodyController(
        plant=plant,
        taskset=read_taskset(TASKSETS / taskset_file),
        formulation=formulation,
        solver=solver,
    )
    context = wbc.CreateDefaultContext()
    rest = np.concatenate([standing_q, np.zeros(plant.num_velocities())])
    wbc.GetInputPort("estimated_state").FixValue(context, rest)
    wbc.ExecuteInitializationEvents(context)
    results = []
    for x in recorded_states(plant, standing_q):
        wbc.GetInputPort("estimated_state").FixValue(context, x)
        context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
        status = wbc.GetOutputPort("status").Eval(context)
        assert status.success, (formulation, solver, status.solver_result)
        results.append(solution_of(wbc, context))
    return results


def solution_of(wbc, context):
    tau = wbc.GetOutputPort("actuation").Eval(context).copy()
    dv = wbc.GetOutputPort("accelerations").Eval(context).copy()
    f = wbc.GetOutputPort("contact_forces").Eval(context).copy()
    layout = wbc.controller.layout
    forces, start = {}, 0
    for block in layout.force_blocks():
        size = layout.sizes[block]
        forces[block] = f[start : start + size]
        start += size
    jacobians = [
        c.jacobian_output.Eval(wbc.GetSubsystemContext(c, context)) for c in wbc.contacts.values()
    ]
    state = wbc.controller.robot_state_input.Eval(wbc.GetSubsystemContext(wbc.controller, context))
    residual = EquationOfMotionTerm.residual(state, dv, tau, forces, jacobians)
    return tau, residual


@pytest.fixture(scope="module")
def references(icub_plant, standing_q):
    return {
        file: solve_states(icub_plant, standing_q, file, "full", "daqp") for file in TASKSET_FILES
    }


@pytest.mark.parametrize("taskset_file", TASKSET_FILES)
@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_formulation_and_backend_give_the_full_problem_torques(
    taskset_file, formulation, solver, references, icub_plant, standing_q
):
    results = solve_states(icub_plant, standing_q, taskset_file, formulation, solver)
    for (tau, residual), (tau_ref, _) in zip(results, references[taskset_file], strict=True):
        assert np.abs(residual).max() <= 1e-6
        np.testing.assert_allclose(tau, tau_ref, atol=1e-3, rtol=0)
    # The torques are not trivially equal: the states differ and the legs work.
    assert np.abs(results[0][0] - results[1][0]).max() > 0.05
    assert np.abs(results[0][0]).max() > 5.0


def test_each_formulation_keeps_its_rows_of_the_dynamics(icub_plant):
    """full keeps the nv rows of the equation of motion, acc-force the 6 floating-base
    rows, reduced none; the variables are [ν̇; τ; f], [ν̇; f] and [τ; f]."""
    taskset = read_taskset(TASKSETS / "standing_planar.xml")
    nv, na = 38, 32
    expected = {"full": (nv, nv + na), "acc-force": (6, nv), "reduced": (0, na)}
    for formulation, (dynamics_rows, without_forces) in expected.items():
        wbc = WholeBodyController(plant=icub_plant, taskset=taskset, formulation=formulation)
        ctrl = wbc.controller
        rows = {name: sl.stop - sl.start for name, sl in ctrl.constraint_rows.items()}
        assert rows.get("EquationOfMotion", 0) == dynamics_rows, formulation
        forces = sum(ctrl.layout.sizes[force_block(n)] for n in wbc.contacts)
        assert ctrl.strategy_setup.num_z == without_forces + forces, formulation


@pytest.mark.parametrize("columns, rank", [(24, 6), (3, 3), (12, 4)])
def test_the_internal_force_projector_is_the_pseudo_inverse_one(columns, rank):
    """C⁺C of two sole rows (full rank), a single point contact and a rank-deficient C."""
    rng = np.random.default_rng(columns)
    C = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, columns))
    P = _row_space_projector(C)
    np.testing.assert_allclose(P, np.linalg.pinv(C) @ C, atol=1e-9)
    np.testing.assert_allclose(P @ P, P, atol=1e-9)


def test_single_support_regularization_leaves_the_net_wrench_unpenalized(icub_plant, standing_q):
    """With the left sole's four contacts off, the internal-force term of the QP's Hessian
    (full formulation: nothing else acts on the forces) penalizes the right sole's forces
    only in the directions that change no floating-base generalized force: on the net
    wrench subspace (the row space of those rows of Jᵀ, from Drake's Jacobians) its
    eigenvalues are the total-force weight alone (≤ 1e-9), on the internal forces the
    regularization weight.

    Broken by: building the projector from every contact's columns, inactive ones included
    (eigenvalues 0.03-0.97 of the weight on the net wrench)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    wbc = WholeBodyController(
        plant=icub_plant, taskset=read_taskset(TASKSETS / "standing.xml"), formulation="full"
    )
    context = wbc.CreateDefaultContext()
    x = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    wbc.GetInputPort("estimated_state").FixValue(context, x)
    left = [n for n in wbc.contacts if n.startswith("LeftSole")]
    assert len(left) == 4
    for name in left:
        wbc.GetInputPort(f"active_{name}").FixValue(context, [0.0])
    wbc.ExecuteInitializationEvents(context)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    ctrl = wbc.controller
    qp, z_slices = ctrl.last_problem(wbc.GetSubsystemContext(ctrl, context)).qp, ctrl.z_slices
    right = [n for n in wbc.contacts if n not in left]
    index = np.concatenate(
        [np.arange(z_slices[force_block(n)].start, z_slices[force_block(n)].stop) for n in right]
    )
    H_ff = qp.H[np.ix_(index, index)]
    # The floating-base rows of Jᵀ of the right sole's corners, from Drake.
    plant_context = icub_plant.CreateDefaultContext()
    icub_plant.SetPositionsAndVelocities(plant_context, x)
    world = icub_plant.world_frame()
    columns = []
    for name in right:
        contact = wbc.contacts[name]
        J = icub_plant.CalcJacobianTranslationalVelocity(
            plant_context,
            JacobianWrtVariable.kV,
            icub_plant.GetFrameByName(contact.frame_name),
            contact.p_FC,
            world,
            world,
        )
        columns.append(J[:, :6].T)
    C = np.hstack(columns)  # (6, 12): net wrench of the right sole's forces on the base
    _, sigma, Vt = np.linalg.svd(C)
    assert np.sum(sigma > 1e-9 * sigma[0]) == 6
    net, internal = Vt[:6].T, Vt[6:].T
    total, weight = 1e-9, 1e-5  # the default Regularization's force_total and force
    on_net = np.linalg.eigvalsh(net.T @ H_ff @ net)
    on_internal = np.linalg.eigvalsh(internal.T @ H_ff @ internal)
    assert np.all(on_net <= total * (1 + 1e-6) + 1e-15), on_net
    np.testing.assert_allclose(on_internal, weight + total, rtol=1e-6)

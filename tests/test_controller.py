"""The weighted controller against physics: equation of motion, friction cones,
torque limits, fallback on failure, references and activation."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from utils import at_rest, make_controller, perturbed_state, started, tick

from ocra_drake.controllers.fallback import ControlMode
from ocra_drake.controllers.qp import QpMatrices
from ocra_drake.controllers.solvers import DrakeProgramBackend
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.server import WholeBodyController
from ocra_drake.terms import DV


def solution(wbc, context):
    forces = wbc.GetOutputPort("contact_forces").Eval(context).reshape(-1, 3)
    names = wbc.controller.contact_names
    return (
        wbc.GetOutputPort("accelerations").Eval(context),
        wbc.GetOutputPort("actuation").Eval(context),
        dict(zip(names, forces, strict=True)),
    )


@pytest.fixture(scope="module", params=["osqp", "clarabel"])
def solved(request, icub_plant, standing_q):
    """A controller ticked at a perturbed, moving state (per solver): (wbc, context,
    status, state)."""
    rng = np.random.default_rng(7)
    wbc = make_controller(icub_plant, solver=request.param)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    state = perturbed_state(icub_plant, standing_q, rng)
    status = tick(wbc, context, state)
    return wbc, context, status, state


# ----- oracles from the plant alone (Drake's own computations, not the library's) ---------------
def plant_context_at(plant, x):
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x)
    return context


def inverse_dynamics(plant, x, dv):
    """M(q) ν̇ + C(q, ν) ν − τ_g(q) + (joint damping) ν: Drake's CalcInverseDynamics with
    its force elements (gravity, joint damping) as the applied forces, N·m or N."""
    from pydrake.multibody.tree import MultibodyForces

    context = plant_context_at(plant, x)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    return plant.CalcInverseDynamics(context, dv, forces)


def contact_jacobians_transposed(plant, x, contacts):
    """Σ_k J_kᵀ f_k as a function of the forces: {name: J_kᵀ (nv, 3)} at the contacts'
    points (their frame and offset, from the task set), world axes, from Drake."""
    from pydrake.multibody.tree import JacobianWrtVariable

    context = plant_context_at(plant, x)
    W = plant.world_frame()
    out = {}
    for name, contact in contacts.items():
        frame = plant.GetFrameByName(contact.frame_name)
        p_FC = np.asarray(contact.config.p_FC, dtype=float)
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, p_FC, W, W
        )
        out[name] = J.T
    return out


def qp_torques(plant, x, dv, forces, contacts):
    """The torques the QP's ν̇ and contact forces stand for, N·m (actuator order):
    Bᵀ (ID(q, ν, ν̇) − Σ J_kᵀ f_k), which the equation of motion makes B τ, before
    any clip; and the floating-base rows of that residual (0 when the equation holds)."""
    generalized = inverse_dynamics(plant, x, dv)
    JT = contact_jacobians_transposed(plant, x, contacts)
    generalized = generalized - sum(JT[name] @ forces[name] for name in contacts)
    B = plant.MakeActuationMatrix()
    unactuated = np.flatnonzero(~B.any(axis=1))
    return B.T @ generalized, generalized[unactuated], B


def test_equation_of_motion_holds_for_the_solution(solved, icub_plant):
    """B τ + Σ J_kᵀ f_k = M ν̇ + C ν − τ_g + D ν, every term from Drake
    (CalcInverseDynamics with the plant's force elements: gravity, joint damping), at a
    moving state, for the torques, accelerations and forces the controller outputs.

    Broken by: the joint damping dropped from the controller's n(q, ν) (the damping
    torques here are above 1e-3 N·m, the tolerance 1e-6)."""
    wbc, context, status, state = solved
    assert status.success and status.mode == ControlMode.QP
    dv, tau, forces = solution(wbc, context)
    tau_qp, floating_rows, _ = qp_torques(icub_plant, state, dv, forces, wbc.contacts)
    np.testing.assert_allclose(tau_qp, tau, rtol=0, atol=1e-6)  # actuated rows
    assert np.abs(floating_rows).max() < 1e-6  # the floating base's rows
    # The check is not vacuous: gravity and the contact forces are large, and the
    # state moves fast enough for the joint damping to count.
    gravity = icub_plant.CalcGravityGeneralizedForces(plant_context_at(icub_plant, state))
    assert np.abs(gravity).max() > 100.0
    damping = np.concatenate(
        [icub_plant.get_joint(j).default_damping_vector() for j in icub_plant.GetJointIndices()]
    )
    assert np.abs(damping * state[icub_plant.num_positions() :]).max() > 1e-3
    total = sum(forces.values())
    assert total[2] > 0.8 * wbc.model.total_mass * 9.81


def contact_normal(plant, x, contact):
    """The ground's push direction at a contact, world axes: −z of the contact frame
    (the segment's pose from Drake, the offset's orientation from the task set; z_C
    points from the robot into the ground)."""
    from pydrake.common.eigen_geometry import Quaternion

    context = plant_context_at(plant, x)
    R_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(context).rotation().matrix()
    w, qx, qy, qz = contact.config.quaternion_FC
    R_FC = Quaternion(w, qx, qy, qz).rotation()
    return -(R_WF @ R_FC)[:, 2]


def exact_cone_figures(f, normal, mu):
    """(f_n, |f_t|, distance to the exact cone's surface) of a force f, N: the distance
    (μ f_n − |f_t|)/√(1 + μ²) is ≥ 0 inside the cone |f_t| ≤ μ f_n."""
    f_n = float(normal @ f)
    f_t = float(np.linalg.norm(f - f_n * normal))
    return f_n, f_t, (mu * f_n - f_t) / np.sqrt(1.0 + mu * mu)


def test_contact_forces_stay_inside_their_friction_cones(solved, icub_plant):
    """Every force pushes and lies in the exact cone |f_t| ≤ μ f_n, at least its margin
    from the cone's surface (the linearized cone is inscribed in the exact one)."""
    wbc, context, _, state = solved
    _, _, forces = solution(wbc, context)
    for name, contact in wbc.contacts.items():
        mu, margin = contact.friction(wbc.GetSubsystemContext(contact, context))
        assert mu == contact.config.mu
        f_n, _, distance = exact_cone_figures(
            forces[name], contact_normal(icub_plant, state, contact), mu
        )
        assert f_n > 0, name
        assert distance >= margin - 1e-6, name


def test_torques_respect_the_limits_when_they_bind(icub_plant, standing_q):
    """Violent wrist motions asked of the posture: the QP's own torques, those its ν̇ and
    contact forces stand for (Drake's inverse dynamics, before the output clip), stay
    within the limits, and reach them on the wrists.

    Broken by: the QP's torque-limit rows removed (the output clip alone would still keep
    the sent torques within the limits)."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    # Ask the posture task for violent wrist motions: 0.5 rad away, kp = 400.
    posture = wbc.tasks["FullPosture"]
    posture_context = wbc.GetMutableSubsystemContext(posture, context)
    posture.set_gains(posture_context, kp=400.0)
    posture.set_weight(posture_context, 1.0)
    wrists = [i for i, n in enumerate(wbc.model.actuated_joint_names) if "wrist" in n]
    held = posture_context.get_mutable_discrete_state(0).get_mutable_value()
    held[wrists] += 0.5
    status = tick(wbc, context, rest)
    assert status.success and status.mode == ControlMode.QP
    dv, tau, forces = solution(wbc, context)
    tau_qp, floating_rows, _ = qp_torques(icub_plant, rest, dv, forces, wbc.contacts)
    assert np.abs(floating_rows).max() < 1e-6
    limit = wbc.model.torque_max
    assert np.all(np.abs(tau_qp) <= limit * (1 + 1e-6) + 1e-6)
    np.testing.assert_allclose(tau, tau_qp, rtol=0, atol=1e-6)  # the clip did nothing
    # The limit binds on the wrists, so the test means something.
    assert np.any(np.abs(tau_qp[wrists]) >= 0.99 * limit[wrists])


def test_failed_qp_falls_back_to_a_safe_command(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).success
    good_tau = wbc.GetOutputPort("actuation").Eval(context).copy()
    # A friction margin larger than the robot's weight makes every cone empty.
    for contact in wbc.contacts.values():
        contact.set_friction(wbc.GetMutableSubsystemContext(contact, context), margin=1e4)
    hold = wbc.controller.fallback.hold_ticks
    for _ in range(hold):
        status = tick(wbc, context, rest)
        assert not status.success and status.mode == ControlMode.HOLD
        assert status.solver_result != "kSolutionFound"
        assert np.all(np.isnan(wbc.GetOutputPort("accelerations").Eval(context)))
        assert np.all(np.isnan(wbc.GetOutputPort("contact_forces").Eval(context)))
        np.testing.assert_array_equal(wbc.GetOutputPort("actuation").Eval(context), good_tau)
    status = tick(wbc, context, rest)
    assert status.mode == ControlMode.BALANCE
    assert status.total_failures == hold + 1
    tau = wbc.GetOutputPort("actuation").Eval(context)
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= wbc.model.torque_max)
    # Oracle, from the plant alone: at rest and at the last good posture the
    # command must hold the robot still on its contacts, B τ + Σ J_kᵀ f_k = −τ_g
    # for some forces, and be the smallest such torques.
    B, tau_g, JT = static_terms(icub_plant, rest, wbc.contacts.values())
    f, *_ = np.linalg.lstsq(JT, -tau_g - B @ tau, rcond=None)
    assert np.abs(B @ tau + JT @ f + tau_g).max() < 1e-6
    assert np.abs(tau_g).max() > 100.0  # gravity is really held
    np.testing.assert_allclose(tau, min_norm_static_torques(B, tau_g, JT), atol=1e-3)
    # It recovers as soon as the QP does.
    for contact in wbc.contacts.values():
        contact.set_friction(wbc.GetMutableSubsystemContext(contact, context), margin=0.05)
    status = tick(wbc, context, rest)
    assert status.success and status.mode == ControlMode.QP and status.consecutive_failures == 0
    assert status.solver_result == "kSolutionFound"
    assert np.all(np.isfinite(wbc.GetOutputPort("accelerations").Eval(context)))
    assert np.all(np.isfinite(wbc.GetOutputPort("contact_forces").Eval(context)))


def static_terms(plant, x, contacts):
    """B, τ_g(q) and the stacked contact-point Jacobians' transposes, from Drake."""
    from pydrake.multibody.tree import JacobianWrtVariable

    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x)
    W = plant.world_frame()
    columns = []
    for contact in contacts:
        frame = plant.GetFrameByName(contact.frame_name)
        for p in contact.term.support_points():
            J = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, p, W, W
            )
            columns.append(J.T)
    tau_g = plant.CalcGravityGeneralizedForces(context)
    return plant.MakeActuationMatrix(), tau_g, np.hstack(columns)


def min_norm_static_torques(B, tau_g, JT, eps=1e-6):
    """min ‖τ‖² + ε‖f‖² s.t. B τ + Jᵀ f = −τ_g, solved by Clarabel (an independent path)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    prog = MathematicalProgram()
    tau = prog.NewContinuousVariables(B.shape[1])
    f = prog.NewContinuousVariables(JT.shape[1])
    prog.AddQuadraticCost(np.eye(B.shape[1]), np.zeros(B.shape[1]), tau, is_convex=True)
    prog.AddQuadraticCost(eps * np.eye(JT.shape[1]), np.zeros(JT.shape[1]), f, is_convex=True)
    prog.AddLinearEqualityConstraint(np.hstack([B, JT]), -tau_g, np.concatenate([tau, f]))
    result = ClarabelSolver().Solve(prog)
    assert result.is_success()
    return result.GetSolution(tau)


def test_nan_state_is_refused_naming_the_port(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    state = at_rest(icub_plant, standing_q)
    context = started(wbc, state)
    state[3] = np.nan
    with pytest.raises(InvalidInputError, match="state input"):
        tick(wbc, context, state)


def test_connected_reference_drives_the_com_task(icub_plant, standing_q):
    plant = icub_plant
    builder = DiagramBuilder()
    wbc = builder.AddSystem(make_controller(plant))
    com = wbc.tasks["ComTask"]
    rest = np.concatenate([standing_q, np.zeros(plant.num_velocities())])
    # Reference 1 cm ahead of the current CoM.
    probe = com.model.plant.CreateDefaultContext()
    plant.SetPositions(probe, standing_q)
    p_WCom = plant.CalcCenterOfMassPositionInWorld(probe)
    reference = np.concatenate([p_WCom + np.array([0.01, 0.0, 0.0]), np.zeros(6)])
    source = builder.AddSystem(ConstantVectorSource(reference))
    builder.Connect(source.get_output_port(), wbc.GetInputPort("reference_ComTask"))
    builder.ExportInput(wbc.GetInputPort("estimated_state"), "estimated_state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("estimated_state").FixValue(context, rest)
    diagram.ExecuteInitializationEvents(context)
    objective = com.objective_output.Eval(diagram.GetSubsystemContext(com, context))
    kp, _ = com.get_gains(diagram.GetSubsystemContext(com, context))
    # At rest the drift is zero, so b = kp * (p_ref - p).
    np.testing.assert_allclose(objective.b, kp * np.array([0.01, 0.0, 0.0]), atol=1e-12)


def test_task_deactivation_removes_its_term(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    task = wbc.tasks["TorsoOrientationTask"]
    task_context = wbc.GetMutableSubsystemContext(task, context)
    weight = task.objective_output.Eval(task_context).weight.copy()
    assert task.objective_output.Eval(task_context).active
    task.set_active(task_context, False)
    # The deactivation fades the weight out over the transition time (0.1 s)...
    assert tick(wbc, context, rest, ticks=50).success
    halfway = task.objective_output.Eval(task_context)
    assert halfway.active and np.all(halfway.weight < weight) and np.all(halfway.weight > 0)
    # ...after which the task no longer counts.
    assert tick(wbc, context, rest, ticks=60).success
    assert not task.objective_output.Eval(task_context).active
    assert np.all(task.objective_output.Eval(task_context).weight == 0)


def test_default_kd_is_critical_damping(icub_plant):
    wbc = make_controller(icub_plant)
    com = wbc.tasks["ComTask"]
    kp, kd = com.get_gains(com.CreateDefaultContext())
    np.testing.assert_allclose(kd, 2 * np.sqrt(kp))
    posture = wbc.tasks["FullPosture"]
    kp, kd = posture.get_gains(posture.CreateDefaultContext())
    np.testing.assert_allclose(kd, 4.5)  # given in the file


def test_qp_accelerations_match_drake_forward_dynamics(icub_plant, standing_q, rng):
    """Without contacts, the torques the controller sends produce, in Drake's own
    forward dynamics (damping included), exactly the ν̇ the QP predicted."""
    from ocra_drake.taskset import parse_taskset_string

    taskset = parse_taskset_string(
        '<task name="posture" type="FullPosture"><params kp="20" weight="1"/></task>'
        '<task name="com" type="CoM"><params kp="30" weight="1"/></task>',
        file="free.xml",
    )
    wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    state = perturbed_state(icub_plant, standing_q, rng, joint_noise=0.05, velocity_noise=0.5)
    assert tick(wbc, context, state).success
    dv, tau, _ = solution(wbc, context)
    plant_context = icub_plant.CreateDefaultContext()
    icub_plant.SetPositionsAndVelocities(plant_context, state)
    icub_plant.get_actuation_input_port().FixValue(plant_context, tau)
    xdot = icub_plant.EvalTimeDerivatives(plant_context).CopyToVector()
    vdot = xdot[icub_plant.num_positions() :]
    np.testing.assert_allclose(dv, vdot, atol=1e-5 * max(1.0, np.abs(vdot).max()))
    assert np.abs(vdot).max() > 0.1  # the robot does accelerate: not a trivial match


def test_zero_reference_quaternion_is_refused_naming_the_port(icub_plant, standing_q):
    builder = DiagramBuilder()
    wbc = builder.AddSystem(make_controller(icub_plant))
    source = builder.AddSystem(ConstantVectorSource(np.zeros(10)))
    builder.Connect(source.get_output_port(), wbc.GetInputPort("reference_TorsoOrientationTask"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    rest = at_rest(icub_plant, standing_q)
    wbc.GetInputPort("estimated_state").FixValue(
        diagram.GetMutableSubsystemContext(wbc, context), rest
    )
    task = wbc.tasks["TorsoOrientationTask"]
    with pytest.raises(InvalidInputError, match=r"TorsoOrientationTask.*'reference'.*zero norm"):
        task.objective_output.Eval(diagram.GetSubsystemContext(task, context))


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_a_drake_backend_bounds_the_declared_variables_and_a_newly_bounded_one(solver):
    # min ½‖x‖² − Σx (optimum x = 1), one inert row, x₀ ≤ 0.5 declared as bounded.
    qp = QpMatrices(
        H=np.eye(3),
        g=-np.ones(3),
        A=np.ones((1, 3)),
        lower=np.array([-np.inf]),
        upper=np.array([10.0]),
        constraint_names=["inert"],
        constraint_rows=[slice(0, 1)],
        var_lower=np.full(3, -np.inf),
        var_upper=np.array([0.5, np.inf, np.inf]),
        bounded_variables=np.array([0]),
    )
    backend = DrakeProgramBackend(solver)
    np.testing.assert_allclose(backend.solve(qp, None).x, [0.5, 1.0, 1.0], atol=1e-6)
    # A bound on a variable nobody declared is still honoured (the program is rebuilt).
    qp.var_upper[2] = 0.25
    solution = backend.solve(qp, np.array([0.5, 1.0, 1.0]))
    np.testing.assert_allclose(solution.x, [0.5, 1.0, 0.25], atol=1e-6)
    qp.var_upper[:] = np.inf
    np.testing.assert_allclose(backend.solve(qp, solution.x).x, [1.0, 1.0, 1.0], atol=1e-6)


def test_assembler_names_a_term_with_nan():
    from ocra_drake.controllers.qp import QpAssembler, VariableLayout
    from ocra_drake.terms import TAU, ConstraintSet, LinearConstraint, Objective, RowBlock

    layout = VariableLayout({DV: 2, TAU: 1})
    assembler = QpAssembler(layout, [(RowBlock("limits", 1, (TAU,)),)])
    good = ConstraintSet(
        "limits", [LinearConstraint("limits", {TAU: np.eye(1)}, -np.ones(1), np.ones(1))]
    )
    ok = Objective("fine", {DV: np.eye(2)}, np.ones(2), np.ones(2))
    problem = assembler.assemble([ok], [good])
    H, g = np.zeros((3, 3)), np.zeros(3)
    problem.weighted_cost(H, g)
    np.testing.assert_allclose(g[:2], -np.ones(2))
    bad = Objective("broken", {DV: np.eye(2)}, np.array([1.0, np.nan]), np.ones(2))
    assembler = QpAssembler(layout, [(RowBlock("limits", 1, (TAU,)),)])
    with pytest.raises(InvalidInputError, match=r"task 'broken'.*'b'"):
        assembler.assemble([ok, bad], [good])


def test_reserved_task_names_are_refused_with_file_and_line(icub_plant):
    from ocra_drake.exceptions import TaskSetError
    from ocra_drake.taskset import parse_taskset_string

    text = '<task name="TorqueLimits" type="CoM">\n<params kp="1"/></task>'
    with pytest.raises(TaskSetError, match=r"res.xml:1: task 'TorqueLimits': .*reserved"):
        parse_taskset_string(text, file="res.xml")


def test_full_posture_joint_list_weights_and_desired(icub_plant, standing_q):
    from ocra_drake.taskset import parse_taskset_string

    taskset = parse_taskset_string(
        '<task name="posture" type="FullPosture"><params kp="4" weight="0.5"/>'
        '<joints><joint name="l_knee"/><joint name="torso_pitch" des="0.2"/></joints>'
        "<weights>2 3</weights></task>",
        file="fp.xml",
    )
    wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
    posture = wbc.tasks["posture"]
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    objective = posture.objective_output.Eval(wbc.GetSubsystemContext(posture, context))
    names = list(wbc.model.actuated_joint_names)
    knee, torso = names.index("l_knee"), names.index("torso_pitch")
    assert objective.weight[knee] == 2.0 and objective.weight[torso] == 3.0
    others = np.delete(objective.weight, [knee, torso])
    assert np.all(others == 0.5)
    # At rest, b = kp (q_des - q): only torso_pitch has a desired away from the start.
    q_torso = standing_q[icub_plant.GetJointByName("torso_pitch").position_start()]
    assert objective.b[torso] == pytest.approx(4 * (0.2 - q_torso))
    assert np.allclose(np.delete(objective.b, torso), 0.0)


@pytest.mark.parametrize(
    ("axis", "where"), [(1, "sideways: a facet's middle"), (0, "forward: a pyramid's corner")]
)
def test_contact_forces_stay_in_a_binding_friction_cone(icub_plant, standing_q, axis, where):
    """With μ = 0.05 and the CoM target 5 cm away, the cones bind: every force lies in
    the exact cone |f_t| ≤ μ f_n with its margin, and some force reaches the linearized
    cone's boundary (at least the inscribed radius μ cos(π/N) f_n). Sideways the forces
    bind on a facet's middle, forward on a corner of the six-facet pyramid (the sole
    contact frames' x_C is the sole's y). The normal is the ground's, from Drake's
    sole pose; the total lateral force is at most μ times the weight.

    Broken by: a cone of 2μ (both directions), a circumscribed pyramid (forward: its
    corners lie outside the exact cone)."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    for contact in wbc.contacts.values():
        contact.set_friction(wbc.GetMutableSubsystemContext(contact, context), mu=0.05)
    com = wbc.tasks["ComTask"]
    com_context = wbc.GetMutableSubsystemContext(com, context)
    com_context.get_mutable_discrete_state(0).get_mutable_value()[axis] += 0.05
    assert tick(wbc, context, rest).success
    _, _, forces = solution(wbc, context)
    inside_inscribed = []
    mu_inscribed = 0.05 * np.cos(np.pi / 6)  # the six facets' inscribed cone
    for name, contact in wbc.contacts.items():
        mu, margin = contact.friction(wbc.GetSubsystemContext(contact, context))
        assert mu == 0.05
        f_n, f_t, distance = exact_cone_figures(
            forces[name], contact_normal(icub_plant, rest, contact), mu
        )
        assert f_n > 0, name
        assert distance >= margin - 1e-5, (name, where)
        # How far inside the inscribed cone, beyond the margin, N (≤ 0: on the boundary).
        inside_inscribed.append((mu_inscribed * f_n - f_t) / np.sqrt(1 + mu_inscribed**2) - margin)
    assert min(inside_inscribed) <= 1e-4, where  # the cone really binds
    tangential = sum(forces.values())[:2]
    assert np.linalg.norm(tangential) <= 0.05 * wbc.model.total_mass * 9.81 * 1.001 + 1e-6


def test_deactivated_task_stops_shaping_the_solution(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    torso = wbc.tasks["TorsoOrientationTask"]
    torso_context = wbc.GetMutableSubsystemContext(torso, context)
    torso.set_weight(torso_context, 1.0)
    # Ask for a 0.1 rad yaw of the torso: a reference it can partly follow.
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    held = torso_context.get_mutable_discrete_state(0).get_mutable_value()
    R = RotationMatrix.MakeZRotation(0.1) @ RotationMatrix(Quaternion(held[:4]))
    held[:4] = R.ToQuaternion().wxyz()

    def residual():
        assert tick(wbc, context, rest).success
        objective = torso.objective_output.Eval(torso_context)
        dv = wbc.GetOutputPort("accelerations").Eval(context)
        return np.linalg.norm(objective.A[DV] @ dv - objective.b)

    active = residual()
    torso.set_active(torso_context, False)
    tick(wbc, context, rest, ticks=120)  # past the transition time
    inactive = residual()
    assert inactive > 2 * active + 1e-3


def test_deactivated_contacts_carry_no_force(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    left = [c for c in wbc.contacts.values() if c.frame_name == "l_sole"]
    for contact in left:
        contact.set_active(wbc.GetMutableSubsystemContext(contact, context), False)
    assert tick(wbc, context, rest, ticks=110).success  # past the 0.1 s transition
    dv, tau, forces = solution(wbc, context)
    for contact in left:
        np.testing.assert_allclose(forces[contact.get_name()], 0.0, atol=1e-6)
    right_total = sum(f for n, f in forces.items() if "Right" in n)
    assert right_total[2] > 0.5 * wbc.model.total_mass * 9.81
    tau_qp, floating_rows, _ = qp_torques(icub_plant, rest, dv, forces, wbc.contacts)
    # On one foot with the CoM between the feet the robot must tip: OSQP's
    # polish does not always succeed there, so its accuracy is eps-level.
    assert np.abs(floating_rows).max() < 1e-4
    np.testing.assert_allclose(tau_qp, tau, rtol=0, atol=1e-4)


def test_orientation_pd_pulls_toward_the_desired_rotation(icub_plant, standing_q):
    from pydrake.math import RotationMatrix

    from ocra_drake.model import RobotModel, RobotModelSystem
    from ocra_drake.tasks import OrientationTask

    model = RobotModel(icub_plant)
    probe = icub_plant.CreateDefaultContext()
    icub_plant.SetPositions(probe, standing_q)
    R_FB = RotationMatrix.MakeXRotation(0.3)
    R_WF = icub_plant.GetFrameByName("torso").CalcRotationMatrixInWorld(probe)
    desired = (RotationMatrix.MakeZRotation(0.1) @ R_WF @ R_FB).ToQuaternion().wxyz()
    task = OrientationTask(
        model=model,
        name="torso",
        frame="torso",
        quaternion_FB=R_FB.ToQuaternion().wxyz(),
        kp=9.0,
        desired=desired,
    )
    builder = DiagramBuilder()
    model_system = builder.AddSystem(
        RobotModelSystem(model=model, requirements=task.term.requirements)
    )
    builder.AddSystem(task)
    builder.Connect(model_system.robot_state_output, task.robot_state_input)
    builder.ExportInput(model_system.state_input, "estimated_state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    rest = at_rest(icub_plant, standing_q)
    diagram.GetInputPort("estimated_state").FixValue(context, rest)
    diagram.ExecuteInitializationEvents(context)
    task_context = diagram.GetSubsystemContext(task, context)
    objective = task.objective_output.Eval(task_context)
    # At rest: b = kp · log(R_WD R_WBᵀ) = kp · 0.1 · z_W.
    np.testing.assert_allclose(objective.b, [0.0, 0.0, 0.9], atol=1e-9)


def test_fixed_base_robot_controller_matches_forward_dynamics(rng):
    """iCub with its root welded to the world (OCRA's fixed-base case): the CoM
    terms take Drake's general path, and the QP's ν̇ is what Drake's forward
    dynamics gives for the torques sent."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JacobianWrtVariable

    from ocra_drake.model import Requirements, RobotModel, calc_robot_state
    from ocra_drake.robots.icub import add_icub
    from ocra_drake.taskset import parse_taskset_string

    plant = MultibodyPlant(0.0)
    add_icub(plant)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("root_link"), RigidTransform([0, 0, 0.6])
    )
    plant.Finalize()
    assert plant.num_velocities() == plant.num_actuated_dofs() == 32
    model = RobotModel(plant)
    assert not model.is_floating

    q = rng.uniform(-0.3, 0.3, size=32)
    v = rng.normal(scale=0.5, size=32)
    state = calc_robot_state(model, Requirements(com=True), np.concatenate([q, v]))
    J, Jdot_v = state.com.J, state.com.Jdot_v
    W, kv = plant.world_frame(), JacobianWrtVariable.kV
    drake_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(drake_context, np.concatenate([q, v]))
    np.testing.assert_allclose(
        J, plant.CalcJacobianCenterOfMassTranslationalVelocity(drake_context, kv, W, W)
    )
    np.testing.assert_allclose(
        Jdot_v, plant.CalcBiasCenterOfMassTranslationalAcceleration(drake_context, kv, W, W)
    )

    taskset = parse_taskset_string(
        '<task name="posture" type="FullPosture"><params kp="5" weight="0.01"/></task>'
        '<task name="hand" type="Cartesian"><segment>l_hand</segment>'
        '<params kp="40" weight="1"/><desired relative="true" x="0.05"/></task>'
        '<task name="com" type="CoM"><params kp="10" weight="0.1"/></task>',
        file="fixed.xml",
    )
    wbc = WholeBodyController(plant=plant, taskset=taskset)
    context = started(wbc, np.concatenate([q, np.zeros(32)]))
    state_x = np.concatenate([q, v])
    assert tick(wbc, context, state_x).success
    dv, tau, forces = solution(wbc, context)
    assert forces == {}
    plant_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant_context, state_x)
    plant.get_actuation_input_port().FixValue(plant_context, tau)
    vdot = plant.EvalTimeDerivatives(plant_context).CopyToVector()[32:]
    np.testing.assert_allclose(dv, vdot, atol=1e-5 * max(1.0, np.abs(vdot).max()))
    assert np.abs(vdot).max() > 0.1


def test_bad_solver_options_are_refused_when_the_controller_is_built(icub_plant):
    with pytest.raises(InvalidInputError, match="eps_abss"):
        make_controller(icub_plant, solver_options={"eps_abss": 1e-3})


def test_outputs_read_nan_before_the_first_tick(icub_plant, standing_q):
    wbc = make_controller(icub_plant)
    context = started(wbc, at_rest(icub_plant, standing_q))
    assert np.all(np.isnan(wbc.GetOutputPort("accelerations").Eval(context)))
    assert np.all(wbc.GetOutputPort("actuation").Eval(context) == 0.0)

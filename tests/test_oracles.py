"""The controller against oracles that do not share its code.

Each test checks a promise of the controller with something computed
independently: Drake's own dynamics and kinematics on a fresh plant Context
(mass matrix, bias and gravity terms, forward dynamics, contact-point Jacobians
and bias accelerations, the CoM), a second solver on a problem written here,
physics in a Drake simulation, or plain arithmetic on the configured limits.
Each was seen to fail with the code it covers broken (the break is named in
the test's docstring).

- torque limits: the output clip in every mode (QP, HOLD, BALANCE), and the
  QP's own torque rows, seen through the equation of motion of its solution;
- the equation of motion of a QP solution, with Drake's M, h and its forward
  dynamics under the QP's torques and contact forces;
- the BALANCE fallback: torques that unilateral forces inside the friction
  cones can hold at rest, dissipative, and in simulation a solver outage
  that iCub survives standing (and one that starts moving, which it damps);
- a contact switched off and on at run time through its ``active_<contact>``
  port or its parameter;
- the no-motion rows of the active contacts, with Drake's point kinematics;
- control periods of 2 and 4 ms, in simulation and in the gains check;
- two controllers in one Diagram;
- NaN and inf on the state and reference inputs.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import SolutionResult
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from utils import TASKSETS, at_rest, disable_qp, make_controller, moving, outputs, started, tick

from ocra_drake.controllers.fallback import ControlMode, FallbackPolicy
from ocra_drake.controllers.qp import QpMatrices
from ocra_drake.controllers.solvers import QpSolution, make_backend
from ocra_drake.controllers.strategies import weighted
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import read_taskset
from ocra_drake.terms import TAU

STANDING = TASKSETS / "standing.xml"
#: The torque-limit scale of the limit tests: half the effort limits.
SCALE = 0.5
G = 9.81
KV = JacobianWrtVariable.kV


# ----- helpers ---------------------------------------------------------------------------------
def scaled_limits(plant, scale=SCALE):
    """The plant's own effort limits, times the scale."""
    return scale * plant.GetEffortLowerLimits(), scale * plant.GetEffortUpperLimits()


def demand_violent_wrists(wbc, context):
    """Asks the posture task for wrists 0.5 rad away at kp = 400: more torque than they have."""
    posture = wbc.tasks["FullPosture"]
    posture_context = wbc.GetMutableSubsystemContext(posture, context)
    posture.set_gains(posture_context, kp=400.0)
    posture.set_weight(posture_context, 1.0)
    wrists = [i for i, n in enumerate(wbc.model.actuated_joint_names) if "wrist" in n]
    held = posture.held_reference(posture_context).copy()
    held[wrists] += 0.5
    posture.set_held_reference(posture_context, held)
    return wrists


class Drake:
    """Drake's own quantities at a plant state, from a fresh Context of the plant."""

    def __init__(self, plant, x):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(self.context, x)
        self.v = x[plant.num_positions() :]

    def point(self, frame_name, p_FC):
        """(J, J̇ν, v, ω) of a point fixed in a frame: Jacobian, bias acceleration,
        velocity and its body's angular velocity, world axes."""
        plant, W = self.plant, self.plant.world_frame()
        frame = plant.GetFrameByName(frame_name)
        p = np.asarray(p_FC, dtype=float)
        J = plant.CalcJacobianTranslationalVelocity(self.context, KV, frame, p, W, W)
        bias = plant.CalcBiasTranslationalAcceleration(self.context, KV, frame, p, W, W)[:, 0]
        w = plant.EvalBodySpatialVelocityInWorld(self.context, frame.body()).rotational()
        return J, bias, J @ self.v, w

    def contact_jacobians(self, wbc):
        """Contact name → J of its point, in the controller's contact order."""
        return {
            name: self.point(wbc.contacts[name].frame_name, wbc.contacts[name].p_FC)[0]
            for name in wbc.controller.contact_names
        }

    def damping(self):
        plant = self.plant
        d = np.zeros(plant.num_velocities())
        for i in plant.GetJointIndices():
            joint = plant.get_joint(i)
            start, n = joint.velocity_start(), joint.num_velocities()
            d[start : start + n] = joint.default_damping_vector()
        return d

    def eom_generalized_force(self, dv, forces_by_name, wbc):
        """M ν̇ + C(q,ν)ν − τ_g + D ν − Σ Jᵀ f: what B τ must equal."""
        plant, context = self.plant, self.context
        rhs = (
            plant.CalcMassMatrix(context) @ dv
            + plant.CalcBiasTerm(context)
            - plant.CalcGravityGeneralizedForces(context)
            + self.damping() * self.v
        )
        for name, J in self.contact_jacobians(wbc).items():
            rhs = rhs - J.T @ forces_by_name[name]
        return rhs

    def forward_dynamics(self, tau, forces_by_name, wbc):
        """ν̇ of the plant under τ and the contact forces applied at the contact points."""
        plant, context = self.plant, self.context
        applied = []
        for name, f in forces_by_name.items():
            contact = wbc.contacts[name]
            frame = plant.GetFrameByName(contact.frame_name)
            body = frame.body()
            force = ExternallyAppliedSpatialForce()
            force.body_index = body.index()
            force.p_BoBq_B = frame.GetFixedPoseInBodyFrame() @ contact.p_FC
            force.F_Bq_W = SpatialForce(np.zeros(3), f)
            applied.append(force)
        plant.get_actuation_input_port().FixValue(context, tau)
        plant.get_applied_spatial_force_input_port().FixValue(context, applied)
        xdot = plant.EvalTimeDerivatives(context).CopyToVector()
        return xdot[plant.num_positions() :]

    def com_acceleration(self, dv):
        plant, W = self.plant, self.plant.world_frame()
        J = plant.CalcJacobianCenterOfMassTranslationalVelocity(self.context, KV, W, W)
        bias = plant.CalcBiasCenterOfMassTranslationalAcceleration(self.context, KV, W, W)
        return J @ dv + bias


def torques_from_eom(plant, x, dv, forces, wbc):
    """The torques that the QP's ν̇ and forces imply, by Drake's equation of motion
    (least squares over B; returns them and the unactuated rows' residual)."""
    drake = Drake(plant, x)
    generalized = drake.eom_generalized_force(dv, forces, wbc)
    B = plant.MakeActuationMatrix()
    tau, *_ = np.linalg.lstsq(B, generalized, rcond=None)
    return tau, generalized - B @ tau


@pytest.fixture()
def overshooting_solver(monkeypatch):
    """Makes every controller built afterwards get a solver that reports its solution
    with the torques replaced by ``lie`` (far beyond the limits): the output clip is
    then the only thing between the QP and the actuators."""
    real = weighted.make_backend  # the weighted strategy's backend factory
    state = {}

    class Overshooting:
        def __init__(self, inner):
            self.inner = inner

        def solve(self, qp, guess, active=None):
            solution = self.inner.solve(qp, guess, active)
            if not solution.success:
                return solution
            z = solution.x.copy()
            z[state["tau"]] = state["lie"]
            return dataclasses.replace(solution, x=z)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    monkeypatch.setattr(weighted, "make_backend", lambda *a, **k: Overshooting(real(*a, **k)))

    def arm(wbc, lie):
        assert wbc.controller.formulation == "full"  # z = x: τ at layout[TAU]
        state["tau"] = wbc.controller.layout[TAU]
        state["lie"] = lie

    return arm


def alternating_lie(plant):
    """τ three times past the limits, upward on even joints and downward on odd ones."""
    upper = plant.GetEffortUpperLimits()
    sign = np.where(np.arange(upper.size) % 2 == 0, 1.0, -1.0)
    return 3.0 * sign * upper, sign


# ----- 1. torques within the scaled limits in every mode ---------------------------------------
def test_qp_mode_clips_a_solution_past_the_limits_to_the_scaled_limits(
    icub_plant, standing_q, overshooting_solver
):
    """Broken by: no np.clip in the QP branch of QpController._tick; or the clip at
    the unscaled limits (torque_lower/upper without torque_limit_scale)."""
    wbc = make_controller(icub_plant, torque_limit_scale=SCALE, formulation="full")
    lie, sign = alternating_lie(icub_plant)
    overshooting_solver(wbc, lie)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    status = tick(wbc, context, rest)
    assert status.success and status.mode == ControlMode.QP
    lower, upper = scaled_limits(icub_plant)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    # Exactly at the scaled limit on the side of the lie: clipped, and at that scale.
    np.testing.assert_array_equal(tau, np.where(sign > 0, upper, lower))


def test_hold_mode_holds_torques_within_the_scaled_limits(
    icub_plant, standing_q, overshooting_solver
):
    """Broken by: HOLD sending the last QP solution's τ (x before the clip) rather than
    the last good (clipped) torques."""
    wbc = make_controller(icub_plant, torque_limit_scale=SCALE, formulation="full")
    lie, sign = alternating_lie(icub_plant)
    overshooting_solver(wbc, lie)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).mode == ControlMode.QP
    sent = wbc.GetOutputPort("actuation").Eval(context).copy()
    disable_qp(wbc, context)
    lower, upper = scaled_limits(icub_plant)
    for _ in range(wbc.controller.fallback.hold_ticks):
        status = tick(wbc, context)
        assert status.mode == ControlMode.HOLD and not status.success
        tau = wbc.GetOutputPort("actuation").Eval(context)
        assert np.all(lower <= tau) and np.all(tau <= upper)
        np.testing.assert_array_equal(tau, sent)
    np.testing.assert_array_equal(sent, np.where(sign > 0, upper, lower))


def test_balance_mode_clips_its_pd_to_the_scaled_limits(icub_plant, standing_q):
    """Broken by: no np.clip in the BALANCE branch; or its clip at the unscaled limits."""
    wbc = make_controller(
        icub_plant,
        torque_limit_scale=SCALE,
        fallback=FallbackPolicy(hold_ticks=0, stiffness=10.0),
    )
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).mode == ControlMode.QP  # the last good posture: here
    # Every joint 0.4 rad away from it: the PD alone asks 10 × 0.4 = 4 times each
    # (scaled) limit (a posture past some joint limits: only the torques matter here).
    x = rest.copy()
    sign = np.where(np.arange(wbc.model.na) % 2 == 0, 1.0, -1.0)
    x[wbc.model.actuated_position_indices] += 0.4 * sign
    disable_qp(wbc, context)
    status = tick(wbc, context, x)
    assert status.mode == ControlMode.BALANCE
    lower, upper = scaled_limits(icub_plant)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    assert np.all(lower <= tau) and np.all(tau <= upper)
    # The PD pulls back toward the posture, saturated on most joints.
    at_limit = np.where(sign > 0, tau == lower, tau == upper)
    assert at_limit.sum() >= 0.75 * wbc.model.na


# ----- 2. the QP's own torque rows -------------------------------------------------------------
@pytest.mark.parametrize(
    ("solver", "formulation"),
    # (OSQP on the full formulation hits its iteration limit with the wrists saturated at
    # half their torque: a known weakness of OSQP there, see test_joint_limits.py.)
    [("osqp", "acc-force"), ("osqp", "reduced"), ("clarabel", "full"), ("daqp", "full")],
)
def test_the_qp_solution_respects_the_scaled_torque_limits(
    icub_plant, standing_q, solver, formulation
):
    """The torques the QP's ν̇ and contact forces imply, by Drake's equation of motion,
    are within the scaled limits (the output clip cannot help here).

    Broken by: TorqueLimitsTerm's bounds set to ±inf (the rows removed)."""
    wbc = make_controller(
        icub_plant, torque_limit_scale=SCALE, solver=solver, formulation=formulation
    )
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    wrists = demand_violent_wrists(wbc, context)
    assert tick(wbc, context, rest).success
    dv, tau_sent, forces = outputs(wbc, context)
    tau, unactuated = torques_from_eom(icub_plant, rest, dv, forces, wbc)
    lower, upper = scaled_limits(icub_plant)
    tolerance = 1e-4 * upper
    assert np.all(tau <= upper + tolerance) and np.all(tau >= lower - tolerance)
    # The rows bind on the wrists, so the check means something.
    assert np.all(np.maximum(tau[wrists] / upper[wrists], tau[wrists] / lower[wrists]) > 0.99)
    # And the solution is consistent: its torques are the ones sent.
    assert np.abs(unactuated).max() < 1e-4
    np.testing.assert_allclose(tau, tau_sent, atol=1e-4 * upper.max())


# ----- the equation of motion of a QP solution, with Drake's M and h ---------------------------
def test_the_qp_solution_obeys_drakes_equation_of_motion(icub_plant, standing_q):
    """M ν̇ + C ν − τ_g + D ν = B τ + Σ Jᵀ f with Drake's terms on a fresh Context, and
    Drake's forward dynamics under the torques sent and the QP's contact forces (applied
    at the contact points) gives the QP's ν̇.

    Broken by: the joint damping left out of the model's n; or the forces' Jacobian
    transposed with the wrong sign in the equation-of-motion rows."""
    wbc = make_controller(icub_plant)
    context = started(wbc, at_rest(icub_plant, standing_q))
    x = moving(icub_plant, standing_q, velocity_noise=0.5)
    status = tick(wbc, context, x)
    assert status.success and status.mode == ControlMode.QP
    dv, tau, forces = outputs(wbc, context)
    drake = Drake(icub_plant, x)
    B = icub_plant.MakeActuationMatrix()
    residual = drake.eom_generalized_force(dv, forces, wbc) - B @ tau
    assert np.abs(residual).max() < 1e-6
    vdot = drake.forward_dynamics(tau, forces, wbc)
    np.testing.assert_allclose(dv, vdot, atol=1e-6 * max(1.0, np.abs(vdot).max()))
    # Not vacuous: the feet carry the robot, and the joints' damping matters at this speed.
    assert sum(forces.values())[2] > 0.8 * wbc.model.total_mass * G
    assert np.abs(drake.damping() * drake.v).max() > 0.1


# ----- 3. the BALANCE fallback -----------------------------------------------------------------
def cone_feasible_forces(drake, wbc, context, tau):
    """Forces f inside the exact friction cones (unilateral) that bring B τ + Σ Jᵀ f
    closest to −τ_g, found by Clarabel: (f by contact, residual)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    plant = drake.plant
    B = plant.MakeActuationMatrix()
    tau_g = plant.CalcGravityGeneralizedForces(drake.context)
    jacobians = drake.contact_jacobians(wbc)
    prog = MathematicalProgram()
    f = {name: prog.NewContinuousVariables(3, name) for name in jacobians}
    JT = np.hstack([J.T for J in jacobians.values()])
    all_f = np.concatenate(list(f.values()))
    # min ‖JT f − (−τ_g − B τ)‖²
    target = -tau_g - B @ tau
    prog.AddQuadraticCost(2 * JT.T @ JT, -2 * JT.T @ target, all_f, is_convex=True)
    for name, variables in f.items():
        contact = wbc.contacts[name]
        R_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(drake.context)
        R_WC = R_WF.rotation().matrix() @ contact.R_FC
        normal, t1, t2 = -R_WC[:, 2], R_WC[:, 0], R_WC[:, 1]
        mu = contact.friction(wbc.GetSubsystemContext(contact, context))[0]
        prog.AddLorentzConeConstraint(np.vstack([mu * normal, t1, t2]), np.zeros(3), variables)
    result = ClarabelSolver().Solve(prog)
    assert result.is_success()
    values = {name: result.GetSolution(v) for name, v in f.items()}
    residual = B @ tau + JT @ np.concatenate(list(values.values())) + tau_g
    return values, residual


def test_balance_torques_are_held_by_forces_inside_the_friction_cones(icub_plant, standing_q):
    """At rest on the last good posture, the BALANCE torques plus some unilateral forces
    inside the friction cones balance gravity (Drake's τ_g and contact Jacobians), the
    feet carrying the whole weight.

    Broken by: gravity's sign flipped in the fallback (static_balance_torques of −τ_g)."""
    wbc = make_controller(icub_plant, fallback=FallbackPolicy(hold_ticks=0))
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).success
    disable_qp(wbc, context)
    assert tick(wbc, context, rest).mode == ControlMode.BALANCE
    tau = wbc.GetOutputPort("actuation").Eval(context).copy()
    drake = Drake(icub_plant, rest)
    forces, residual = cone_feasible_forces(drake, wbc, context, tau)
    tau_g = icub_plant.CalcGravityGeneralizedForces(drake.context)
    assert np.abs(residual).max() < 1e-6 * np.abs(tau_g).max()
    total = sum(forces.values())
    assert total[2] == pytest.approx(wbc.model.total_mass * G, rel=1e-6)
    assert np.abs(tau).max() > 1.0  # it does hold the joints against gravity


def test_balance_torques_dissipate_the_joints_motion(icub_plant, standing_q):
    """Moving on the last good posture, the BALANCE torques differ from those at rest by
    a force that takes energy out of the joints' motion (negative power).

    Broken by: the fallback's damping removed."""
    wbc = make_controller(icub_plant, fallback=FallbackPolicy(hold_ticks=0))
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).success
    disable_qp(wbc, context)
    assert tick(wbc, context, rest).mode == ControlMode.BALANCE
    still = wbc.GetOutputPort("actuation").Eval(context).copy()
    x = rest.copy()
    nq = icub_plant.num_positions()
    x[nq + 6 :] = np.random.default_rng(2).normal(scale=0.3, size=wbc.model.na)
    assert tick(wbc, context, x).mode == ControlMode.BALANCE
    tau = wbc.GetOutputPort("actuation").Eval(context)
    v_joints = x[nq + wbc.model.actuated_velocity_indices]
    power = (tau - still) @ v_joints
    # At least 1 % of the limits per rad/s of damping on each joint (it is 10 %).
    limits = icub_plant.GetEffortUpperLimits()
    assert power < -0.01 * np.sum(limits * v_joints**2)


def simulate_outage(initial_joint_velocity=0.0, outage=(0.0, 0.4), duration=0.2, seed=0):
    """iCub standing under a solver outage (the QP disabled: BALANCE throughout when it
    starts at 0), from rest or with random joint velocities. Returns the samples
    (t, base position, max |joint velocity|) after each 10 ms."""
    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import SimScenario, build_simulation

    scenario = SimScenario(solver_outage=list(outage))
    diagram, plant, wbc, instance = build_simulation(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    v = np.zeros(plant.num_velocities(instance))
    v[6:] = np.random.default_rng(seed).normal(scale=initial_joint_velocity, size=v.size - 6)
    plant.SetVelocities(plant_context, instance, v)
    simulator.Initialize()
    samples = []
    for t in np.arange(0.01, duration + 1e-9, 0.01):
        simulator.AdvanceTo(t)
        base = plant.GetPositions(plant_context, instance)[4:7].copy()
        speed = np.abs(plant.GetVelocities(plant_context, instance)[6:]).max()
        samples.append((t, base, speed))
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(root))
    return samples, status


def test_a_moving_robot_under_the_fallback_slows_down_and_stays_up():
    """With the QP off from the start and every joint moving at ~0.5 rad/s, the BALANCE
    fallback (gravity held, damped PD) slows the joints down (0.09 rad/s left at 0.2 s,
    measured) and the base stays up.

    Broken by: the fallback's damping removed (the plant's own joint damping alone leaves
    0.29 rad/s); gravity's sign flipped (3.9 rad/s, and the base sinks 4 cm)."""
    samples, status = simulate_outage(initial_joint_velocity=0.5, duration=0.2)
    assert status.mode == ControlMode.BALANCE and status.total_failures == status.ticks
    start_speed = samples[0][2]
    _, base, speed = samples[-1]
    assert start_speed > 0.25
    assert speed < 0.15
    assert abs(base[2] - samples[0][1][2]) < 2e-3


def test_a_400_ms_solver_outage_keeps_icub_standing():
    """A 400 ms outage from t = 0.2 s (HOLD then BALANCE), at rest: the CoM moves less
    than 1 mm, the base does not sink, and the QP takes over again.

    Broken by: gravity's sign flipped in the fallback (the CoM moves 28 cm)."""
    from ocra_drake.sim import SimScenario, run_simulation

    report = run_simulation(
        SimScenario(duration=0.7, solver_outage=[0.2, 0.4], settle_time=0.65),
        progress=False,
    )
    assert report.completed and not report.fell, report.fall_reason or report.error
    assert report.outage_ticks == 400 and report.qp_failures_unplanned == 0
    assert report.fallback_ticks >= 400
    assert report.tasks["ComTask"]["max_error"] < 1e-3
    assert report.base_height_start_m - report.base_height_min_m < 2e-3
    assert report.max_torque_ratio <= 1.0 + 1e-9 and report.nan_ticks == 0
    assert report.ok, report.problems


def test_a_solver_outage_disables_exactly_its_ticks():
    """0.2 + 0.4 = 0.6000000000000001: without a tolerance the tick at 0.6 s was
    disabled too (401 ticks), and booked as an unplanned failure."""
    from ocra_drake.sim.disturbances import QpOutage

    outage = QpOutage(start=0.2, duration=0.4)
    context = outage.CreateDefaultContext()
    disabled = 0
    for k in range(1000):
        context.SetTime(k * 1e-3)
        disabled += outage.qp_enabled_output.Eval(context)[0] < 0.5
    assert disabled == 400


# ----- 4. a contact switched off and on at run time --------------------------------------------
def normal_force(plant, drake, wbc, name, f):
    """The component of a contact force along the ground's push (−z of the contact frame)."""
    contact = wbc.contacts[name]
    X_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(drake.context)
    return float(-(X_WF.rotation().matrix() @ contact.R_FC)[:, 2] @ f)


def check_newton(plant, drake, wbc, dv, forces):
    """Σ f + m g = m a_CoM, with Drake's CoM acceleration for the QP's ν̇."""
    mass = plant.CalcTotalMass(drake.context)
    gravity = plant.gravity_field().gravity_vector()
    expected = mass * (drake.com_acceleration(dv) - gravity)
    np.testing.assert_allclose(sum(forces.values()), expected, atol=1e-4 * mass * G)


def test_a_contact_switched_off_and_on_through_its_port(icub_plant, standing_q):
    """``active_<contact>`` at 0 after the first tick: the corner's force fades out over
    the transition time (never above the ramp's cap) to 0 while the other corners carry
    the robot (Newton with Drake's CoM); at 1 again it carries its share again.

    Broken by: the contacts' ``active`` ports not exported by the server (no port); an
    inactive point contact's force left free (its inactive_force bounds ±inf)."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    drake = Drake(icub_plant, rest)
    context = started(wbc, rest)
    name = "LeftSole_Toe_Outer"
    port = wbc.GetInputPort(f"active_{name}")
    port.FixValue(context, [1.0])
    assert tick(wbc, context, rest).success
    share = normal_force(icub_plant, drake, wbc, name, outputs(wbc, context)[2][name])
    assert share > 20.0  # a corner carries about an eighth of 324 N
    port.FixValue(context, [0.0])
    transition = wbc.contacts[name].transition_time
    weight = wbc.model.total_mass * G
    loads = []
    for k in range(1, round(1.2 * transition / 1e-3) + 1):
        assert tick(wbc, context).success
        dv, _, forces = outputs(wbc, context)
        loads.append(normal_force(icub_plant, drake, wbc, name, forces[name]))
        # The cap of the ramp: a smooth step from the whole weight down to 0.
        s = min(1.0, (k - 1) * 1e-3 / transition)
        assert loads[-1] <= (1 - (3 * s**2 - 2 * s**3)) * weight + 1e-6
        check_newton(icub_plant, drake, wbc, dv, forces)
    np.testing.assert_allclose(forces[name], 0.0, atol=1e-6)
    # It faded out (the cap starts at the whole weight, so late), it did not jump.
    assert sum(1.0 < load < 0.9 * share for load in loads) >= 3
    others = sum(normal_force(icub_plant, drake, wbc, n, f) for n, f in forces.items())
    assert others == pytest.approx(weight, rel=0.02)
    port.FixValue(context, [1.0])
    assert tick(wbc, context, ticks=round(1.2 * transition / 1e-3)).success
    dv, _, forces = outputs(wbc, context)
    assert normal_force(icub_plant, drake, wbc, name, forces[name]) > 0.5 * share
    check_newton(icub_plant, drake, wbc, dv, forces)


def test_a_contact_switched_off_and_on_through_its_parameter(icub_plant, standing_q):
    """The same through ``set_parameter(..., "active", ...)``, and a connected port wins
    over the parameter.

    Broken by: an inactive point contact's force left free."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    drake = Drake(icub_plant, rest)
    context = started(wbc, rest)
    name = "RightSole_Heel_Inner"
    assert tick(wbc, context, rest).success
    share = normal_force(icub_plant, drake, wbc, name, outputs(wbc, context)[2][name])
    wbc.set_parameter(context, name, "active", 0.0)
    assert tick(wbc, context, ticks=120).success
    dv, _, forces = outputs(wbc, context)
    np.testing.assert_allclose(forces[name], 0.0, atol=1e-6)
    check_newton(icub_plant, drake, wbc, dv, forces)
    wbc.set_parameter(context, name, "active", 1.0)
    assert tick(wbc, context, ticks=120).success
    assert normal_force(icub_plant, drake, wbc, name, outputs(wbc, context)[2][name]) > 0.5 * share
    # A connected port wins: the parameter at 0 does not switch the contact off.
    wbc.GetInputPort(f"active_{name}").FixValue(context, [1.0])
    wbc.set_parameter(context, name, "active", 0.0)
    assert tick(wbc, context, ticks=120).success
    assert normal_force(icub_plant, drake, wbc, name, outputs(wbc, context)[2][name]) > 0.5 * share


# ----- 5. the contacts' no-motion rows ---------------------------------------------------------
@pytest.mark.parametrize("speed", [0.0, 0.5])
def test_active_contact_points_do_not_accelerate_in_the_solution(icub_plant, standing_q, speed):
    """For the QP's ν̇, each active contact point's acceleration from Drake, J ν̇ + J̇ ν
    (CalcJacobianTranslationalVelocity, CalcBiasTranslationalAcceleration), is that of
    a body at rest in space: 0 at rest, and ω × v_C on a moving foot (the body's
    spatial acceleration is zero), minus the contact's velocity feedback kd v_C
    (standing.xml's contacts have kd > 0).

    Broken by: the no-motion target without its J̇ν term (the moving case), or without
    its ω × v term or its kd term (the moving case); the rows' bounds left free (both)."""
    wbc = make_controller(icub_plant)
    context = started(wbc, at_rest(icub_plant, standing_q))
    x = (
        at_rest(icub_plant, standing_q)
        if speed == 0
        else moving(icub_plant, standing_q, velocity_noise=speed)
    )
    assert tick(wbc, context, x).success
    dv, _, _ = outputs(wbc, context)
    drake = Drake(icub_plant, x)
    foot_speed = 0.0
    for name in wbc.controller.contact_names:
        contact = wbc.contacts[name]
        J, bias, v_C, w = drake.point(contact.frame_name, contact.p_FC)
        a_C = J @ dv + bias
        expected = np.cross(w, v_C) - contact.config.kd * v_C
        np.testing.assert_allclose(a_C, expected, atol=1e-6, err_msg=name)
        foot_speed = max(foot_speed, np.linalg.norm(v_C))
    if speed:
        assert foot_speed > 0.01  # the feet move: J̇ν and ω × v are not zero
    # Not vacuous: the free robot would accelerate them (gravity).
    assert np.abs(dv).max() > 1e-3 or speed == 0


# ----- 6. control periods of 2 and 4 ms --------------------------------------------------------
@pytest.mark.parametrize("rate", [500.0, 250.0])
def test_icub_stands_at_a_slower_control_rate(rate):
    """In a Drake simulation (plant step 1 ms), the controller at 2 and 4 ms ticks at its
    own period and keeps iCub standing: CoM within 1 mm, no failed QP, both feet loaded.

    Broken by: the server building the controller with the default period (1 ms)."""
    from ocra_drake.sim import SimScenario, run_simulation

    duration = 1.0
    report = run_simulation(
        SimScenario(duration=duration, control_rate_hz=rate, settle_time=0.5),
        progress=False,
    )
    assert report.ok and not report.fell, report.problems or report.fall_reason
    assert report.ticks == round(duration * rate)
    assert report.qp_failures == 0
    assert report.tasks["ComTask"]["max_error"] < 1e-3
    assert report.max_foot_slip_m < 1e-3
    assert report.min_normal_force_n > 0.25 * 33.06 * G


def pd_loop_diverges(kp, kd, period, steps=20000) -> bool:
    """The error of a task whose acceleration is the PD's, simulated: ë = u, u held
    over each period and computed from the error measured one period earlier (the
    controller's torques reach the plant at the next tick). Integrated with 20
    semi-implicit Euler substeps per period, from e = 1."""
    h = period / 20
    e, de, u_applied = 1.0, 0.0, 0.0
    peak_late = 0.0
    for k in range(steps):
        u_next = -kp * e - kd * de  # measured now, applied from the next tick
        for _ in range(20):
            de += h * u_applied
            e += h * de
        u_applied = u_next
        if k >= steps - 1000:
            peak_late = max(peak_late, abs(e))
    return not peak_late < 1.0


@pytest.mark.parametrize("period", [2e-3, 4e-3])
def test_the_gains_check_at_the_period_matches_a_simulated_pd_loop(period):
    """The largest CoM kp (kd = 2√kp) the gains check accepts at 2 and 4 ms is where a
    simulated sampled PD loop with one period of delay turns unstable (within 5 %).

    Broken by: the check made at a fixed 1 ms whatever the period."""
    from ocra_drake.config import ConfigError
    from ocra_drake.tasks.base import check_gain_stability
    from ocra_drake.tasks.com import ComTaskConfig

    def accepted(kp):
        try:
            check_gain_stability(ComTaskConfig(name="c", kp=kp), period)
        except ConfigError:
            return False
        return True

    low, high = 1.0, 1e9
    for _ in range(60):
        mid = np.sqrt(low * high)
        low, high = (mid, high) if accepted(mid) else (low, mid)
    edge = low
    for factor, diverges in ((0.95, False), (1.05, True)):
        kp = factor * edge
        assert pd_loop_diverges(kp, 2 * np.sqrt(kp), period) is diverges, (period, factor)


def test_the_validator_and_the_controller_check_the_gains_at_their_period(
    icub_plant, tmp_path, capsys
):
    """CoM kp = 1.2e4 (kd = 2√kp): stable with a margin of 2 at 2 ms, unstable at 4 ms
    (kp T² = 0.19 > 0.18; the simulated loop agrees): the task-set validator accepts it at
    500 Hz and refuses it at 250 Hz; the controller built at 4 ms warns, at 2 ms it does not.

    Broken by: the server checking the gains at 1 ms whatever its period."""
    import warnings

    from ocra_drake.tasks.base import GainStabilityWarning
    from ocra_drake.taskset.__main__ import main

    text = STANDING.read_text()
    assert 'kp="60"' in text
    path = tmp_path / "stiff.xml"
    path.write_text(text.replace('kp="60"', 'kp="1.2e4"'))
    assert not pd_loop_diverges(1.2e4, 2 * np.sqrt(1.2e4), 2e-3)
    assert pd_loop_diverges(1.2e4, 2 * np.sqrt(1.2e4), 4e-3)
    assert main([str(path), "--rate", "500"]) == 0
    capsys.readouterr()
    assert main([str(path), "--rate", "250"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:" in err and "task 'ComTask'" in err
    assert "unstable at the control period 0.004 s" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error", GainStabilityWarning)
        WholeBodyController(plant=icub_plant, taskset=read_taskset(path), period=2e-3)
    with pytest.warns(GainStabilityWarning, match=r"ComTask.*unstable at the control period 0.004"):
        WholeBodyController(plant=icub_plant, taskset=read_taskset(path), period=4e-3)


# ----- 7. two controllers in one Diagram -------------------------------------------------------
def test_two_controllers_in_one_diagram_build_and_both_tick(icub_plant, standing_q):
    """Two controllers (1 ms and 2 ms) of one task set on one state, named by the user:
    the Diagram builds, each ticks at its own period, and the 1 ms one sends what a
    controller alone sends.

    Broken by: the name argument ignored (Build refuses the Diagram)."""
    rest = at_rest(icub_plant, standing_q)
    builder = DiagramBuilder()
    fast = builder.AddSystem(make_controller(icub_plant, name="fast"))
    slow = builder.AddSystem(make_controller(icub_plant, period=2e-3, name="slow"))
    assert fast.get_name() != slow.get_name()
    source = builder.AddSystem(ConstantVectorSource(rest))
    for wbc in (fast, slow):
        builder.Connect(source.get_output_port(), wbc.GetInputPort("estimated_state"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.0105)
    root = simulator.get_context()
    for wbc, ticks in ((fast, 11), (slow, 6)):
        status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(root))
        assert status.ticks == ticks and status.total_failures == 0, wbc.get_name()
        assert status.mode == ControlMode.QP
    alone = make_controller(icub_plant)
    context = started(alone, rest)
    tick(alone, context, rest, ticks=11)
    np.testing.assert_array_equal(
        fast.GetOutputPort("actuation").Eval(fast.GetMyContextFromRoot(root)),
        alone.GetOutputPort("actuation").Eval(context),
    )
    slow_tau = slow.GetOutputPort("actuation").Eval(slow.GetMyContextFromRoot(root))
    np.testing.assert_allclose(
        slow_tau, alone.GetOutputPort("actuation").Eval(context), atol=1e-3, rtol=1e-3
    )


# ----- 8. NaN and inf on the inputs ------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_state_is_refused_naming_the_port_and_the_index(icub_plant, standing_q, bad):
    """Broken by: calc_robot_state's finiteness check removed."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    x = rest.copy()
    index = icub_plant.num_positions() + 10
    x[index] = bad
    with pytest.raises(
        InvalidInputError, match=rf"state input contains NaN or inf at indices \[{index}\]"
    ):
        tick(wbc, context, x)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("task", ["ComTask", "TorsoOrientationTask", "FullPosture"])
def test_a_non_finite_reference_is_refused_naming_the_task_and_port(
    icub_plant, standing_q, task, bad
):
    """A reference_<task> input with one NaN or inf entry: the tick raises, naming the
    task and its 'reference' port.

    Broken by: TaskSystem.reference's finiteness check removed."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    system = wbc.tasks[task]
    reference = system.held_reference(wbc.GetSubsystemContext(system, context)).copy()
    port = wbc.GetInputPort(f"reference_{task}")
    port.FixValue(context, reference)
    assert tick(wbc, context).success  # the same reference, finite: fine
    reference[-1] = bad
    port.FixValue(context, reference)
    with pytest.raises(
        InvalidInputError, match=rf"task '{task}': input port 'reference' has NaN or inf"
    ):
        tick(wbc, context)


def test_a_non_finite_reference_stops_a_simulation_with_the_same_error(icub_plant, standing_q):
    """Through a Simulator, the error reaches the caller as it is."""
    rest = at_rest(icub_plant, standing_q)
    builder = DiagramBuilder()
    wbc = builder.AddSystem(make_controller(icub_plant))
    state = builder.AddSystem(ConstantVectorSource(rest))
    builder.Connect(state.get_output_port(), wbc.GetInputPort("estimated_state"))
    bad = builder.AddSystem(ConstantVectorSource(np.full(9, np.nan)))
    builder.Connect(bad.get_output_port(), wbc.GetInputPort("reference_ComTask"))
    simulator = Simulator(builder.Build())
    with pytest.raises(InvalidInputError, match=r"task 'ComTask': input port 'reference'"):
        simulator.AdvanceTo(0.002)


def test_a_non_finite_contact_activation_is_refused_naming_the_port(icub_plant, standing_q):
    """Broken by: the parameters' port-value check removed."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    wbc.GetInputPort("active_LeftSole_Toe_Outer").FixValue(context, [np.nan])
    with pytest.raises(InvalidInputError, match=r"LeftSole_Toe_Outer.*input port 'active'"):
        tick(wbc, context)


# ----- 9. an infeasible QP solved again without the joint-limit rows ---------------------------
@pytest.mark.parametrize("retry", [True, False])
def test_joint_limits_that_cannot_all_hold_are_relaxed_not_dropped_to_the_fallback(
    icub_plant, standing_q, retry
):
    """Every joint at 3× its velocity limit: the per-joint braking bounds cannot all
    hold within the torque limits (the QP with them is infeasible, Clarabel says).
    The controller solves again without the joint-limit rows: a QP command (tasks,
    contacts, torque limits kept), counted in ``limit_relaxations``; without that
    retry it would send the fallback."""
    wbc = make_controller(icub_plant, solver="clarabel")  # it reports infeasibility
    if not retry:
        wbc.controller._relaxable_rows = None
    model = wbc.model
    v = np.zeros(icub_plant.num_velocities())
    joints = model.actuated_velocity_indices
    v[joints] = 3.0 * model.velocity_upper[joints] * np.where(np.arange(joints.size) % 2, 1, -1)
    x = np.concatenate([standing_q, v])
    context = started(wbc, x)
    status = tick(wbc, context, x)
    if not retry:
        assert not status.success and status.solver_result == "kInfeasibleConstraints"
        return
    assert status.success and status.limit_relaxations == 1
    assert status.mode == ControlMode.RELAXED and status.limits_relaxed
    tau = wbc.GetOutputPort("actuation").Eval(context)
    assert np.all(np.abs(tau) <= model.torque_max + 1e-9)
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    assert np.all(np.isfinite(dv))


def _failing_solve(timed_out):
    """A backend's solve that fails as a solver out of time (or numerically) would."""

    def solve(qp, x_guess, active_guess=None):
        return QpSolution(
            x=np.full(qp.H.shape[0], np.nan),
            success=False,
            status="kSolverSpecificError",
            status_code=int(SolutionResult.kSolverSpecificError),
            solve_time=0.0,
            timed_out=timed_out,
        )

    return solve


@pytest.mark.parametrize("timed_out", [True, False])
def test_a_failed_solve_that_is_not_infeasible_goes_to_the_fallback_not_a_relaxation(
    icub_plant, standing_q, timed_out
):
    """A solve that fails for another reason than a proof of infeasibility (a time-out,
    emulated, or a numerical failure) is not solved again without the joint limits: the
    fallback sends its command, the tick counts as a failure (and as a time-out when it
    was one), and no relaxation is reported.

    Broken by: relaxing the limits after any failure (the retry then succeeds, the
    tick reports success and the failure is not counted)."""
    wbc = make_controller(icub_plant)
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    assert tick(wbc, context, rest).mode == ControlMode.QP
    ws = wbc.controller._ws(wbc.GetSubsystemContext(wbc.controller, context))
    real = ws.strategy.backend.solve
    failing = _failing_solve(timed_out)
    calls = []

    def first_call_fails(qp, x_guess, active_guess=None):
        calls.append(1)
        return failing(qp, x_guess, active_guess) if len(calls) == 1 else real(qp, x_guess, None)

    ws.strategy.backend.solve = first_call_fails
    status = tick(wbc, context, rest)
    assert len(calls) == 1  # no second solve without the limits
    assert not status.success and status.mode == ControlMode.HOLD
    assert status.total_failures == 1 and status.limit_relaxations == 0
    assert status.timeouts == (1 if timed_out else 0)


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "daqp"])
def test_each_backend_reports_a_solve_out_of_its_wall_clock_budget(solver):
    """A budget no solve can meet (1 ns) on a warm-started 150-variable QP: every backend
    fails it and says it timed out; without a budget (the default) the same QP solves."""
    rng = np.random.default_rng(3)
    n, m = 150, 200
    R = rng.standard_normal((n, n))
    A = rng.standard_normal((m, n))
    qp = QpMatrices(
        H=R @ R.T + 1e-2 * np.eye(n),
        g=rng.standard_normal(n),
        A=A,
        lower=np.full(m, -np.inf),
        upper=rng.random(m),
        constraint_names=["rows"],
        constraint_rows=[slice(0, m)],
        var_lower=np.full(n, -10.0),
        var_upper=np.full(n, 10.0),
    )
    guess = np.zeros(n)
    free = make_backend(solver).solve(qp, guess)
    assert free.success and not free.timed_out
    late = make_backend(solver, time_limit=1e-9).solve(qp, guess)
    assert not late.success and late.timed_out and not late.infeasible

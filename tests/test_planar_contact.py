"""The planar contact against physics: the equation of motion, the friction cones,
the corner-force wrench map, the equivalence with four point contacts, the
contact frame's kinematics, the exact cone, and iCub standing on two planar soles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from utils import TASKSETS, at_rest, controller_state, perturbed_state, started, tick

from ocra_drake.constraints.equation_of_motion import EquationOfMotionTerm
from ocra_drake.constraints.friction_cone import cone_rows, friction_margin
from ocra_drake.constraints.planar_contact import (
    PlanarContact,
    PlanarContactConfig,
    PlanarContactTerm,
)
from ocra_drake.constraints.point_contact import PointContact, PointContactConfig
from ocra_drake.controllers.fallback import ControlMode
from ocra_drake.exceptions import ConfigError, InvalidInputError, TaskSetError
from ocra_drake.model import Requirements, RobotModel, calc_robot_state
from ocra_drake.robots.icub import icub_standing_positions
from ocra_drake.rotations import quaternion_to_matrix
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.sim.monitor import RunMonitor
from ocra_drake.sim.run import build_simulation
from ocra_drake.taskset import parse_taskset_string, read_taskset
from ocra_drake.terms import force_block

PLANAR_XML = TASKSETS / "standing_planar.xml"
KV = JacobianWrtVariable.kV


# ----- helpers ----------------------------------------------------------------------------------
def standing_tasks():
    """The tasks of standing.xml (CoM, posture, torso) without its point contacts."""
    return [c for c in read_taskset(TASKSETS / "standing.xml").configs if not _is_contact(c)]


def standing_points():
    return [c for c in read_taskset(TASKSETS / "standing.xml").configs if _is_contact(c)]


def planar_soles(**changes):
    """The two PlanarContacts of standing_planar.xml (optionally with changed fields)."""
    soles = [c for c in read_taskset(PLANAR_XML).configs if isinstance(c, PlanarContactConfig)]
    assert len(soles) == 2
    return [dataclasses.replace(c, **changes) for c in soles]


def _is_contact(config) -> bool:
    return isinstance(config, (PointContactConfig, PlanarContactConfig))


def forces_by_contact(wbc, context) -> dict[str, np.ndarray]:
    """The controller's ``contact_forces`` output split by contact (3 or 12 values each)."""
    f = wbc.GetOutputPort("contact_forces").Eval(context)
    layout = wbc.controller.layout
    start = layout[force_block(wbc.controller.contact_names[0])].start
    return {
        name: f[layout[force_block(name)].start - start : layout[force_block(name)].stop - start]
        for name in wbc.controller.contact_names
    }


def shift_com(wbc, context, dy=0.0, dx=0.0):
    """Moves the CoM task's held target by (dx, dy) in world axes, m."""
    com = wbc.tasks["ComTask"]
    held = wbc.GetMutableSubsystemContext(com, context).get_mutable_discrete_state(0)
    held.get_mutable_value()[:2] += [dx, dy]


def corner_friction_margins(R_WC, f12, mu):
    """μ f_n − ‖f_t‖ of each corner force (N)."""
    return np.array([friction_margin(R_WC, f, mu) for f in f12.reshape(4, 3)])


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


@pytest.fixture(scope="module")
def solved_planar(icub_plant, standing_q):
    """Two planar soles (OSQP, linear cones), ticked at a perturbed, moving state."""
    wbc = WholeBodyController(plant=icub_plant, taskset=[*standing_tasks(), *planar_soles()])
    context = started(wbc, at_rest(icub_plant, standing_q))
    shift_com(wbc, context, dy=0.01, dx=0.005)
    state = perturbed_state(icub_plant, standing_q, np.random.default_rng(7))
    status = tick(wbc, context, state)
    return wbc, context, status, state


# ----- the QP against physics -------------------------------------------------------------------
def test_equation_of_motion_holds_with_two_planar_soles(solved_planar):
    wbc, context, status, _ = solved_planar
    assert status.success and status.mode == ControlMode.QP
    robot_state = controller_state(wbc, context)
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    forces = forces_by_contact(wbc, context)
    assert set(forces) == {"LeftSole", "RightSole"}
    assert all(f.shape == (12,) for f in forces.values())
    jacobians = [
        c.jacobian_output.Eval(wbc.GetSubsystemContext(c, context)) for c in wbc.contacts.values()
    ]
    by_block = {force_block(n): f for n, f in forces.items()}
    residual = EquationOfMotionTerm.residual(robot_state, dv, tau, by_block, jacobians)
    assert np.abs(residual).max() <= 1e-6
    # Not vacuous: gravity is large and the soles carry the robot.
    assert np.abs(robot_state.nonlinear_terms).max() > 100.0
    total = sum(f.reshape(4, 3).sum(axis=0) for f in forces.values())
    assert total[2] > 0.8 * wbc.model.total_mass * 9.81


def test_corner_forces_stay_in_their_cones(solved_planar):
    wbc, context, _, _ = solved_planar
    robot_state = controller_state(wbc, context)
    for name, f in forces_by_contact(wbc, context).items():
        contact = wbc.contacts[name]
        mu, margin = contact.friction(wbc.GetSubsystemContext(contact, context))
        R_WC = contact.term.R_WC(robot_state)
        G = cone_rows(R_WC, mu, contact.config.num_facets)
        for i, f_i in enumerate(f.reshape(4, 3)):
            assert np.all(G @ f_i <= -margin + 1e-6), (name, i)
            assert friction_margin(R_WC, f_i, mu) >= 0.0, (name, i)
            assert -R_WC[:, 2] @ f_i > 0.0, (name, i)  # pushes, never pulls


def test_wrench_map_and_jacobian_are_the_corner_forces(solved_planar, icub_plant):
    """G f equals the direct sum of corner forces and their moments about Co, and the
    published Gᵀ J_C equals Drake's translational Jacobians of the four corners."""
    wbc, context, _, state = solved_planar
    robot_state = controller_state(wbc, context)
    plant = icub_plant
    plant_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant_context, state)
    W = plant.world_frame()
    for name, f in forces_by_contact(wbc, context).items():
        contact = wbc.contacts[name]
        frame = plant.GetFrameByName(contact.frame_name)
        p_WCi = plant.CalcPointsPositions(plant_context, frame, contact.corners_F.T, W).T
        X_WF = frame.CalcPoseInWorld(plant_context)
        p_WCo = X_WF.multiply(contact.p_FC)
        f_i = f.reshape(4, 3)
        direct = np.concatenate(
            [sum(np.cross(p - p_WCo, fi) for p, fi in zip(p_WCi, f_i, strict=True)), f_i.sum(0)]
        )
        R_WC = contact.term.R_WC(robot_state)
        wrench = contact.term.wrench_map(R_WC) @ f
        np.testing.assert_allclose(wrench, direct, atol=1e-9 * np.abs(f).max())
        assert np.abs(direct[:3]).max() > 0.05  # the moments are not trivially zero

        J = contact.jacobian_output.Eval(wbc.GetSubsystemContext(contact, context)).J
        J_corners = plant.CalcJacobianTranslationalVelocity(
            plant_context, KV, frame, contact.corners_F.T, W, W
        )
        np.testing.assert_allclose(J, J_corners, atol=1e-12)


# ----- one planar contact = four point contacts -------------------------------------------------
def matched_corner_points(planar):
    """standing.xml's point contacts, grouped as the corners of the planar soles:
    name of each planar contact → the 4 point-contact names in its corner order."""
    points = standing_points()
    matched = {}
    for sole in planar:
        term_corners = PlanarContactTerm(sole, None).p_FCi
        names = []
        for corner in term_corners:
            same = [
                p
                for p in points
                if p.frame == sole.frame and np.allclose(p.p_FC, corner, atol=1e-12)
            ]
            assert len(same) == 1, (sole.name, corner)
            point = same[0]
            # The same contact frame orientation, hence the same linearized cone.
            np.testing.assert_allclose(
                quaternion_to_matrix(point.quaternion_FC),
                quaternion_to_matrix(sole.quaternion_FC),
                atol=1e-6,
            )
            assert (point.mu, point.margin, point.num_facets) == (
                sole.mu,
                sole.margin,
                sole.num_facets,
            )
            names.append(point.name)
        matched[sole.name] = names
    assert sum(len(n) for n in matched.values()) == len(points) == 8
    return matched


def test_planar_soles_solve_the_same_qp_as_their_corner_points(icub_plant, standing_q):
    """Both QPs have the same variables (ν̇, τ and the same 8 corner forces), the same
    cost (tasks and regularization), the same equation of motion (Gᵀ J_C is the
    stack of the corner Jacobians), the same cones (same frames, μ, margin), and
    the same feasible ν̇ (a rigid body's 12 corner no-motion rows have rank 6 and
    are the 6 planar rows; see the next test): the minimizer, unique because of
    the regularization, is the same, and only the solver separates the two.

    Tolerance: OSQP (the default) polishes its answer, i.e. solves the KKT system
    of the active set directly, which reproduces the minimizer to round-off
    (measured: 1e-8 N·m); 1e-6 N·m is OSQP's eps_abs and 1e-7 of the largest
    torque. (Clarabel stops on a duality gap; the split of the load among corners
    is set only by the 1e-9 force regularization, so its answers differ by
    ~3e-3 N·m between the two formulations at default tolerances: a measure of
    Clarabel's accuracy, not of the formulations.)
    """
    # With the corners' velocity feedback kd (the planar rows' kd [ω; v_Co] is the
    # corners' kd v_Ci stacked, as a rigid body's corner velocities are).
    (kd,) = {p.kd for p in standing_points()}
    planar = planar_soles(kd=kd)
    corners = matched_corner_points(planar)
    solutions = []
    for contacts in (planar, standing_points()):
        wbc = WholeBodyController(plant=icub_plant, taskset=[*standing_tasks(), *contacts])
        context = started(wbc, at_rest(icub_plant, standing_q))
        shift_com(wbc, context, dy=0.01, dx=0.005)
        state = perturbed_state(icub_plant, standing_q, np.random.default_rng(11))
        assert tick(wbc, context, state).success
        forces = forces_by_contact(wbc, context)
        if contacts is planar:
            f = np.concatenate([forces[s.name] for s in planar])
        else:
            f = np.concatenate([forces[n] for s in planar for n in corners[s.name]])
        dv = wbc.GetOutputPort("accelerations").Eval(context).copy()
        solutions.append((dv, wbc.GetOutputPort("actuation").Eval(context).copy(), f))
    (dv_a, tau_a, f_a), (dv_b, tau_b, f_b) = solutions
    np.testing.assert_allclose(tau_a, tau_b, rtol=0, atol=1e-6)
    np.testing.assert_allclose(dv_a, dv_b, rtol=0, atol=1e-6)
    np.testing.assert_allclose(f_a, f_b, rtol=0, atol=1e-6 * np.abs(f_b).max())
    # Not a trivial agreement: real torques, and a load that is not shared evenly.
    assert np.abs(tau_a).max() > 2.0
    assert np.ptp(f_a[2::3]) > 10.0


def random_state(plant, standing_q, rng):
    """Random joint angles within their limits and random velocities (base included)."""
    q = standing_q.copy()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    revolute = np.isfinite(lower) & np.isfinite(upper)
    q[revolute] = rng.uniform(lower[revolute], upper[revolute])
    return q, rng.normal(scale=0.8, size=plant.num_velocities())


def test_six_planar_rows_are_the_twelve_corner_rows(model, standing_q, rng):
    """At a random moving state, the corner points' no-motion rows (J_i ν̇ = ω × v_i −
    J̇_i ν) span the same rows as the planar contact's 6, with consistent targets."""
    plant = model.plant
    sole = planar_soles()[0]
    planar = PlanarContactTerm(sole, model)
    points = [
        PointContact(model=model, name=f"c{i}", frame=sole.frame, p_FC=p).term
        for i, p in enumerate(planar.p_FCi)
    ]
    q, v = random_state(plant, standing_q, rng)
    requirements = Requirements.union([planar.requirements, *(p.requirements for p in points)])
    state = calc_robot_state(model, requirements, np.concatenate([q, v]))
    kin = planar.contact_kinematics(state)
    J6, b6 = kin.J, planar.no_motion_target(kin)
    J12 = np.vstack([state.point(p.point_key).J_WP for p in points])
    b12 = np.concatenate([p.no_motion_target(state) for p in points])
    assert np.linalg.matrix_rank(J6) == 6
    assert np.linalg.matrix_rank(J12) == 6
    assert np.linalg.matrix_rank(np.vstack([J6, J12])) == 6
    dv = np.linalg.lstsq(J6, b6, rcond=None)[0]
    np.testing.assert_allclose(J12 @ dv, b12, atol=1e-9 * max(1.0, np.abs(b12).max()))
    assert np.abs(b12).max() > 0.1  # a moving state: the targets are not zero


# ----- the contact frame's kinematics -----------------------------------------------------------
H = 1e-5


def integrate_constant_velocity(plant, q0, v, t):
    """q(t) for ν(t) = v constant: revolute joints linear, the free base exact."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    q = q0 + t * plant.MapVelocityToQDot(context, v)
    body = plant.get_body(sorted(plant.GetFloatingBaseBodies())[0])
    qs, vs = body.floating_positions_start(), body.floating_velocities_start_in_v()
    w_W = v[vs : vs + 3]
    angle = np.linalg.norm(w_W) * t
    turn = Quaternion(AngleAxis(angle, w_W / np.linalg.norm(w_W)).rotation())
    quat = turn.multiply(Quaternion(q0[qs : qs + 4] / np.linalg.norm(q0[qs : qs + 4])))
    q[qs : qs + 4] = quat.wxyz()
    q[qs + 4 : qs + 7] = q0[qs + 4 : qs + 7] + t * v[vs + 3 : vs + 6]
    return q


@pytest.mark.parametrize("trial", range(3))
def test_contact_frame_jacobian_and_bias_match_finite_differences(model, standing_q, trial):
    """Along a constant-ν path, J_C ν is [ω; v_Co] (the rates of R_WC and p_WC), and
    J̇_C ν (the bias the no-motion rows use) is the rate of J_C ν."""
    plant = model.plant
    sole = planar_soles()[trial % 2]
    term = PlanarContactTerm(sole, model)
    q, v = random_state(plant, standing_q, np.random.default_rng(300 + trial))

    def kin(qq):
        return term.contact_kinematics(
            calc_robot_state(model, term.requirements, np.concatenate([qq, v]))
        )

    now = kin(q)
    plus = kin(integrate_constant_velocity(plant, q, v, H))
    minus = kin(integrate_constant_velocity(plant, q, v, -H))
    turn = RotationMatrix(plus.R_WC @ minus.R_WC.T).ToAngleAxis()
    w_fd = turn.angle() * turn.axis() / (2 * H)
    v_fd = (plus.p_WC - minus.p_WC) / (2 * H)
    V = now.J @ v
    np.testing.assert_allclose(V, np.concatenate([w_fd, v_fd]), atol=1e-6 * np.abs(V).max())
    np.testing.assert_allclose(V, np.concatenate([now.w_WC, now.v_WC]), atol=1e-12)
    bias_fd = (plus.J @ v - minus.J @ v) / (2 * H)
    np.testing.assert_allclose(now.Jdot_v, bias_fd, atol=1e-5 * np.abs(bias_fd).max())
    assert np.abs(bias_fd[3:]).max() > 1e-2  # a real drift: the check can fail
    # The offset matters: Co is 2 cm ahead of the sole origin.
    frame = calc_robot_state(model, term.requirements, np.concatenate([q, v])).frame(sole.frame)
    assert np.abs(frame.Jdot_v[3:] - now.Jdot_v[3:]).max() > 1e-3


# ----- the exact cone ---------------------------------------------------------------------------
MU_LOW = 0.3
#: A corner force above this carries load (the others sit at the cone's apex,
#: where the margin alone makes every facet active), N.
LOADED = 10.0


def solve_binding_friction(icub_plant, standing_q, **kwargs):
    """Two planar soles with μ = 0.3, the CoM asked 10 cm sideways (kp 60: 6 m/s²,
    twice what friction allows): forces, rotations R_WC and (μ, margin) per contact."""
    wbc = WholeBodyController(
        plant=icub_plant, taskset=[*standing_tasks(), *planar_soles(mu=MU_LOW)], **kwargs
    )
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    shift_com(wbc, context, dy=0.10)
    status = tick(wbc, context, rest)
    assert status.success, status
    robot_state = controller_state(wbc, context)
    out = {}
    for name, f in forces_by_contact(wbc, context).items():
        contact = wbc.contacts[name]
        friction = contact.friction(wbc.GetSubsystemContext(contact, context))
        assert friction[0] == MU_LOW
        out[name] = (f.reshape(4, 3), contact.term.R_WC(robot_state), *friction)
    return out


@pytest.fixture(scope="module")
def binding_friction(icub_plant, standing_q):
    return {
        # DAQP (an active-set method) meets the cone rows to round-off, so that the
        # test below checks the state, not a first-order solver's tolerance.
        "linear": solve_binding_friction(icub_plant, standing_q, solver="daqp"),
        "exact": solve_binding_friction(
            icub_plant, standing_q, solver="clarabel", friction_cone="exact"
        ),
    }


def lateral_force(solution) -> float:
    """|Σ f_y| over every corner, N."""
    return abs(sum(f[:, 1].sum() for f, *_ in solution.values()))


def test_linearized_cone_binds_on_the_sideways_state(binding_friction):
    """The state the exact-cone test uses does make the (linearized) cones bind."""
    loaded_slack = []
    for name, (f, R_WC, mu, margin) in binding_friction["linear"].items():
        G = cone_rows(R_WC, mu, 6)
        for f_i in f:
            assert np.all(G @ f_i <= -margin + 1e-9), name
            if -R_WC[:, 2] @ f_i > LOADED:
                loaded_slack.append(np.max(G @ f_i + margin))
    assert max(loaded_slack) > -1e-4  # a facet of a loaded corner is active


def test_exact_cone_holds_every_corner_force(binding_friction):
    """‖f_t‖ ≤ μ f_n (with the cone's margin) for every corner force, on the surface
    for a loaded corner, and more lateral force than the inscribed polygon allows."""
    on_surface = []
    for name, (f, R_WC, mu, margin) in binding_friction["exact"].items():
        keep = margin * np.sqrt(1 + mu**2)  # the distance the margin keeps from the surface
        m = corner_friction_margins(R_WC, f.reshape(-1), mu)
        assert np.all(m >= keep - 1e-6), (name, m)
        loaded = -(f @ R_WC[:, 2]) > LOADED
        on_surface.extend(m[loaded] - keep)
    assert min(on_surface) < 1e-4  # the exact cone binds on a loaded corner
    assert lateral_force(binding_friction["exact"]) > lateral_force(binding_friction["linear"]) + 1


def test_osqp_with_an_exact_cone_is_refused_naming_both_remedies(icub_plant):
    with pytest.raises(InvalidInputError) as info:
        WholeBodyController(
            plant=icub_plant,
            taskset=[*standing_tasks(), *planar_soles()],
            solver="osqp",
            friction_cone="exact",
        )
    message = str(info.value)
    assert "clarabel" in message and "friction_cone='linear'" in message
    # The contact's own setting is refused the same way.
    with pytest.raises(InvalidInputError, match=r"clarabel.*friction_cone='linear'"):
        WholeBodyController(
            plant=icub_plant,
            taskset=[*standing_tasks(), *planar_soles(friction_cone="exact")],
        )


# ----- shape, configuration, activation ---------------------------------------------------------
def no_motion_rows(wbc, context, contacts) -> int:
    """Equality rows on ν̇ the contacts publish (counted in their constraint outputs)."""
    rows = 0
    for contact in contacts:
        cset = contact.constraints_output.Eval(wbc.GetSubsystemContext(contact, context))
        for c in cset.linear:
            if c.name.endswith("/no_motion"):
                assert np.array_equal(c.lower, c.upper)
                rows += c.num_rows
    return rows


def test_a_planar_sole_has_six_no_motion_rows_four_points_twelve(icub_plant, standing_q):
    counts = {}
    for label, contacts in (("planar", planar_soles()), ("points", standing_points())):
        wbc = WholeBodyController(plant=icub_plant, taskset=[*standing_tasks(), *contacts])
        context = started(wbc, at_rest(icub_plant, standing_q))
        left = [c for c in wbc.contacts.values() if c.frame_name == "l_sole"]
        counts[label] = no_motion_rows(wbc, context, left)
        declared = sum(r.num_rows for c in left for r in c.shape if r.name.endswith("/no_motion"))
        assert declared == counts[label]
    assert counts == {"planar": 6, "points": 12}
    shape = {r.name: r for r in PlanarContactTerm(planar_soles()[0], None).shape}
    assert shape["LeftSole/friction_cone"].num_rows == 4 * 6
    exact = PlanarContactTerm(planar_soles(friction_cone="exact")[0], None).shape
    assert [r.num_rows for r in exact if r.cone] == [3, 3, 3, 3]


@pytest.mark.parametrize("field", ["length", "width"])
@pytest.mark.parametrize("value", [0.0, -0.04, float("nan"), 80.0, (0.1, 0.2)])
def test_bad_rectangle_sides_are_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError) as info:
        PlanarContactConfig(name="sole", frame="l_sole", **{field: value})
    assert info.value.field == field
    assert f"{field}={value!r}" in str(info.value)


def test_a_zero_width_in_a_task_set_names_the_file_and_line():
    text = (
        '<task name="sole" type="PlanarContact">\n<segment>l_sole</segment>\n'
        '<params length="0.08" width="0"/>\n</task>'
    )
    with pytest.raises(TaskSetError, match=r"planar.xml:3: task 'sole'.*width"):
        parse_taskset_string(text, file="planar.xml")


def test_support_points_are_the_rectangle_corners():
    sole = PlanarContactConfig(
        name="s", frame="l_sole", p_FC=(0.02, 0.0, 0.0), length=0.08, width=0.04
    )
    corners = PlanarContactTerm(sole, None).support_points()
    # Default contact frame: x_C = x_F, y_C = −y_F.
    expected = {(-0.02, 0.02), (0.06, 0.02), (0.06, -0.02), (-0.02, -0.02)}
    assert {tuple(np.round(c[:2], 12)) for c in corners} == expected
    assert np.all(corners[:, 2] == 0.0)


def test_an_inactive_planar_sole_carries_no_force_and_may_move(icub_plant, standing_q):
    wbc = WholeBodyController(plant=icub_plant, taskset=[*standing_tasks(), *planar_soles()])
    rest = at_rest(icub_plant, standing_q)
    context = started(wbc, rest)
    left = wbc.contacts["LeftSole"]
    assert isinstance(left, PlanarContact)
    assert tick(wbc, context, rest).success
    start = forces_by_contact(wbc, context)["LeftSole"].reshape(4, 3)[:, 2].sum()
    left.set_active(wbc.GetMutableSubsystemContext(left, context), False)
    # The deactivation moves the load off the sole over its transition time (0.1 s):
    # the cap on its normal force comes down smoothly from the robot's weight.
    assert tick(wbc, context, rest, ticks=80).success
    during = forces_by_contact(wbc, context)["LeftSole"].reshape(4, 3)[:, 2].sum()
    assert 0.0 < during < 0.9 * start
    assert tick(wbc, context, rest, ticks=30).success
    forces = forces_by_contact(wbc, context)
    np.testing.assert_allclose(forces["LeftSole"], 0.0, atol=1e-6)
    assert forces["RightSole"].reshape(4, 3)[:, 2].sum() > 0.5 * wbc.model.total_mass * 9.81
    # Free motion: the unloaded sole's no-motion rows are not enforced, and it accelerates.
    robot_state = controller_state(wbc, context)
    kin = left.term.contact_kinematics(robot_state)
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    assert np.abs(kin.J @ dv - left.term.no_motion_target(kin)).max() > 1e-3


# ----- iCub standing on two planar soles (simulated) --------------------------------------------
@pytest.fixture(scope="module")
def planar_standing_report():
    return run_simulation(
        SimScenario(taskset=[str(PLANAR_XML)], duration=5.0, settle_time=3.0), progress=False
    )


@pytest.mark.slow
def test_standing_planar_shifts_the_com_with_the_cop_inside_the_soles(planar_standing_report):
    """The CoM moves 5.5 cm forward, which puts each sole's centre of pressure
    (measured from the simulated plant's contact forces) 5 mm from the toe edge
    of its rectangle: it gets there, and the CoP never leaves the rectangles."""
    r = planar_standing_report
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    com = r.tasks["ComTask"]
    assert com["max_error"] > 0.05  # the target is 5.5 cm away at the start...
    assert com["max_error_after_settle"] < 5e-3  # ...and reached within 5 mm after 3 s
    assert r.min_cop_margin_m is not None
    assert r.min_cop_margin_m >= 0.0
    assert r.min_cop_margin_m < 0.01  # the CoP did approach an edge
    assert r.max_torque_ratio <= 1.0
    assert r.max_foot_slip_m < 1e-3


def test_standing_planar_with_exact_cones_keeps_every_corner_force_inside(icub_plant):
    """The same task set with Clarabel and exact cones (1.5 s): iCub stands, and every
    corner force the controller sends satisfies ‖f_t‖ ≤ μ f_n (with the margin)."""
    scenario = SimScenario(
        taskset=[str(PLANAR_XML)],
        duration=1.5,
        solver="clarabel",
        friction_cone="exact",
        settle_time=1.0,
    )
    scenario.validate()
    diagram, plant, wbc, instance = build_simulation(scenario)
    assert all(c.term.exact_cone for c in wbc.contacts.values())
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = diagram.GetMutableSubsystemContext(plant, root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    run_monitor = RunMonitor(diagram, plant, wbc, instance, scenario.settle_time)
    margins = []

    def monitor(context):
        result = run_monitor(context)
        if context.get_time() == 0.0:
            return result  # before the first tick the forces read NaN
        wbc_context = diagram.GetSubsystemContext(wbc, context)
        robot_state = controller_state(wbc, wbc_context)
        for name, f in forces_by_contact(wbc, wbc_context).items():
            contact = wbc.contacts[name]
            mu, margin = contact.friction(wbc.GetSubsystemContext(contact, wbc_context))
            m = corner_friction_margins(contact.term.R_WC(robot_state), f, mu)
            margins.append(m - margin * np.sqrt(1 + mu**2))
        return result

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(scenario.duration)
    assert not run_monitor.fell, run_monitor.fall_reason
    assert run_monitor.qp_failures == 0
    assert run_monitor.min_cop_margin >= 0.0
    margins = np.array(margins)
    assert len(margins) >= 2 * 1000  # both soles, every step after the first tick
    assert np.all(np.isfinite(margins))
    assert margins.min() >= -1e-6, margins.min()

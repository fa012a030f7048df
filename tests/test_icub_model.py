"""The Drake-ready iCub (models/icub/) and its loader (ocra_drake.robots.icub)."""

from __future__ import annotations

import importlib.util
import logging
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from lxml import etree
from pydrake.geometry import Role, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, RevoluteJoint
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.exceptions import InvalidInputError, ModelError
from ocra_drake.robots.icub import (
    ICUB_MODEL_DIR,
    ICUB_PACKAGE_NAME,
    ICUB_SOLE_CONTACT_POINTS,
    ICUB_SOLE_FRAMES,
    ICUB_TASK_FRAMES,
    ICUB_URDF,
    add_icub,
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)

icub_models = pytest.importorskip("icub_models")
UPSTREAM_URDF = Path(icub_models.get_model_file("iCubGazeboV2_5"))
README = ICUB_MODEL_DIR / "README.md"


def _load_generator():
    spec = importlib.util.spec_from_file_location(
        "icub_generate_model", ICUB_MODEL_DIR / "generate_model.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses need the module registered
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def plant() -> MultibodyPlant:
    return make_icub_control_plant()


@pytest.fixture(scope="module")
def upstream() -> MultibodyPlant:
    up = MultibodyPlant(0.0)
    parser = Parser(up)
    parser.package_map().Add("iCub", str(UPSTREAM_URDF.parents[2]))
    parser.AddModels(str(UPSTREAM_URDF))
    up.Finalize()
    return up


@pytest.fixture(scope="module")
def sim():
    builder = DiagramBuilder()
    icub = add_icub_simulation(builder)
    diagram = builder.Build()
    return icub, diagram


def _readme_effort_table() -> dict[str, float]:
    text = README.read_text()
    begin = text.index("EFFORT_TABLE BEGIN")
    end = text.index("EFFORT_TABLE END")
    rows = re.findall(r"^\| `([a-z_]+)` \| ([0-9.]+) \|", text[begin:end], flags=re.MULTILINE)
    return {name: float(value) for name, value in rows}


def _revolute_joints(p: MultibodyPlant):
    return [
        p.get_joint(j) for j in p.GetJointIndices() if isinstance(p.get_joint(j), RevoluteJoint)
    ]


def _random_state(p: MultibodyPlant, rng, context):
    """Random base pose and joint angles (inside their limits) set in ``context``."""
    for joint in _revolute_joints(p):
        lo, hi = joint.position_lower_limit(), joint.position_upper_limit()
        joint.set_angle(context, rng.uniform(lo, hi))
        joint.set_angular_rate(context, rng.normal())
    X = RigidTransform(RollPitchYaw(rng.uniform(-math.pi, math.pi, 3)), rng.normal(size=3))
    p.SetFreeBodyPose(context, p.GetBodyByName("root_link"), X)


def _copy_state(src: MultibodyPlant, src_ctx, dst: MultibodyPlant, dst_ctx):
    for joint in _revolute_joints(src):
        j = dst.GetJointByName(joint.name())
        j.set_angle(dst_ctx, joint.get_angle(src_ctx))
        j.set_angular_rate(dst_ctx, joint.get_angular_rate(src_ctx))
    base = src.GetBodyByName("root_link")
    dst.SetFreeBodyPose(dst_ctx, dst.GetBodyByName("root_link"), base.EvalPoseInWorld(src_ctx))


def _velocity_permutation(p: MultibodyPlant, up: MultibodyPlant) -> np.ndarray:
    """perm[i] = index in ``up``'s v of the i-th generalized velocity of ``p``."""
    perm = np.full(p.num_velocities(), -1)
    base, up_base = p.GetBodyByName("root_link"), up.GetBodyByName("root_link")
    for k in range(6):
        perm[base.floating_velocities_start_in_v() + k] = (
            up_base.floating_velocities_start_in_v() + k
        )
    for joint in _revolute_joints(p):
        perm[joint.velocity_start()] = up.GetJointByName(joint.name()).velocity_start()
    return perm


# ----------------------------------------------------------------------------- actuators


def test_every_revolute_joint_has_an_actuator_with_a_real_effort_limit(plant):
    joints = _revolute_joints(plant)
    assert len(joints) == 32
    assert plant.num_actuators() == 32
    table = _readme_effort_table()
    assert len(table) == 32
    by_joint = {}
    for a in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(a)
        assert actuator.name() == actuator.joint().name()
        by_joint[actuator.joint().name()] = actuator.effort_limit()
    assert set(by_joint) == {j.name() for j in joints} == set(table)
    for name, limit in by_joint.items():
        assert math.isfinite(limit) and 0.0 < limit < 1000.0, (name, limit)
        assert limit == pytest.approx(table[name], abs=1e-12), name
    # Upstream legs kept; the 50000 placeholders replaced.
    assert by_joint["l_hip_pitch"] == 55.5 and by_joint["r_knee"] == 37.0
    assert max(by_joint.values()) < 100.0


#: The 20 torso, neck and arm joints, whose upstream velocity limit is a placeholder.
UPPER_BODY_JOINTS = (
    [f"torso_{j}" for j in ("pitch", "roll", "yaw")]
    + [f"neck_{j}" for j in ("pitch", "roll", "yaw")]
    + [
        f"{side}_{j}"
        for side in "lr"
        for j in (
            "shoulder_pitch",
            "shoulder_roll",
            "shoulder_yaw",
            "elbow",
            "wrist_prosup",
            "wrist_pitch",
            "wrist_yaw",
        )
    ]
)


def _readme_velocity_table() -> dict[str, float]:
    text = README.read_text()
    begin = text.index("VELOCITY_TABLE BEGIN")
    end = text.index("VELOCITY_TABLE END")
    rows = re.findall(r"^\| `([a-z_]+)` \| ([0-9.]+) \|", text[begin:end], flags=re.MULTILINE)
    return {name: float(value) for name, value in rows}


def test_position_and_velocity_limits_and_damping_are_upstream(plant, upstream):
    """Positions, damping and leg velocities as upstream; the upper body at 100 deg/s."""
    assert len(UPPER_BODY_JOINTS) == 20
    joints = _revolute_joints(upstream)
    assert {j.name() for j in joints} >= set(UPPER_BODY_JOINTS)
    for joint in joints:
        mine = plant.GetJointByName(joint.name())
        assert mine.position_lower_limits() == pytest.approx(joint.position_lower_limits())
        assert mine.position_upper_limits() == pytest.approx(joint.position_upper_limits())
        assert mine.default_damping() == pytest.approx(joint.default_damping())
        assert mine.velocity_lower_limits() == pytest.approx(-mine.velocity_upper_limits())
        if joint.name() in UPPER_BODY_JOINTS:
            # Upstream's placeholder, replaced by the documented 1.745 rad/s (100 deg/s).
            assert joint.velocity_upper_limits()[0] == 50000.0
            assert mine.velocity_upper_limits()[0] == pytest.approx(math.radians(100.0))
            assert mine.velocity_upper_limits()[0] == pytest.approx(1.745, abs=5e-4)
        else:
            assert mine.velocity_upper_limits() == pytest.approx(joint.velocity_upper_limits())
            assert mine.velocity_upper_limits()[0] < 10.0


def test_readme_velocity_table_is_generated_from_the_generator_dict(plant):
    gen = _load_generator()
    table = _readme_velocity_table()
    assert len(table) == 32
    assert gen.velocity_table() in README.read_text()
    for name, limit in gen.VELOCITY_LIMITS.items():
        assert limit.source in gen.VELOCITY_SOURCES, "every velocity limit needs a source"
        assert table[name] == pytest.approx(limit.value, rel=1e-3), name
        joint = plant.GetJointByName(name)
        assert joint.velocity_upper_limits()[0] == pytest.approx(limit.value, rel=1e-12), name
    assert {n for n, v in gen.VELOCITY_LIMITS.items() if v.source != "upstream"} == set(
        UPPER_BODY_JOINTS
    )


def test_readme_table_is_generated_from_the_generator_dict():
    gen = _load_generator()
    assert _readme_effort_table() == {k: v.value for k, v in gen.EFFORT_LIMITS.items()}
    assert gen.effort_table() in README.read_text()
    for limit in gen.EFFORT_LIMITS.values():
        assert limit.source in gen.SOURCES, "every effort limit needs a source"


# ----------------------------------------------------------------------------- structure


def test_task_frames_exist_and_plant_is_small(plant, upstream):
    for name in ICUB_TASK_FRAMES:
        assert plant.HasFrameNamed(name), name
    assert plant.num_bodies() <= 40
    assert plant.num_bodies() == 34  # world + root_link + one body per revolute joint
    assert (plant.num_positions(), plant.num_velocities()) == (39, 38)
    assert plant.GetBodyByName("root_link").is_floating_base_body()
    # Every upstream link name is still a frame.
    for b in range(upstream.num_bodies()):
        name = upstream.get_body(BodyIndex(b)).name()
        if name != "world":
            assert plant.HasFrameNamed(name), name
    # Every remaining body has mass (no massless body left).
    ctx = plant.CreateDefaultContext()
    for b in range(1, plant.num_bodies()):
        assert plant.get_body(BodyIndex(b)).get_mass(ctx) > 0.0


def test_parsing_prints_no_warnings(caplog):
    with caplog.at_level(logging.WARNING, logger="drake"):
        make_icub_control_plant()  # without geometry
        builder = DiagramBuilder()
        p, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
        add_icub(p)  # with geometry
        p.Finalize()
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []


def test_generated_urdf_is_up_to_date():
    """The committed icub.urdf is what generate_model.py produces now."""
    gen = _load_generator()
    xml, _ = gen.render_urdf(gen.load_upstream())
    assert xml == ICUB_URDF.read_bytes(), "run python models/icub/generate_model.py"


def test_visual_meshes_exist_and_are_resolved(sim):
    root = etree.parse(str(ICUB_URDF)).getroot()
    uris = [m.get("filename") for m in root.iter("mesh")]
    assert len(uris) >= 39
    prefix = f"package://{ICUB_PACKAGE_NAME}/"
    for uri in uris:
        assert uri.startswith(prefix) and uri.endswith(".obj"), uri
        assert (ICUB_MODEL_DIR / uri[len(prefix) :]).is_file(), uri
    total = sum(p.stat().st_size for p in (ICUB_MODEL_DIR / "meshes").glob("*.obj"))
    assert total < 6e6
    for m in root.iter("mesh"):
        assert m.get("scale") == "0.001 0.001 0.001"  # STL/OBJ in mm, as upstream
    # The scene graph has one illustration mesh per visual, all in the iCub's bodies.
    icub, _ = sim
    inspector = icub.scene_graph.model_inspector()
    visuals = [
        g
        for g in inspector.GetAllGeometryIds(Role.kIllustration)
        if inspector.GetShape(g).__class__.__name__ == "Mesh"
    ]
    assert len(visuals) == len(uris)
    for g in visuals:
        source = inspector.GetShape(g).source()
        assert source.is_path() and source.path().is_file(), source.description()
    # No collision mesh: only primitives.
    for g in inspector.GetAllGeometryIds(Role.kProximity):
        assert inspector.GetShape(g).__class__.__name__ in ("Sphere", "Capsule", "Box", "HalfSpace")


# ----------------------------------------------------------------------------- equivalence


def test_kinematics_and_dynamics_match_upstream(plant, upstream):
    rng = np.random.default_rng(7)
    ctx, up_ctx = plant.CreateDefaultContext(), upstream.CreateDefaultContext()
    frame_names = [upstream.get_body(BodyIndex(b)).name() for b in range(1, upstream.num_bodies())]
    perm = _velocity_permutation(plant, upstream)
    assert sorted(perm) == list(range(plant.num_velocities()))
    for _ in range(4):
        _random_state(plant, rng, ctx)
        _copy_state(plant, ctx, upstream, up_ctx)
        for name in frame_names:
            X = plant.GetFrameByName(name).CalcPoseInWorld(ctx)
            X_up = upstream.GetFrameByName(name).CalcPoseInWorld(up_ctx)
            assert np.abs(X.GetAsMatrix34() - X_up.GetAsMatrix34()).max() < 1e-9, name
        m, m_up = plant.CalcTotalMass(ctx), upstream.CalcTotalMass(up_ctx)
        assert m == pytest.approx(m_up, rel=1e-12)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        com_up = upstream.CalcCenterOfMassPositionInWorld(up_ctx)
        assert np.abs(com - com_up).max() < 1e-9
        M = plant.CalcMassMatrix(ctx)
        M_up = upstream.CalcMassMatrix(up_ctx)[np.ix_(perm, perm)]
        assert np.abs(M - M_up).max() <= 1e-9 * np.abs(M_up).max()
        assert np.allclose(M, M_up, rtol=1e-9, atol=1e-12)
        v_up = upstream.GetVelocities(up_ctx)
        assert np.allclose(plant.GetVelocities(ctx), v_up[perm], atol=1e-12)
        # Bias (Coriolis) and gravity terms too.
        assert np.allclose(
            plant.CalcBiasTerm(ctx), upstream.CalcBiasTerm(up_ctx)[perm], rtol=1e-9, atol=1e-9
        )
        assert np.allclose(
            plant.CalcGravityGeneralizedForces(ctx),
            upstream.CalcGravityGeneralizedForces(up_ctx)[perm],
            rtol=1e-9,
            atol=1e-9,
        )


# ----------------------------------------------------------------------------- standing


def test_standing_positions(plant):
    q = icub_standing_positions(plant)
    assert q.shape == (plant.num_positions(),)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    soles = [plant.GetFrameByName(n).CalcPoseInWorld(ctx) for n in ICUB_SOLE_FRAMES]
    for X in soles:
        assert abs(X.translation()[2]) < 1e-4  # left/right legs differ by ~20 µm
        assert X.rotation().matrix()[:, 2] == pytest.approx([0, 0, 1], abs=1e-9)  # flat
        assert X.rotation().matrix()[:, 0] == pytest.approx([1, 0, 0], abs=1e-9)  # facing +x
    mid = 0.5 * (soles[0].translation() + soles[1].translation())
    assert np.abs(mid).max() < 1e-12
    assert soles[0].translation()[1] > 0.05 > -0.05 > soles[1].translation()[1]  # left is +y
    X_WB = plant.GetBodyByName("root_link").EvalPoseInWorld(ctx)
    rpy = X_WB.rotation().ToRollPitchYaw()
    assert abs(abs(rpy.yaw_angle()) - math.pi) < 1e-9  # root_link x points backwards
    assert abs(rpy.roll_angle()) < 1e-9 and abs(rpy.pitch_angle()) < 1e-9
    com = plant.CalcCenterOfMassPositionInWorld(ctx)
    assert 0.50 < com[2] < 0.56
    assert abs(com[0]) < 0.02 and abs(com[1]) < 1e-3
    # Hands are well clear of the thighs (lateral distance between frame origins).
    for side, sign in (("l", 1), ("r", -1)):
        hand = plant.GetFrameByName(f"{side}_hand").CalcPoseInWorld(ctx).translation()
        thigh = plant.GetFrameByName(f"{side}_upper_leg").CalcPoseInWorld(ctx).translation()
        assert sign * (hand[1] - thigh[1]) > 0.08


def test_standing_positions_rejects_other_plants():
    empty = MultibodyPlant(0.0)
    with pytest.raises(ModelError, match="finalized"):
        icub_standing_positions(empty)
    empty.Finalize()
    with pytest.raises(ModelError, match="lacks the iCub"):
        icub_standing_positions(empty)


# ----------------------------------------------------------------------------- simulation


def _sphere_bottoms(icub, context):
    """World z of the bottom of every sphere on the ankle bodies, by name."""
    plant, sg = icub.plant, icub.scene_graph
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(context))
    inspector = query.inspector()
    out = {}
    for side in "lr":
        body = plant.GetBodyByName(f"{side}_ankle_2")
        for g in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(g)
            if isinstance(shape, Sphere):
                X_WG = query.GetPoseInWorld(g)
                out[inspector.GetName(g)] = (X_WG, shape.radius())
    return out


def test_sole_spheres_touch_the_ground_when_standing(sim):
    icub, diagram = sim
    context = diagram.CreateDefaultContext()
    plant_ctx = icub.plant.GetMyMutableContextFromRoot(context)
    icub.plant.SetPositions(plant_ctx, icub_standing_positions(icub.plant))
    spheres = _sphere_bottoms(icub, context)
    assert len(spheres) == 8
    for name, (X_WG, radius) in spheres.items():
        assert abs(X_WG.translation()[2] - radius) < 1e-4, name
    # ICUB_SOLE_CONTACT_POINTS are the sphere bottoms, in the sole frames.
    for sole in ICUB_SOLE_FRAMES:
        X_WS = icub.plant.GetFrameByName(sole).CalcPoseInWorld(plant_ctx)
        bottoms = [
            X_WS.inverse() @ (X.translation() - [0, 0, r])
            for n, (X, r) in spheres.items()
            if n.startswith(f"iCub::{sole}") or n.startswith(sole)
        ]
        assert len(bottoms) == 4
        expected = ICUB_SOLE_CONTACT_POINTS[sole]
        for b in bottoms:
            assert np.abs(expected - b).max(axis=1).min() < 1e-9
        # The support polygon is a real foot, not a point: ≥ 0.1 m long, ≥ 0.05 m wide.
        assert np.ptp(expected[:, 0]) > 0.1 and np.ptp(expected[:, 1]) > 0.05


def test_passive_simulation_keeps_both_soles_on_the_ground(sim):
    icub, diagram = sim
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = icub.plant
    plant_ctx = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_ctx, icub_standing_positions(plant))
    plant.get_actuation_input_port().FixValue(plant_ctx, np.zeros(plant.num_actuators()))
    simulator.AdvanceTo(0.1)
    contacts = plant.get_contact_results_output_port().Eval(plant_ctx)
    bodies = set()
    for i in range(contacts.num_point_pair_contacts()):
        info = contacts.point_pair_contact_info(i)
        bodies |= {
            plant.get_body(info.bodyA_index()).name(),
            plant.get_body(info.bodyB_index()).name(),
        }
    assert bodies == {"l_ankle_2", "r_ankle_2", "world"}
    assert contacts.num_point_pair_contacts() == 8
    for sole in ICUB_SOLE_FRAMES:
        z = plant.GetFrameByName(sole).CalcPoseInWorld(plant_ctx).translation()[2]
        assert abs(z) < 2e-3, (sole, z)
    base_z = plant.GetBodyByName("root_link").EvalPoseInWorld(plant_ctx).translation()[2]
    assert 0.5 < base_z < 0.62  # sagging, not fallen


def test_simulation_plant_matches_control_plant(sim, plant):
    icub, _ = sim
    assert icub.plant.time_step() == pytest.approx(1e-3)
    assert icub.plant.num_positions() == plant.num_positions()
    assert icub.plant.num_actuators() == plant.num_actuators()
    q = icub_standing_positions(plant)
    ctx_a, ctx_b = plant.CreateDefaultContext(), icub.plant.CreateDefaultContext()
    plant.SetPositions(ctx_a, q)
    icub.plant.SetPositions(ctx_b, q)
    assert np.allclose(plant.CalcMassMatrix(ctx_a), icub.plant.CalcMassMatrix(ctx_b), atol=0)


def test_simulation_arguments_are_checked():
    for bad in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(InvalidInputError, match=re.escape(repr(bad))):
            add_icub_simulation(DiagramBuilder(), time_step=bad)
    for bad in (0.0, 2.0, float("nan")):
        with pytest.raises(InvalidInputError, match="ground_friction"):
            add_icub_simulation(DiagramBuilder(), ground_friction=bad)


def test_ground_friction_is_the_effective_coefficient():
    from ocra_drake.robots import icub as icub_module

    for mu in (0.3, 0.7, 1.0, 1.5):
        mu_g = icub_module._ground_friction_material(mu)
        mu_r = icub_module.ICUB_ROBOT_FRICTION
        assert 2 * mu_r * mu_g / (mu_r + mu_g) == pytest.approx(mu, rel=1e-12)


def test_add_icub_refuses_a_finalized_plant(plant):
    with pytest.raises(ModelError, match="finalized"):
        add_icub(plant)


def test_missing_model_files_give_a_clear_error(monkeypatch, tmp_path):
    from ocra_drake.robots import icub as icub_module

    missing = tmp_path / "nowhere" / "icub.urdf"
    monkeypatch.setattr(icub_module, "ICUB_URDF", missing)
    with pytest.raises(ModelError, match=re.escape(repr(str(missing)))):
        icub_module.make_icub_control_plant()
    monkeypatch.setattr(icub_module, "ICUB_MODEL_DIR", tmp_path / "nowhere")
    with pytest.raises(ModelError, match="directory"):
        icub_module.add_icub(MultibodyPlant(0.0))

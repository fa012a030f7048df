"""The Drake-ready iCub of ``models/icub/`` and the functions that load it.

The model (``models/icub/icub.urdf``, see ``models/icub/README.md``) is iCub 2.5
(icub-models ``iCubGazeboV2_5``) reduced to 33 rigid bodies: a free-floating
``root_link`` and 32 revolute joints, each with an actuator named like the joint.
Every upstream link that was attached by a fixed joint (sensors, skin patches,
``l_sole``, ``l_hand_dh_frame``...) is a Drake frame of the same name.

Typical use::

    from pydrake.systems.framework import DiagramBuilder
    from ocra_drake.robots.icub import (
        add_icub_simulation, icub_standing_positions, make_icub_control_plant)

    builder = DiagramBuilder()
    sim = add_icub_simulation(builder)          # plant + scene graph + ground
    q0 = icub_standing_positions(sim.plant)     # feet flat on z = 0, facing +x

    control_plant = make_icub_control_plant()   # same model, continuous, no geometry
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.data import models_dir
from ocra_drake.exceptions import InvalidInputError, ModelError
from ocra_drake.robots.generic import add_ground

ICUB_MODEL_DIR: Path = models_dir() / "icub"
"""Directory of the Drake-ready iCub (package data; ``models/icub`` in the repository)."""

ICUB_URDF: Path = ICUB_MODEL_DIR / "icub.urdf"
"""The generated iCub URDF."""

ICUB_PACKAGE_NAME = "ocra_drake_icub"
"""Package name of ``package://ocra_drake_icub/...`` URIs in :data:`ICUB_URDF`."""

ICUB_TASK_FRAMES: tuple[str, ...] = (
    "root_link",
    "torso",
    "chest",
    "neck_1",
    "head",
    "l_hand",
    "r_hand",
    "l_hand_dh_frame",
    "r_hand_dh_frame",
    "l_upper_leg",
    "r_upper_leg",
    "l_foot",
    "r_foot",
    "l_sole",
    "r_sole",
)
"""Frames that task sets commonly name (all exist in the model's plant)."""

ICUB_SOLE_FRAMES: tuple[str, str] = ("l_sole", "r_sole")
"""Sole frames: z up, x forward, origin on the sole plane."""

ICUB_SOLE_CONTACT_POINTS = MappingProxyType(
    {
        # Bottom points [m] of the 4 contact spheres of each sole, in the sole frame
        # (front-left, front-right, back-left, back-right). They lie on the sole plane
        # z = 0. Copied from the sphere positions that models/icub/generate_model.py
        # writes into the URDF; a test checks them against its collision geometry.
        "l_sole": np.array(
            [
                [0.1009, 0.0358, 0.0],
                [0.1129, -0.0334, 0.0],
                [-0.0462, 0.0397, 0.0],
                [-0.0416, -0.0296, 0.0],
            ]
        ),
        "r_sole": np.array(
            [
                [0.1129, 0.0334, 0.0],
                [0.1009, -0.0359, 0.0],
                [-0.0425, 0.0300, 0.0],
                [-0.0462, -0.0397, 0.0],
            ]
        ),
    }
)
"""Point contacts of the simulated soles, per sole frame: ``(4, 3)`` arrays [m]."""

ICUB_CONTACT_APPROXIMATION = "lagged"
"""Discrete contact approximation of :func:`add_icub_simulation`."""

ICUB_ROBOT_FRICTION = 1.0
"""Friction coefficient of the robot's collision geometry (static = dynamic)."""

# The ground is that of ocra_drake.robots.generic (add_ground, GROUND_POINT_STIFFNESS,
# GROUND_DISSIPATION): much stiffer than the robot's spheres, so that the
# combined stiffness is the robot's (2e5 N/m), and the robot's dissipation.

# Standing posture: joint angles [rad]; joints not listed are 0.
_STANDING_JOINTS = {
    **{f"{s}_hip_pitch": 0.25 for s in "lr"},
    **{f"{s}_knee": -0.5 for s in "lr"},
    **{f"{s}_ankle_pitch": -0.25 for s in "lr"},
    **{f"{s}_shoulder_roll": 0.4 for s in "lr"},
    **{f"{s}_elbow": 0.6 for s in "lr"},
}


def _require_model() -> None:
    if not ICUB_MODEL_DIR.is_dir():
        raise ModelError(
            f"iCub model directory {str(ICUB_MODEL_DIR)!r} is missing; it is part of the "
            "ocra_drake repository (regenerate it with 'python models/icub/generate_model.py')"
        )
    for path in (ICUB_URDF, ICUB_MODEL_DIR / "package.xml"):
        if not path.is_file():
            raise ModelError(
                f"iCub model file {str(path)!r} is missing; regenerate it with "
                "'python models/icub/generate_model.py'"
            )


def add_icub(plant: MultibodyPlant, *, parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds the iCub model to ``plant`` (floating base, 32 actuated revolute joints).

    Registers the ``ocra_drake_icub`` package (for the mesh URIs) in the parser's
    package map, then parses :data:`ICUB_URDF`. Geometry is registered only if the
    plant has a SceneGraph.

    Args:
        plant: A plant that is not finalized yet.
        parser: The parser to use (its plant must be ``plant``); a new one if None.

    Returns:
        The model instance of the robot (named ``"iCub"``).

    Raises:
        ModelError: If the model files are missing or the plant is already finalized.
        InvalidInputError: If ``parser`` belongs to another plant.
    """
    _require_model()
    if plant.is_finalized():
        raise ModelError("add_icub: the plant is already finalized; add the iCub before Finalize()")
    if parser is None:
        parser = Parser(plant)
    elif parser.plant() is not plant:
        raise InvalidInputError("add_icub: parser.plant() is not the given plant")
    package_map = parser.package_map()
    if not package_map.Contains(ICUB_PACKAGE_NAME):
        package_map.AddPackageXml(str(ICUB_MODEL_DIR / "package.xml"))
    elif Path(package_map.GetPath(ICUB_PACKAGE_NAME)).resolve() != ICUB_MODEL_DIR.resolve():
        raise ModelError(
            f"package {ICUB_PACKAGE_NAME!r} already maps to "
            f"{package_map.GetPath(ICUB_PACKAGE_NAME)!r}, not {str(ICUB_MODEL_DIR)!r}"
        )
    (instance,) = parser.AddModels(str(ICUB_URDF))
    return instance


def make_icub_control_plant() -> MultibodyPlant:
    """Builds the iCub plant that controllers use as their model.

    Continuous (``time_step = 0``), without SceneGraph (no geometry), finalized. It is
    parsed from the same URDF as :func:`add_icub_simulation`, so the two plants share
    states, inertias, frames, joint damping and actuators.

    Returns:
        The finalized plant: 33 bodies besides the world, nq = 39 (base quaternion
        and position first in the floating joint), nv = 38, 32 actuators.
    """
    plant = MultibodyPlant(time_step=0.0)
    add_icub(plant)
    plant.Finalize()
    return plant


@dataclass(frozen=True)
class IcubSimulation:
    """What :func:`add_icub_simulation` added to a diagram builder.

    Attributes:
        plant: The finalized discrete plant (iCub + ground).
        scene_graph: Its SceneGraph.
        model_instance: The iCub model instance in ``plant``.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model_instance: ModelInstanceIndex


def _ground_friction_material(ground_friction: float) -> float:
    """Ground μ such that Drake's combination 2·μr·μg/(μr+μg) equals ``ground_friction``."""
    mu_r = ICUB_ROBOT_FRICTION
    return ground_friction * mu_r / (2.0 * mu_r - ground_friction)


def add_icub_simulation(
    builder: DiagramBuilder,
    *,
    time_step: float = 1e-3,
    ground_friction: float = 1.0,
    joint_limits: bool = True,
    mass_scale: float = 1.0,
    plant_config: MultibodyPlantConfig | None = None,
) -> IcubSimulation:
    """Adds a simulated iCub standing on a flat ground to ``builder``.

    The plant (with a SceneGraph) uses point contact with the discrete contact
    approximation :data:`ICUB_CONTACT_APPROXIMATION`. The ground is a 20 × 20 × 1 m box
    whose top face is the plane z = 0, plus a thin box for visualization. The plant is
    finalized; its actuation input port takes the 32 joint torques [N·m].

    Args:
        builder: The diagram builder to add the plant and scene graph to.
        time_step: Discrete time step of the plant [s], > 0.
        plant_config: The plant's Drake configuration (time step, contact
            model and approximation, ...); None: ``time_step`` with point contact
            and the lagged approximation. When given, ``time_step`` is not used.
        ground_friction: Effective (robot–ground) Coulomb friction coefficient, static
            and dynamic, in (0, 2). Drake combines the two geometries' coefficients as
            2·μr·μg/(μr+μg); the ground's μg is chosen so that the result is this value
            (the robot's own μr is :data:`ICUB_ROBOT_FRICTION` = 1).
        joint_limits: False removes the joints' position limits from the
            simulated plant (which otherwise stop a joint physically), so that
            a controller's own limit handling can be seen; the model files and
            the control plant keep them.
        mass_scale: Every link's mass and rotational inertia are multiplied by
            this factor, in [0.1, 10], in the simulated plant only (a model
            error for a controller built on :func:`make_icub_control_plant`).
            The centres of mass stay where they are.

    Returns:
        The plant, scene graph and iCub model instance.

    Raises:
        InvalidInputError: If ``time_step``, ``ground_friction`` or ``mass_scale`` is
            out of range.
    """
    if not (math.isfinite(time_step) and time_step > 0.0):
        raise InvalidInputError(f"add_icub_simulation: time_step must be > 0 s, got {time_step!r}")
    if not (math.isfinite(ground_friction) and 0.0 < ground_friction < 2.0 * ICUB_ROBOT_FRICTION):
        raise InvalidInputError(
            f"add_icub_simulation: ground_friction must be in (0, 2), got {ground_friction!r}"
        )
    if not (math.isfinite(mass_scale) and 0.1 <= mass_scale <= 10.0):
        raise InvalidInputError(
            f"add_icub_simulation: mass_scale must be in [0.1, 10], got {mass_scale!r}"
        )
    if plant_config is not None:
        if not (math.isfinite(plant_config.time_step) and plant_config.time_step > 0.0):
            raise InvalidInputError(
                f"add_icub_simulation: plant_config.time_step must be > 0 s (a discrete plant), "
                f"got {plant_config.time_step!r}"
            )
        config = plant_config
    else:
        config = MultibodyPlantConfig(
            time_step=time_step,
            discrete_contact_approximation=ICUB_CONTACT_APPROXIMATION,
            contact_model="point",
        )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    instance = add_icub(plant) if mass_scale == 1.0 else _add_scaled_icub(plant, mass_scale)
    if not joint_limits:
        for index in plant.GetJointIndices(instance):
            joint = plant.get_mutable_joint(index)
            if joint.num_positions() == 1:
                joint.set_position_limits([-np.inf], [np.inf])

    add_ground(plant, friction=_ground_friction_material(ground_friction))
    plant.Finalize()
    return IcubSimulation(plant=plant, scene_graph=scene_graph, model_instance=instance)


def _add_scaled_icub(plant: MultibodyPlant, mass_scale: float) -> ModelInstanceIndex:
    """Adds the iCub with every ``<mass>`` and ``<inertia>`` of its URDF times ``mass_scale``."""
    from lxml import etree

    _require_model()
    root = etree.parse(str(ICUB_URDF)).getroot()
    for mass in root.iter("mass"):
        mass.set("value", repr(float(mass.get("value")) * mass_scale))
    for inertia in root.iter("inertia"):
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if key in inertia.attrib:
                inertia.set(key, repr(float(inertia.get(key)) * mass_scale))
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(ICUB_MODEL_DIR / "package.xml"))
    (instance,) = parser.AddModelsFromString(etree.tostring(root, encoding="unicode"), "urdf")
    return instance


def icub_standing_positions(
    plant: MultibodyPlant, model_instance: ModelInstanceIndex | None = None
) -> np.ndarray:
    """Generalized positions of iCub standing with both feet flat on the ground z = 0.

    Legs: hip_pitch 0.25, knee -0.5, ankle_pitch -0.25 rad (both legs); arms away
    from the body with the forearms forward (shoulder_roll 0.4, elbow 0.6 rad, hands
    ≈ 0.18 m from the sagittal plane); every other joint 0. The base has yaw π
    (``root_link``'s x axis points backwards, so iCub faces world +x); its height puts
    the sole frames at z = 0 (their mean height exactly; the two legs differ by
    ≈ 26 µm) and its x, y put the midpoint of the two sole origins at x = y = 0. The
    centre of mass is then ≈ 0.535 m high, ≈ 2 mm in front of that midpoint.

    Args:
        plant: A finalized plant that contains the iCub (e.g. from
            :func:`add_icub_simulation` or :func:`make_icub_control_plant`).
        model_instance: The iCub instance; if None, the instance of the body
            ``root_link``.

    Returns:
        The full position vector q of ``plant`` (shape ``(plant.num_positions(),)``);
        positions of other models keep their defaults.

    Raises:
        ModelError: If the plant is not finalized or lacks the iCub.
    """
    if not plant.is_finalized():
        raise ModelError("icub_standing_positions: the plant must be finalized")
    try:
        if model_instance is None:
            model_instance = plant.GetBodyByName("root_link").model_instance()
        base = plant.GetBodyByName("root_link", model_instance)
        soles = [plant.GetFrameByName(n, model_instance) for n in ICUB_SOLE_FRAMES]
        joints = {n: plant.GetJointByName(n, model_instance) for n in _STANDING_JOINTS}
    except RuntimeError as err:
        raise ModelError(f"icub_standing_positions: the plant lacks the iCub: {err}") from err
    context = plant.CreateDefaultContext()
    for name, angle in _STANDING_JOINTS.items():
        joints[name].set_angle(context, angle)
    R_WB = RollPitchYaw(0.0, 0.0, math.pi).ToRotationMatrix()
    plant.SetFreeBodyPose(context, base, RigidTransform(R_WB, np.zeros(3)))
    X_WS = [s.CalcPoseInWorld(context) for s in soles]
    for name, X in zip(ICUB_SOLE_FRAMES, X_WS, strict=True):
        if abs(X.rotation().matrix()[2, 2] - 1.0) > 1e-9:
            raise ModelError(f"icub_standing_positions: sole {name!r} is not flat: {X!r}")
    mid = 0.5 * (X_WS[0].translation() + X_WS[1].translation())
    plant.SetFreeBodyPose(context, base, RigidTransform(R_WB, -mid))
    return plant.GetPositions(context)

"""Loads any torque-controlled robot from a URDF, SDFormat or MJCF file, fixed or floating base.

The iCub has its own module (:mod:`ocra_drake.robots.icub`); this one takes a
model file and gives the same two plants:

- :func:`make_control_plant`: what a
  :class:`~ocra_drake.server.WholeBodyController` uses as its model
  (continuous, no SceneGraph, finalized);
- :func:`add_robot_simulation`: the simulated plant in a
  ``DiagramBuilder`` (discrete, with a SceneGraph, optionally a flat ground
  at z = 0), returned as a :class:`RobotSimulation` (plant, scene graph,
  model instance: the fields of
  :class:`~ocra_drake.robots.icub.IcubSimulation`).

Both parse the file with :func:`add_robot`, so for the same arguments their
states [q; ν] have the same layout and the controller's ``estimated_state`` input takes
the simulated plant's state output as it is.

**Base.** The *root body* is the model's one body that is no joint's child
(for a URDF, the link that is no ``<joint>``'s ``<child>``; for the arm of
:mod:`ocra_drake.robots.arm`, ``base_link``). With ``fixed_base=True`` it is
welded to the world at ``base_pose`` (X_WR; identity by default); with
``fixed_base=False`` Drake gives it a floating joint (quaternion first in
q) whose default pose is ``base_pose``. A file that already attaches its
root to the world (a URDF ``<link name="world">`` with a fixed joint, an
SDFormat ``<joint>`` to ``world``) is fixed-base as it is: ``fixed_base``
must then be True and ``base_pose`` None.

**Actuators.** The controller needs one actuator per actuated joint with a
finite effort limit. They come from the file (URDF: a ``<transmission>``
per joint, the limit being the joint's ``<limit effort>``; SDFormat: every
joint with a nonzero ``<limit><effort>``); nothing is added here. A file
with no actuator, an actuator without a finite effort limit, or (unless
``allow_passive_joints``) a moving joint without an actuator is refused
with a :class:`~ocra_drake.exceptions.ModelError` that says what to add.

**Packages.** ``package://NAME/...`` URIs resolve through the parser's
package map, to which :func:`add_robot` adds the nearest ``package.xml`` in
the file's folder or its ancestors (up to 4 levels); without one, the
file's folder itself under its own name (``package://<folder>/``, the usual
layout of a ROS description package); and the ``packages`` given
(name → folder).

Typical use (a fixed-base arm)::

    builder = DiagramBuilder()
    sim = add_robot_simulation(builder, "models/arm/arm.urdf", fixed_base=True)
    control_plant = make_control_plant("models/arm/arm.urdf", fixed_base=True)
    wbc = builder.AddSystem(WholeBodyController(plant=control_plant, taskset=...))
    builder.Connect(sim.plant.get_state_output_port(sim.model_instance),
                    wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"),
                    sim.plant.get_actuation_input_port(sim.model_instance))
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from ocra_drake.exceptions import InvalidInputError, ModelError

#: Discrete contact approximation of :func:`add_robot_simulation` (as the iCub's).
CONTACT_APPROXIMATION = "lagged"

#: Ground point-contact stiffness, N/m, and Hunt–Crossley dissipation, s/m (as the iCub's).
GROUND_POINT_STIFFNESS = 1.0e8
GROUND_DISSIPATION = 10.0

#: How many folders above the model file :func:`add_robot` looks for a ``package.xml``.
PACKAGE_XML_SEARCH_DEPTH = 4


@dataclass(frozen=True)
class RobotSimulation:
    """What :func:`add_robot_simulation` added to a diagram builder.

    The first three fields are those of :class:`~ocra_drake.robots.icub.IcubSimulation`.

    Attributes:
        plant: The finalized discrete plant (the robot, and the ground if asked for).
        scene_graph: Its SceneGraph.
        model_instance: The robot's model instance in ``plant``.
        root_body: Name of the robot's root body (welded to the world or floating).
        fixed_base: Whether the root body is welded to the world.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model_instance: ModelInstanceIndex
    root_body: str
    fixed_base: bool


def _model_path(path: str | os.PathLike) -> Path:
    try:
        file = Path(os.fspath(path))
    except TypeError:
        raise InvalidInputError(f"robot model path={path!r}: expected a file path") from None
    if not file.is_file():
        raise ModelError(f"robot model file {str(file)!r} does not exist")
    return file.resolve()


def _check_base_pose(base_pose) -> RigidTransform | None:
    if base_pose is None or isinstance(base_pose, RigidTransform):
        return base_pose
    raise InvalidInputError(
        f"base_pose={base_pose!r}: expected a pydrake.math.RigidTransform (X_WR) or None"
    )


def _add_package(package_map, name: str, folder: Path) -> None:
    """Adds ``name`` → ``folder``; refuses a name already mapped elsewhere."""
    if package_map.Contains(name):
        if Path(package_map.GetPath(name)).resolve() != folder.resolve():
            raise ModelError(
                f"package {name!r} already maps to {package_map.GetPath(name)!r}, "
                f"not {str(folder)!r}"
            )
        return
    package_map.Add(name, str(folder))


def register_packages(
    parser: Parser, file: str | os.PathLike, packages: Mapping[str, str | os.PathLike] = ()
) -> None:
    """Adds the packages a model file may name to ``parser``'s package map.

    The nearest ``package.xml`` in the file's folder or its
    :data:`PACKAGE_XML_SEARCH_DEPTH` ancestors, else the file's folder under its
    own name (when that name is free), then ``packages``.

    Raises:
        ModelError: If a package name is already mapped to another folder, or a
            folder of ``packages`` does not exist.
    """
    package_map = parser.package_map()
    folder = Path(file).resolve().parent
    for candidate in [folder, *folder.parents][: PACKAGE_XML_SEARCH_DEPTH + 1]:
        xml = candidate / "package.xml"
        if xml.is_file():
            try:
                package_map.AddPackageXml(str(xml))
            except RuntimeError as err:
                raise ModelError(f"cannot register {str(xml)!r}: {err}") from None
            break
    else:
        if not package_map.Contains(folder.name):
            package_map.Add(folder.name, str(folder))
    for name, path in dict(packages).items():
        where = Path(os.fspath(path))
        if not where.is_dir():
            raise ModelError(f"packages[{name!r}] = {str(where)!r} is not a folder")
        _add_package(package_map, name, where)


def find_root_body(plant: MultibodyPlant, model_instance: ModelInstanceIndex):
    """The root body of a parsed model, before ``Finalize``, and how it is attached.

    Returns:
        ``(body, attached)``: the model's one body that is no joint's child, or,
        when the file itself attaches the model to the world, the child of that
        joint; ``attached`` is that joint (None when the file leaves the root free).

    Raises:
        ModelError: If the model has no body, several free roots (several
            kinematic trees) or several joints to the world.
    """
    bodies = list(plant.GetBodyIndices(model_instance))
    if not bodies:
        raise ModelError("the model file has no body (link)")
    world = plant.world_body().index()
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(model_instance)]
    to_world = [j for j in joints if j.parent_body().index() == world]
    if len(to_world) > 1:
        names = [j.name() for j in to_world]
        raise ModelError(f"the model attaches several bodies to the world: joints {names!r}")
    if to_world:
        return to_world[0].child_body(), to_world[0]
    children = {j.child_body().index() for j in joints}
    roots = [plant.get_body(b) for b in bodies if b not in children]
    if len(roots) != 1:
        names = [b.name() for b in roots]
        raise ModelError(
            f"the model has {len(roots)} root bodies {names!r} (bodies that are no joint's "
            "child); give a file with one kinematic tree"
        )
    return roots[0], None


def _check_actuators(plant: MultibodyPlant, instance, file: Path, allow_passive: bool) -> None:
    # GetJointActuatorIndices(instance) is empty before Finalize: filter all of them.
    actuators = [
        plant.get_joint_actuator(a)
        for a in plant.GetJointActuatorIndices()
        if plant.get_joint_actuator(a).model_instance() == instance
    ]
    where = f"robot model {str(file)!r}"
    if not actuators:
        raise ModelError(
            f"{where} declares no actuator; the controller needs one per actuated joint with "
            'a finite effort limit: in a URDF, add <transmission type="SimpleTransmission">'
            '<joint name="J"/><actuator name="J"/></transmission> for each joint J and give '
            'the joint <limit effort="..."/> (N or N·m, > 0); in SDFormat, give each joint '
            "a <limit><effort> > 0"
        )
    unlimited = [
        (a.name(), a.effort_limit())
        for a in actuators
        if not (math.isfinite(a.effort_limit()) and a.effort_limit() > 0)
    ]
    if unlimited:
        raise ModelError(
            f"{where}: actuators without a finite effort limit > 0 (name, limit): "
            f"{unlimited!r}; give each joint a finite effort limit (N or N·m): "
            '<limit effort="..."/> in a URDF, <limit><effort> in SDFormat'
        )
    actuated = {a.joint().index() for a in actuators}
    passive = [
        plant.get_joint(j).name()
        for j in plant.GetJointIndices(instance)
        if plant.get_joint(j).num_velocities() > 0 and j not in actuated
    ]
    if passive and not allow_passive:
        raise ModelError(
            f"{where}: joints without an actuator: {passive!r}; add a <transmission> (URDF; "
            "Drake also skips one whose joint has effort 0) or a nonzero <limit><effort> "
            "(SDFormat) for each, or pass allow_passive_joints=True to control them as "
            "passive joints"
        )


def add_robot(
    plant: MultibodyPlant,
    path: str | os.PathLike,
    *,
    fixed_base: bool,
    base_pose: RigidTransform | None = None,
    packages: Mapping[str, str | os.PathLike] = (),
    allow_passive_joints: bool = False,
    parser: Parser | None = None,
) -> ModelInstanceIndex:
    """Parses one robot into ``plant`` and fixes or frees its root body.

    Args:
        plant: A plant that is not finalized yet.
        path: The model file (``.urdf``, ``.sdf``, MJCF ``.xml``: what Drake's
            ``Parser.AddModels`` reads), holding exactly one model.
        fixed_base: True welds the root body to the world at ``base_pose``; False
            leaves it floating (Drake adds a quaternion floating joint at
            ``Finalize``) with ``base_pose`` as its default pose.
        base_pose: X_WR, the root body's pose in the world; None for the identity
            (or the file's own attachment to the world, if it has one).
        packages: Extra packages, name → folder, for ``package://`` URIs.
        allow_passive_joints: Accept moving joints without an actuator.
        parser: The parser to use (its plant must be ``plant``); a new one if None.

    Returns:
        The robot's model instance.

    Raises:
        ModelError: If the file is missing, cannot be parsed, holds no or several
            models or several kinematic trees, attaches itself to the world while
            ``fixed_base`` is False (or ``base_pose`` is given), or lacks actuators
            (see the module docstring); or if the plant is already finalized.
        InvalidInputError: If ``base_pose`` is not a RigidTransform or ``parser``
            belongs to another plant.
    """
    file = _model_path(path)
    base_pose = _check_base_pose(base_pose)
    if plant.is_finalized():
        raise ModelError(
            "add_robot: the plant is already finalized; add the robot before Finalize()"
        )
    if parser is None:
        parser = Parser(plant)
    elif parser.plant() is not plant:
        raise InvalidInputError("add_robot: parser.plant() is not the given plant")
    register_packages(parser, file, packages)
    try:
        instances = parser.AddModels(str(file))
    except RuntimeError as err:
        raise ModelError(f"cannot parse robot model {str(file)!r}: {err}") from None
    if len(instances) != 1:
        raise ModelError(
            f"robot model {str(file)!r} holds {len(instances)} models; give a file with one robot"
        )
    (instance,) = instances
    root, attached = find_root_body(plant, instance)
    if attached is not None:
        where = (
            f"robot model {str(file)!r} attaches its root body {root.name()!r} to the world "
            f"itself (joint {attached.name()!r}, {attached.type_name()})"
        )
        if attached.num_velocities() > 0:
            raise ModelError(
                f"{where}: remove that joint to load the model with a fixed or floating base"
            )
        if not fixed_base or base_pose is not None:
            raise ModelError(
                f"{where}: load it with fixed_base=True and base_pose=None (got "
                f"fixed_base={fixed_base!r}, base_pose={base_pose!r}), or remove that joint"
            )
    elif fixed_base:
        X_WR = RigidTransform() if base_pose is None else base_pose
        plant.WeldFrames(plant.world_frame(), root.body_frame(), X_WR)
    elif base_pose is not None:
        plant.SetDefaultFloatingBaseBodyPose(root, base_pose)
    _check_actuators(plant, instance, file, allow_passive_joints)
    return instance


def make_control_plant(
    path: str | os.PathLike,
    *,
    fixed_base: bool,
    base_pose: RigidTransform | None = None,
    packages: Mapping[str, str | os.PathLike] = (),
    allow_passive_joints: bool = False,
) -> MultibodyPlant:
    """The plant that controllers use as the model of the robot in ``path``.

    Continuous (``time_step = 0``), without SceneGraph (no geometry), finalized;
    parsed by :func:`add_robot` with the same arguments as
    :func:`add_robot_simulation`, so the two share states, inertias, frames,
    joint damping and actuators.

    Args:
        path, fixed_base, base_pose, packages, allow_passive_joints: As for
            :func:`add_robot`.

    Returns:
        The finalized plant.

    Raises:
        ModelError, InvalidInputError: As :func:`add_robot`.
    """
    plant = MultibodyPlant(time_step=0.0)
    add_robot(
        plant,
        path,
        fixed_base=fixed_base,
        base_pose=base_pose,
        packages=packages,
        allow_passive_joints=allow_passive_joints,
    )
    plant.Finalize()
    return plant


def add_ground(plant: MultibodyPlant, *, friction: float = 1.0) -> None:
    """Adds a flat ground whose top face is z = 0 to an unfinalized plant with a SceneGraph.

    A 20 × 20 × 1 m box (collision) and a thin 6 × 6 m box (visual), on the world body.

    Args:
        plant: The plant.
        friction: The ground's Coulomb friction coefficient (static = dynamic), > 0;
            Drake combines it with each robot geometry's μr as 2·μr·μg/(μr+μg).

    Raises:
        InvalidInputError: If ``friction`` is not finite and > 0.
    """
    if not (math.isfinite(friction) and friction > 0.0):
        raise InvalidInputError(f"add_ground: friction must be > 0, got {friction!r}")
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=GROUND_DISSIPATION,
        point_stiffness=GROUND_POINT_STIFFNESS,
        friction=CoulombFriction(friction, friction),
        properties=props,
    )
    world = plant.world_body()
    # A thick box rather than a HalfSpace: same contact for the robot, and no
    # warning from Drake about half-spaces and deformable contact.
    plant.RegisterCollisionGeometry(
        world, RigidTransform([0.0, 0.0, -0.5]), Box(20.0, 20.0, 1.0), "ground", props
    )
    plant.RegisterVisualGeometry(
        world,
        RigidTransform([0.0, 0.0, -0.005]),
        Box(6.0, 6.0, 0.01),
        "ground_visual",
        np.array([0.55, 0.6, 0.65, 1.0]),
    )


def add_robot_simulation(
    builder: DiagramBuilder,
    path: str | os.PathLike,
    *,
    fixed_base: bool,
    time_step: float = 1e-3,
    ground: bool = True,
    base_pose: RigidTransform | None = None,
    ground_friction: float = 1.0,
    joint_limits: bool = True,
    packages: Mapping[str, str | os.PathLike] = (),
    allow_passive_joints: bool = False,
    plant_config: MultibodyPlantConfig | None = None,
) -> RobotSimulation:
    """Adds the simulated robot of ``path`` (and a flat ground) to ``builder``.

    The plant has a SceneGraph and uses point contact with the discrete
    approximation :data:`CONTACT_APPROXIMATION`; it is finalized, and its
    actuation input port takes the actuators' efforts (N·m or N) in actuator
    order, the controller's ``actuation`` order.

    Args:
        builder: The diagram builder to add the plant and scene graph to.
        path, fixed_base, base_pose, packages, allow_passive_joints: As for
            :func:`add_robot`; give the same to :func:`make_control_plant`.
        time_step: Discrete time step of the plant, s, > 0.
        plant_config: The plant's Drake configuration (time step, contact
            model and approximation, ...); None: ``time_step`` with point contact
            and the lagged approximation. When given, ``time_step`` is not used.
        ground: Add a ground box with its top face at z = 0 (:func:`add_ground`).
            Collisions between the ground and bodies welded to the world are
            filtered by Drake (a fixed base standing on it does not collide).
        ground_friction: The ground's friction coefficient (:func:`add_ground`).
        joint_limits: False removes the joints' position limits from the
            simulated plant only (see ``add_icub_simulation``).

    Returns:
        The plant, scene graph, model instance, root body name and base kind.

    Raises:
        InvalidInputError: If ``time_step`` or ``ground_friction`` is out of range.
        ModelError: As :func:`add_robot`.
    """
    if not (isinstance(time_step, (int, float)) and math.isfinite(time_step) and time_step > 0):
        raise InvalidInputError(f"add_robot_simulation: time_step must be > 0 s, got {time_step!r}")
    if not (math.isfinite(ground_friction) and ground_friction > 0.0):
        raise InvalidInputError(
            f"add_robot_simulation: ground_friction must be > 0, got {ground_friction!r}"
        )
    if plant_config is not None:
        if not (math.isfinite(plant_config.time_step) and plant_config.time_step > 0.0):
            raise InvalidInputError(
                f"add_robot_simulation: plant_config.time_step must be > 0 s (a discrete plant), "
                f"got {plant_config.time_step!r}"
            )
        config = plant_config
    else:
        config = MultibodyPlantConfig(
            time_step=float(time_step),
            discrete_contact_approximation=CONTACT_APPROXIMATION,
            contact_model="point",
        )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    instance = add_robot(
        plant,
        path,
        fixed_base=fixed_base,
        base_pose=base_pose,
        packages=packages,
        allow_passive_joints=allow_passive_joints,
    )
    root, _ = find_root_body(plant, instance)
    if not joint_limits:
        for index in plant.GetJointIndices(instance):
            joint = plant.get_mutable_joint(index)
            if joint.num_positions() == 1:
                joint.set_position_limits([-np.inf], [np.inf])
    if ground:
        add_ground(plant, friction=ground_friction)
    plant.Finalize()
    return RobotSimulation(
        plant=plant,
        scene_graph=scene_graph,
        model_instance=instance,
        root_body=root.name(),
        fixed_base=fixed_base,
    )

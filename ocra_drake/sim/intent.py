"""What the controller wants, drawn in Meshcat beside the robot (``--meshcat``, ``--html``).

:class:`IntentMarkers` draws, under ``/intent``:

- ``targets/<task>``: each position-like task's target (a green sphere: CoM, Cartesian;
  a triad for a Pose task's target frame) and ``current/<task>`` its current value (a
  blue sphere, or a triad);
- ``com`` (an orange sphere) and ``com_ground`` (its ground projection, a flat disc);
- ``support``: the support polygon of the active contacts (translucent red on the
  ground, outlined; drawn at the start: a recording keeps that one);

and the camera looks at the robot from the front-left, :data:`CAMERA_DISTANCE` robot
heights away.

:func:`contact_force_params` scales Drake's contact-force arrows to
:data:`CONTACT_FORCE_N_PER_CM` (Drake's default draws a standing robot's forces metres
long). The markers move in the recording too (``time_in_recording``), at every
:meth:`IntentMarkers.update` (the simulation loop calls it every 50 ms of simulated time).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.meshcat import ContactVisualizerParams

from ocra_drake.exceptions import InvalidInputError

#: The contact-force arrows' scale, N per cm of arrow.
CONTACT_FORCE_N_PER_CM = 10.0
#: The camera's distance from the robot's CoM, robot heights (twice the CoM height).
CAMERA_DISTANCE = 1.25
#: Where the markers live in the Meshcat scene tree.
PREFIX = "/intent"

_TARGET = Rgba(0.1, 0.8, 0.2, 0.9)
_CURRENT = Rgba(0.2, 0.4, 1.0, 0.9)
_COM = Rgba(1.0, 0.5, 0.0, 1.0)
_SUPPORT = Rgba(0.9, 0.1, 0.1, 1.0)


def contact_force_params() -> ContactVisualizerParams:
    """Drake's contact visualizer parameters with forces at :data:`CONTACT_FORCE_N_PER_CM`."""
    params = ContactVisualizerParams()
    params.newtons_per_meter = CONTACT_FORCE_N_PER_CM * 100.0
    params.newton_meters_per_meter = CONTACT_FORCE_N_PER_CM * 10.0
    params.radius = 0.004
    return params


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """The (k, 2) counter-clockwise convex hull of (n, 2) points (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points)[:, :2]})
    if len(pts) <= 2:
        return np.array(pts).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


class IntentMarkers:
    """Draws the tasks' targets and current values, the CoM, its ground projection and the
    support polygon in Meshcat, and frames the camera on the robot.

    Args:
        meshcat: The Meshcat instance of the run.
        diagram: The simulation Diagram.
        plant: The simulated plant (in ``diagram``).
        instance: The robot's model instance in ``plant``.
        controller: The :class:`~ocra_drake.server.WholeBodyController` (in ``diagram``).

    Attributes:
        paths: The Meshcat paths drawn (task markers included).
    """

    def __init__(self, *, meshcat, diagram, plant, instance, controller):
        from ocra_drake.references import task_reference_kind
        from ocra_drake.tasks.com import ComTask

        self.meshcat = meshcat
        self.diagram = diagram
        self.plant = plant
        self.instance = instance
        self.controller = controller
        self.paths: list[str] = []
        #: task name → (kind, frame name or None (CoM), p_FP).
        self._tasks = {}
        for name, task in controller.tasks.items():
            try:
                kind = task_reference_kind(task)
            except InvalidInputError:  # no pose-like reference (posture, momentum): none
                continue
            if kind not in ("position", "pose"):
                continue
            config = task.config
            frame = None if isinstance(task, ComTask) else getattr(config, "frame", None)
            if frame is None and not isinstance(task, ComTask):
                continue
            p_FP = np.asarray(getattr(config, "p_FP", (0.0, 0.0, 0.0)), dtype=float)
            self._tasks[name] = (kind, frame, p_FP)
        self._draw_objects()

    def _set(self, path: str, shape, rgba) -> None:
        self.meshcat.SetObject(path, shape, rgba)
        self.paths.append(path)

    def _triad(self, path: str, rgba, length=0.06, radius=0.004) -> None:
        """Three cylinders along x, y, z (red, green, blue tinted by ``rgba``'s alpha)."""
        colors = (Rgba(1, 0, 0, rgba.a()), Rgba(0, 1, 0, rgba.a()), Rgba(0, 0, 1, rgba.a()))
        rotations = (
            RotationMatrix.MakeYRotation(np.pi / 2),
            RotationMatrix.MakeXRotation(-np.pi / 2),
            RotationMatrix(),
        )
        for axis, color, R in zip("xyz", colors, rotations, strict=True):
            child = f"{path}/{axis}"
            self.meshcat.SetObject(child, Cylinder(radius, length), color)
            self.meshcat.SetTransform(child, RigidTransform(R, R @ [0.0, 0.0, length / 2]))
        self.paths.append(path)

    def _draw_objects(self) -> None:
        for name, (kind, _, _) in self._tasks.items():
            if kind == "pose":
                self._triad(f"{PREFIX}/targets/{name}", _TARGET)
                self._triad(f"{PREFIX}/current/{name}", _CURRENT, length=0.04)
            else:
                self._set(f"{PREFIX}/targets/{name}", Sphere(0.025), _TARGET)
                self._set(f"{PREFIX}/current/{name}", Sphere(0.012), _CURRENT)
        self._set(f"{PREFIX}/com", Sphere(0.025), _COM)
        self._set(f"{PREFIX}/com_ground", Cylinder(0.03, 0.004), _COM)

    def _contact_points(self, root_context) -> np.ndarray:
        """(n, 3) world positions of the active contacts' points."""
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        points = []
        for contact in self.controller.contacts.values():
            sub = contact.GetMyContextFromRoot(root_context)
            if hasattr(contact, "is_active") and not contact.is_active(sub):
                continue
            config = contact.config
            frame = self.plant.GetFrameByName(config.frame, self.instance)
            X = frame.CalcPoseInWorld(plant_context)
            p_FC = np.asarray(config.p_FC, dtype=float)
            offsets = [p_FC]
            if hasattr(config, "length") and hasattr(config, "width"):  # a planar contact
                q = getattr(config, "quaternion_FC", None)
                R_FC = RotationMatrix() if q is None else RotationMatrix(Quaternion(q))
                half = np.array([config.length, config.width]) / 2
                offsets = [
                    p_FC + R_FC @ np.array([sx * half[0], sy * half[1], 0.0])
                    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))
                ]
            points += [X @ p for p in offsets]
        return np.array(points).reshape(-1, 3)

    def frame_camera(self, root_context) -> None:
        """Points the camera at the robot's CoM from the front-left, at
        :data:`CAMERA_DISTANCE` robot heights (iCub: about 1.3 m), so that the robot fills
        about half of the view's height."""
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        com = self.plant.CalcCenterOfMassPositionInWorld(plant_context, [self.instance])
        height = max(0.3, 2.0 * float(com[2]))
        direction = np.array([1.0, 0.6, 0.35])
        camera = com + CAMERA_DISTANCE * height * direction / np.linalg.norm(direction)
        self.meshcat.SetCameraPose(camera, com)

    def draw_support(self, root_context) -> None:
        """The support polygon of the active contacts, filled and outlined on the ground."""
        points = self._contact_points(root_context)
        path = f"{PREFIX}/support"
        if len(points) < 3:
            if self.meshcat.HasPath(path):
                self.meshcat.Delete(path)
            return
        hull = convex_hull_xy(points)
        # A translucent filled polygon (a fan of triangles) just above the ground, and its
        # outline: WebGL draws lines one pixel wide whatever their width.
        vertices = np.vstack([hull.T, np.full(len(hull), 0.003)])
        faces = np.array([[0, i, i + 1] for i in range(1, len(hull) - 1)]).T
        self.meshcat.SetTriangleMesh(path, vertices, faces, Rgba(0.9, 0.1, 0.1, 0.35))
        closed = np.vstack([hull, hull[:1]])
        outline = np.vstack([closed.T, np.full(len(closed), 0.004)])
        self.meshcat.SetLine(f"{path}/outline", outline, 3.0, _SUPPORT)
        if path not in self.paths:
            self.paths.append(path)

    def update(self, root_context) -> None:
        """Moves the markers to this Context's values (and in the recording at its time)."""
        t = root_context.get_time()
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        recording = {"time_in_recording": t}
        com = self.plant.CalcCenterOfMassPositionInWorld(plant_context, [self.instance])
        self.meshcat.SetTransform(f"{PREFIX}/com", RigidTransform(com), **recording)
        ground = RigidTransform([com[0], com[1], 0.001])
        self.meshcat.SetTransform(f"{PREFIX}/com_ground", ground, **recording)
        for name, (kind, frame, p_FP) in self._tasks.items():
            task = self.controller.tasks[name]
            reference = task.reference(task.GetMyContextFromRoot(root_context))
            if frame is None:
                current = RigidTransform(com)
            else:
                X = self.plant.GetFrameByName(frame, self.instance).CalcPoseInWorld(plant_context)
                current = X @ RigidTransform(p_FP)
            if kind == "pose":
                q = np.asarray(reference[3:7], dtype=float)
                target = RigidTransform(Quaternion(q / np.linalg.norm(q)), reference[:3])
            else:
                p = np.asarray(reference[:3], dtype=float)
                p = np.where(np.isfinite(p), p, current.translation())  # axes not prescribed
                target = RigidTransform(p)
                current = RigidTransform(current.translation())
            self.meshcat.SetTransform(f"{PREFIX}/targets/{name}", target, **recording)
            self.meshcat.SetTransform(f"{PREFIX}/current/{name}", current, **recording)

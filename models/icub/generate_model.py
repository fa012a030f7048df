"""Regenerate the Drake-ready iCub of ``models/icub/`` from the installed icub-models.

Run from anywhere (the output always goes next to this script)::

    python models/icub/generate_model.py              # URDF, meshes, package.xml, README table
    python models/icub/generate_model.py --no-meshes  # skip the (slower) mesh conversion

Requirements: ``icub-models`` (the source model), ``lxml``, ``numpy`` and, for the
meshes only, ``fast-simplification`` (``pip install .[models]``).

What it does, starting from ``icub_models.get_model_file("iCubGazeboV2_5")``:

* every link attached by a ``fixed`` joint is removed from the kinematic tree and
  replaced by a Drake ``<frame>`` element on the nearest remaining ancestor link, with
  the composed fixed transform; a fixed child that has mass (the six F/T-sensor
  splits: ``*_hip_3``, ``*_upper_arm``, ``*_foot``) is lumped into that ancestor
  (mass, centre of mass and rotational inertia combined exactly) and its visual is
  moved there;
* revolute joints keep their position limits and their damping, get the velocity
  limits of :data:`VELOCITY_LIMITS` (upstream's for the legs; the iCub 2.5 simulator's
  control-board limit, 100 deg/s, for the upper body, where upstream has a 50000 rad/s
  placeholder) and an actuator (URDF ``<transmission>``, actuator named like the joint)
  whose effort limit is the real iCub value of :data:`EFFORT_LIMITS` (upstream uses a
  50000 placeholder for the whole upper body);
* the Gazebo ``<gazebo>``/``<sensor>`` elements and all upstream collision meshes
  are dropped; contact geometry is 4 corner spheres under each sole plus coarse
  primitives (capsules, boxes, a sphere) on the other major links, fitted to the
  link meshes, all with Drake proximity properties and with self-collisions filtered;
* the visual STL meshes (millimetres, scale 0.001) are decimated and written as
  OBJ files in ``meshes/``, referenced as ``package://ocra_drake_icub/meshes/*.obj``
  (``package.xml`` declares the package), keeping upstream origins and scale;
* the effort-limit and velocity-limit tables of ``README.md`` (between the
  ``EFFORT_TABLE`` and ``VELOCITY_TABLE`` markers) are rewritten from
  :data:`EFFORT_LIMITS` and :data:`VELOCITY_LIMITS`.

The output is deterministic: numbers are written with 15 significant digits and the
mesh decimation is deterministic for a given input.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

HERE = Path(__file__).resolve().parent
UPSTREAM_MODEL = "iCubGazeboV2_5"
PACKAGE_NAME = "ocra_drake_icub"
DRAKE_NS = "http://drake.mit.edu"

# ---------------------------------------------------------------------------------------
# Effort limits [N·m], one per revolute joint, with their source. README.md's table is
# generated from this dict; tests check the URDF against that table.
# ---------------------------------------------------------------------------------------
SOURCES = {
    "SEA": (
        "upstream `iCubGazeboV2_5` value: peak (stall) effort of the iCub 2.5 series-elastic "
        "legs published by IIT in "
        "[robotology/community#256](https://github.com/robotology/community/issues/256)"
    ),
    "UPMC": (
        "`<limit effort>` of the same joint in the UPMC iCub URDF shipped with icub-models "
        "3.2.0 (`iCubGenova03/model.urdf`, also `iCubLisboa01`, `iCubNancy01`; originally "
        "robotology/icub-models-generator `data/urdf_paris/icub/icub.xml`)"
    ),
}


@dataclass(frozen=True)
class EffortLimit:
    """Effort limit of one joint.

    Attributes:
        value: Limit [N·m], applied symmetrically (±value).
        source: Key of :data:`SOURCES` that the value comes from.
        note: Extra remark (Markdown), may be empty.
    """

    value: float
    source: str
    note: str = ""


def _legs() -> dict[str, EffortLimit]:
    out: dict[str, EffortLimit] = {}
    for side in ("l", "r"):
        out[f"{side}_hip_pitch"] = EffortLimit(55.5, "SEA", "nominal (continuous): 25.4")
        for j in ("hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"):
            out[f"{side}_{j}"] = EffortLimit(37.0, "SEA", "nominal (continuous): 16.9")
    return out


def _upper_body() -> dict[str, EffortLimit]:
    out = {
        "torso_pitch": EffortLimit(36.0, "UPMC"),
        "torso_roll": EffortLimit(80.0, "UPMC"),
        "torso_yaw": EffortLimit(80.0, "UPMC"),
        "neck_pitch": EffortLimit(20.0, "UPMC"),
        "neck_roll": EffortLimit(20.0, "UPMC"),
        "neck_yaw": EffortLimit(20.0, "UPMC"),
    }
    arm = {
        "shoulder_pitch": (84.0, "probably optimistic, see below"),
        "shoulder_roll": (84.0, "probably optimistic, see below"),
        "shoulder_yaw": (34.0, ""),
        "elbow": (20.0, ""),
        "wrist_prosup": (0.45, ""),
        "wrist_pitch": (0.65, ""),
        "wrist_yaw": (0.65, ""),
    }
    for side in ("l", "r"):
        for j, (v, note) in arm.items():
            out[f"{side}_{j}"] = EffortLimit(v, "UPMC", note)
    return out


EFFORT_LIMITS: dict[str, EffortLimit] = {**_legs(), **_upper_body()}

# ---------------------------------------------------------------------------------------
# Velocity limits [rad/s], one per revolute joint, with their source. README.md's table is
# generated from this dict; "upstream" values are checked against the upstream URDF.
# ---------------------------------------------------------------------------------------
VELOCITY_SOURCES = {
    "upstream": "upstream `iCubGazeboV2_5` `<limit velocity>` (kept)",
    "GAZEBO": (
        "`jntVelMax 100.0` (deg/s) of the `[LIMITS]` group of the iCub 2.5 simulator's "
        "control boards, robotology/icub-models-generator "
        "`simmechanics/data/icub2_5/conf/gazebo_icub_{torso,head_without_eyes,"
        "left_arm_no_hand_for_no_hand_model,right_arm_no_hand_for_no_hand_model}.ini`; "
        "upstream's URDF has a 50000 rad/s placeholder here"
    ),
}


@dataclass(frozen=True)
class VelocityLimit:
    """Velocity limit of one joint.

    Attributes:
        value: Limit [rad/s], applied symmetrically (±value).
        source: Key of :data:`VELOCITY_SOURCES` that the value comes from.
        note: Extra remark (Markdown), may be empty.
    """

    value: float
    source: str
    note: str = ""


#: The iCub 2.5 simulator's upper-body joint velocity limit, 100 deg/s [rad/s].
UPPER_BODY_VELOCITY = math.radians(100.0)


def _leg_velocities() -> dict[str, VelocityLimit]:
    out: dict[str, VelocityLimit] = {}
    for side in ("l", "r"):
        out[f"{side}_hip_pitch"] = VelocityLimit(5.1, "upstream")
        for j in ("hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"):
            out[f"{side}_{j}"] = VelocityLimit(7.64, "upstream")
    return out


def _upper_body_velocities() -> dict[str, VelocityLimit]:
    names = [f"torso_{j}" for j in ("pitch", "roll", "yaw")]
    names += [f"neck_{j}" for j in ("pitch", "roll", "yaw")]
    arm = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")
    arm += ("wrist_prosup", "wrist_pitch", "wrist_yaw")
    names += [f"{side}_{j}" for side in ("l", "r") for j in arm]
    return {name: VelocityLimit(UPPER_BODY_VELOCITY, "GAZEBO", "100 deg/s") for name in names}


VELOCITY_LIMITS: dict[str, VelocityLimit] = {**_leg_velocities(), **_upper_body_velocities()}

# ---------------------------------------------------------------------------------------
# Contact parameters (see README.md, "Contact geometry").
# ---------------------------------------------------------------------------------------
MU = 1.0  # static = dynamic friction of every robot collision geometry
POINT_STIFFNESS = 2.0e5  # [N/m] per contact point
HC_DISSIPATION = 10.0  # [s/m] Hunt–Crossley dissipation
SOLE_SPHERE_RADIUS = 0.005  # [m]
SOLE_BOTTOM_LAYER = 0.002  # [m] mesh vertices this close to the mesh bottom form the footprint

# Added frames (not links upstream). "torso" follows the UPMC iCub (iCubGenova03)
# convention: chest orientation, origin at the neck_pitch joint (top of the torso chain).
EXTRA_FRAMES = {"torso": ("chest", "neck_pitch")}

# Which coarse primitive each link carries (body-frame fit to its visual meshes).
CAPSULE_LINKS = [
    f"{s}_{n}" for s in ("l", "r") for n in ("upper_leg", "lower_leg", "shoulder_3", "forearm")
] + ["l_hand", "r_hand"]
BOX_LINKS = ["root_link", "chest"]
SPHERE_LINKS = ["head"]


# ---------------------------------------------------------------------------------------
# Small rigid-transform helpers (4x4 homogeneous matrices).
# ---------------------------------------------------------------------------------------
def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Rotation matrix to URDF roll-pitch-yaw [rad] (inverse of :func:`rpy_to_matrix`)."""
    sp = -R[2, 0]
    cp = math.hypot(R[0, 0], R[1, 0])
    p = math.atan2(sp, cp)
    if cp > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in roll
        y = 0.0
        r = math.atan2(R[0, 1], R[1, 1]) if sp > 0 else math.atan2(-R[0, 1], R[1, 1])
    if np.abs(rpy_to_matrix((r, p, y)) - R).max() > 1e-12:
        raise RuntimeError(f"rpy conversion failed for {R!r}")
    return r, p, y


def parse_vec(text: str | None, default: str = "0 0 0") -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def origin_to_X(origin) -> np.ndarray:
    X = np.eye(4)
    if origin is not None:
        X[:3, :3] = rpy_to_matrix(parse_vec(origin.get("rpy")))
        X[:3, 3] = parse_vec(origin.get("xyz"))
    return X


def fmt(x: float) -> str:
    """A float written deterministically with 15 significant digits."""
    x = float(x)
    if abs(x) < 1e-15:
        return "0"
    s = f"{x:.15g}"
    return "0" if s in ("-0", "0") else s


def fmt_vec(v) -> str:
    return " ".join(fmt(x) for x in v)


def set_origin(elem, X: np.ndarray) -> None:
    etree.SubElement(elem, "origin", xyz=fmt_vec(X[:3, 3]), rpy=fmt_vec(matrix_to_rpy(X[:3, :3])))


# ---------------------------------------------------------------------------------------
# The upstream model.
# ---------------------------------------------------------------------------------------
class Upstream:
    """The parsed upstream URDF and its tree structure."""

    def __init__(self, urdf: Path, share: Path):
        self.urdf = urdf
        self.share = share
        self.root = etree.parse(str(urdf)).getroot()
        self.links = {lk.get("name"): lk for lk in self.root.findall("link")}
        self.joints = self.root.findall("joint")
        self.joint_of_child = {j.find("child").get("link"): j for j in self.joints}
        children = set(self.joint_of_child)
        roots = [n for n in self.links if n not in children]
        if roots != ["root_link"]:
            raise RuntimeError(f"expected a single root 'root_link', found {roots!r}")
        # Links that stay bodies: the root and the children of non-fixed joints.
        self.bodies = [
            n
            for n in self.links
            if n == "root_link" or self.joint_of_child[n].get("type") != "fixed"
        ]

    def body_of(self, link: str) -> tuple[str, np.ndarray]:
        """Nearest body ancestor B of ``link`` L (or L itself) and the fixed X_BL."""
        X = np.eye(4)
        cur = link
        while cur not in self.bodies:
            j = self.joint_of_child[cur]
            X = origin_to_X(j.find("origin")) @ X
            cur = j.find("parent").get("link")
        return cur, X

    def mesh_path(self, uri: str) -> Path:
        prefix = "package://iCub/"
        if not uri.startswith(prefix):
            raise RuntimeError(f"unexpected mesh URI {uri!r}")
        return self.share / uri[len(prefix) :]


def spatial_inertia(inertial) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, CoM p_LC, rotational inertia I_C expressed in L) of a URDF <inertial>."""
    m = float(inertial.find("mass").get("value"))
    X = origin_to_X(inertial.find("origin"))
    i = inertial.find("inertia")
    g = {k: float(i.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I_local = np.array(
        [
            [g["ixx"], g["ixy"], g["ixz"]],
            [g["ixy"], g["iyy"], g["iyz"]],
            [g["ixz"], g["iyz"], g["izz"]],
        ]
    )
    R = X[:3, :3]
    return m, X[:3, 3].copy(), R @ I_local @ R.T


def combine_inertias(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Combine (mass, CoM, I about own CoM) triples, all expressed in the same frame."""
    m = sum(p[0] for p in parts)
    com = sum(p[0] * p[1] for p in parts) / m
    inertia = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        d = ci - com
        inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, com, inertia


# ---------------------------------------------------------------------------------------
# Meshes.
# ---------------------------------------------------------------------------------------
def mesh_name(uri: str) -> str:
    """Short OBJ name of an upstream STL: sim_sea_2-5_l_foot_prt-binary.stl -> l_foot."""
    stem = Path(uri).name
    stem = re.sub(r"^sim_sea_2-5_", "", stem)
    stem = re.sub(r"_prt-binary\.stl$", "", stem)
    return stem


def load_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an STL file, identical vertices merged.

    Reads binary and ASCII STL with numpy only (no trimesh needed for the URDF).
    Vertices are returned sorted lexicographically, which makes the result
    independent of the triangle order of the file.
    """
    data = path.read_bytes()
    n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if len(data) == 84 + 50 * n:
        rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        tri = np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].astype(float)
    else:
        words = data.decode("ascii").split()
        coords = [
            float(words[i + 1 : i + 4][k])
            for i, w in enumerate(words)
            if w == "vertex"
            for k in range(3)
        ]
        tri = np.array(coords, dtype=float).reshape(-1, 3, 3)
    vertices, inverse = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3).astype(np.int64)


def decimation_target(n_faces: int) -> int:
    """Number of faces kept for a mesh of ``n_faces`` (whole robot ≈ 100k faces)."""
    if n_faces <= 1500:
        return n_faces
    return max(1500, round(0.35 * n_faces))


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray, header: str) -> None:
    lines = [f"# {h}" for h in header.splitlines()]
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def convert_mesh(src: Path, dst: Path) -> tuple[int, int]:
    import fast_simplification

    v, f = load_stl(src)
    target = decimation_target(len(f))
    if target < len(f):
        v, f = fast_simplification.simplify(v, f.astype(np.int32), target_count=target)
        # Drop vertices no face uses any more.
        used = np.unique(f)
        remap = -np.ones(len(v), dtype=np.int64)
        remap[used] = np.arange(len(used))
        v, f = v[used], remap[f]
    header = (
        f"Decimated from icub-models {src.name} ({UPSTREAM_MODEL}), units: mm.\n"
        "(c) Istituto Italiano di Tecnologia, CC BY-SA 4.0; see models/icub/LICENSE."
    )
    write_obj(dst, v, f, header)
    return len(load_stl(src)[1]), len(f)


# ---------------------------------------------------------------------------------------
# Collision primitives.
# ---------------------------------------------------------------------------------------
def link_vertices_in_body(up: Upstream, body: str) -> np.ndarray:
    """All visual-mesh vertices [m] of the links lumped into ``body``, in the body frame."""
    out = []
    for name, link in up.links.items():
        b, X_BL = up.body_of(name)
        if b != body:
            continue
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            v, _ = load_stl(up.mesh_path(mesh.get("filename")))
            v = v * parse_vec(mesh.get("scale"), "1 1 1")
            X = X_BL @ origin_to_X(vis.find("origin"))
            out.append(v @ X[:3, :3].T + X[:3, 3])
    if not out:
        raise RuntimeError(f"no visual mesh for body {body!r}")
    return np.vstack(out)


def frame_with_z(axis: np.ndarray, center: np.ndarray) -> np.ndarray:
    """A pose whose z axis is ``axis`` (unit) and whose origin is ``center``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, z])
    X[:3, 3] = center
    return X


def r4(x):
    """Round to 0.1 mm (primitive sizes and placements)."""
    return np.round(np.asarray(x, dtype=float), 4)


def fit_capsule(v: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Capsule (pose, radius, length) along the principal axis of the vertex cloud."""
    c = v.mean(axis=0)
    _, V = np.linalg.eigh(np.cov((v - c).T))
    a = V[:, 2]
    a = a if a[np.argmax(np.abs(a))] > 0 else -a  # deterministic sign
    s = (v - c) @ a
    lo, hi = np.percentile(s, [1, 99])
    radial = np.linalg.norm((v - c) - np.outer(s, a), axis=1)
    radius = float(r4(np.percentile(radial, 75)))
    length = float(r4(max(hi - lo - 2 * radius, 0.01)))
    center = r4(c + a * (lo + hi) / 2)
    X = frame_with_z(r4(a * 1e4) / 1e4, center)
    return X, radius, length


def fit_box(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.percentile(v, [1, 99], axis=0)
    X = np.eye(4)
    X[:3, 3] = r4((lo + hi) / 2)
    return X, r4(0.9 * (hi - lo))


def fit_sphere(v: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = np.percentile(v, [1, 99], axis=0)
    X = np.eye(4)
    X[:3, 3] = r4((lo + hi) / 2)
    return X, float(r4(0.45 * (hi - lo).min()))


def convex_hull_2d(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain)."""
    p = sorted(map(tuple, np.round(pts, 6)))
    p = list(dict.fromkeys(p))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def inside_convex(hull: np.ndarray, q: np.ndarray, margin: float) -> bool:
    """Whether q is inside the CCW convex polygon, at least ``margin`` from every edge."""
    n = len(hull)
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        e = b - a
        if (e[0] * (q[1] - a[1]) - e[1] * (q[0] - a[0])) / np.linalg.norm(e) < margin:
            return False
    return True


def sole_corners(up: Upstream, side: str) -> dict[str, np.ndarray]:
    """Sphere centres [m] in the ``{side}_sole`` frame at the corners of the sole footprint.

    The footprint is the bottom layer of the sole mesh (vertices within
    SOLE_BOTTOM_LAYER of its lowest point), expressed in the sole frame. The corners of
    its bounding box, inset by the sphere radius and pulled toward the footprint's
    centre until they lie inside its convex hull, give the sphere centres; the centres
    are at z = radius so that the sphere bottoms lie on the sole plane z = 0.
    """
    foot = f"{side}_foot"
    sole = f"{side}_sole"
    body, X_BF = up.body_of(foot)
    body2, X_BS = up.body_of(sole)
    assert body == body2
    vis = [
        v
        for v in up.links[foot].findall("visual")
        if "sole" in v.find("geometry/mesh").get("filename")
    ]
    if len(vis) != 1:
        raise RuntimeError(f"expected one sole mesh on {foot!r}")
    mesh = vis[0].find("geometry/mesh")
    v, _ = load_stl(up.mesh_path(mesh.get("filename")))
    v = v * parse_vec(mesh.get("scale"))
    X_SV = np.linalg.inv(X_BS) @ X_BF @ origin_to_X(vis[0].find("origin"))
    v = v @ X_SV[:3, :3].T + X_SV[:3, 3]
    bottom = v[v[:, 2] < v[:, 2].min() + SOLE_BOTTOM_LAYER][:, :2]
    hull = convex_hull_2d(bottom)
    lo, hi = bottom.min(axis=0), bottom.max(axis=0)
    center = (lo + hi) / 2
    r = SOLE_SPHERE_RADIUS
    out = {}
    for fx, xname in ((hi[0], "front"), (lo[0], "back")):
        for fy, yname in ((hi[1], "left"), (lo[1], "right")):
            q = np.array([fx - np.sign(fx - center[0]) * r, fy - np.sign(fy - center[1]) * r])
            t = 0.0
            while not inside_convex(hull, q + t * (center - q), r) and t < 1:
                t += 0.01
            q = q + t * (center - q)
            out[f"{xname}_{yname}"] = r4([q[0], q[1], r])
    return out


# ---------------------------------------------------------------------------------------
# The derived model.
# ---------------------------------------------------------------------------------------
def proximity_properties(parent) -> None:
    props = etree.SubElement(parent, f"{{{DRAKE_NS}}}proximity_properties")
    for tag, value in (
        ("mu_static", MU),
        ("mu_dynamic", MU),
        ("point_contact_stiffness", POINT_STIFFNESS),
        ("hunt_crossley_dissipation", HC_DISSIPATION),
    ):
        etree.SubElement(props, f"{{{DRAKE_NS}}}{tag}", value=fmt(value))


def add_collision(link_elem, name: str, X: np.ndarray, shape: str, **attrs) -> None:
    col = etree.SubElement(link_elem, "collision", name=name)
    set_origin(col, X)
    geom = etree.SubElement(col, "geometry")
    etree.SubElement(
        geom, shape, **{k: (fmt_vec(v) if np.ndim(v) else fmt(v)) for k, v in attrs.items()}
    )
    proximity_properties(col)


def build_model(up: Upstream, mesh_names: dict[str, str]) -> tuple[etree._Element, dict]:
    """The derived URDF tree and a summary dict."""
    nsmap = {"drake": DRAKE_NS}
    robot = etree.Element("robot", name="iCub", nsmap=nsmap)
    robot.append(
        etree.Comment(
            f" Generated by models/icub/generate_model.py from icub-models {UPSTREAM_MODEL}; "
            "do not edit by hand. (c) Istituto Italiano di Tecnologia (robotology/icub-models), "
            "CC BY-SA 4.0; modified (see models/icub/README.md). "
        )
    )

    body_elems: dict[str, etree._Element] = {}
    lumped: dict[str, list[str]] = {b: [] for b in up.bodies}
    for name in up.links:
        b, _ = up.body_of(name)
        if b != name:
            lumped[b].append(name)

    # --- links (bodies): inertia, visuals, collisions ---
    for body in up.bodies:
        elem = etree.SubElement(robot, "link", name=body)
        body_elems[body] = elem
        parts = []
        sources = []
        for name in [body, *lumped[body]]:
            inertial = up.links[name].find("inertial")
            if inertial is None or float(inertial.find("mass").get("value")) == 0.0:
                continue
            _, X_BL = up.body_of(name)
            m, c, I_L = spatial_inertia(inertial)
            R = X_BL[:3, :3]
            parts.append((m, R @ c + X_BL[:3, 3], R @ I_L @ R.T))
            sources.append(name)
        if not parts:
            raise RuntimeError(f"body {body!r} has no mass")
        if sources == [body]:
            # Nothing lumped: copy the upstream element verbatim.
            elem.append(etree.fromstring(etree.tostring(up.links[body].find("inertial"))))
        else:
            m, c, I_B = combine_inertias(parts)
            new = etree.SubElement(elem, "inertial")
            etree.SubElement(new, "origin", xyz=fmt_vec(c), rpy="0 0 0")
            etree.SubElement(new, "mass", value=fmt(m))
            etree.SubElement(
                new,
                "inertia",
                ixx=fmt(I_B[0, 0]),
                ixy=fmt(I_B[0, 1]),
                ixz=fmt(I_B[0, 2]),
                iyy=fmt(I_B[1, 1]),
                iyz=fmt(I_B[1, 2]),
                izz=fmt(I_B[2, 2]),
            )
        for name in [body, *lumped[body]]:
            _, X_BL = up.body_of(name)
            for k, vis in enumerate(up.links[name].findall("visual")):
                mesh = vis.find("geometry/mesh")
                suffix = f"_{k}" if k else ""
                new = etree.SubElement(elem, "visual", name=f"{name}_visual{suffix}")
                if name == body:
                    o = vis.find("origin")
                    etree.SubElement(
                        new, "origin", xyz=o.get("xyz", "0 0 0"), rpy=o.get("rpy", "0 0 0")
                    )
                else:
                    set_origin(new, X_BL @ origin_to_X(vis.find("origin")))
                geom = etree.SubElement(new, "geometry")
                obj = mesh_names[mesh.get("filename")]
                etree.SubElement(
                    geom,
                    "mesh",
                    filename=f"package://{PACKAGE_NAME}/meshes/{obj}.obj",
                    scale=mesh.get("scale", "1 1 1"),
                )
                mat = vis.find("material")
                if mat is not None:
                    new.append(etree.fromstring(etree.tostring(mat)))

    # --- collision geometry ---
    summary: dict = {"sole_spheres": {}, "primitives": {}}
    for side in ("l", "r"):
        body, X_BS = up.body_of(f"{side}_sole")
        for corner, p in sole_corners(up, side).items():
            X = np.eye(4)
            X[:3, 3] = p
            add_collision(
                body_elems[body],
                f"{side}_sole_{corner}",
                X_BS @ X,
                "sphere",
                radius=SOLE_SPHERE_RADIUS,
            )
            summary["sole_spheres"][f"{side}_sole_{corner}"] = p
    for link in CAPSULE_LINKS:
        body, X_BL = up.body_of(link)
        X, radius, length = fit_capsule(link_vertices_in_body(up, body))
        add_collision(
            body_elems[body], f"{link}_capsule", X, "capsule", radius=radius, length=length
        )
        summary["primitives"][link] = f"capsule r={radius} m, length={length} m"
    for link in BOX_LINKS:
        body, _ = up.body_of(link)
        X, size = fit_box(link_vertices_in_body(up, body))
        add_collision(body_elems[body], f"{link}_box", X, "box", size=size)
        summary["primitives"][link] = "box " + " x ".join(fmt(s) for s in size) + " m"
    for link in SPHERE_LINKS:
        body, _ = up.body_of(link)
        X, radius = fit_sphere(link_vertices_in_body(up, body))
        add_collision(body_elems[body], f"{link}_sphere", X, "sphere", radius=radius)
        summary["primitives"][link] = f"sphere r={radius} m"

    # --- revolute joints ---
    revolute = []
    for j in up.joints:
        if j.get("type") == "fixed":
            continue
        if j.get("type") != "revolute":
            raise RuntimeError(f"unexpected joint type {j.get('type')!r}")
        name = j.get("name")
        if name not in EFFORT_LIMITS:
            raise RuntimeError(f"no effort limit for joint {name!r}")
        if name not in VELOCITY_LIMITS:
            raise RuntimeError(f"no velocity limit for joint {name!r}")
        revolute.append(name)
        new = etree.SubElement(robot, "joint", name=name, type="revolute")
        parent = j.find("parent").get("link")
        pbody, X_BP = up.body_of(parent)
        o = j.find("origin")
        if pbody == parent:
            etree.SubElement(new, "origin", xyz=o.get("xyz", "0 0 0"), rpy=o.get("rpy", "0 0 0"))
        else:
            set_origin(new, X_BP @ origin_to_X(o))
        etree.SubElement(new, "axis", xyz=j.find("axis").get("xyz"))
        etree.SubElement(new, "parent", link=pbody)
        etree.SubElement(new, "child", link=j.find("child").get("link"))
        lim = j.find("limit")
        velocity = VELOCITY_LIMITS[name]
        if velocity.source == "upstream" and float(lim.get("velocity")) != velocity.value:
            raise RuntimeError(
                f"VELOCITY_LIMITS[{name!r}] = {velocity.value!r} says upstream, but upstream "
                f"has {lim.get('velocity')!r}"
            )
        etree.SubElement(
            new,
            "limit",
            effort=fmt(EFFORT_LIMITS[name].value),
            lower=lim.get("lower"),
            upper=lim.get("upper"),
            velocity=fmt(velocity.value),
        )
        dyn = j.find("dynamics")
        if dyn is not None and dyn.get("damping") is not None:
            etree.SubElement(new, "dynamics", damping=dyn.get("damping"))
    if set(revolute) != set(EFFORT_LIMITS):
        raise RuntimeError(f"EFFORT_LIMITS names no joint: {set(EFFORT_LIMITS) - set(revolute)}")
    if set(revolute) != set(VELOCITY_LIMITS):
        unknown = set(VELOCITY_LIMITS) - set(revolute)
        raise RuntimeError(f"VELOCITY_LIMITS names no joint: {unknown}")

    # --- frames: every upstream link that is not a body, plus the extra ones ---
    robot.append(etree.Comment(" Upstream links attached by fixed joints, as Drake frames. "))
    n_frames = 0
    for name in up.links:
        body, X_BL = up.body_of(name)
        if body == name:
            continue
        etree.SubElement(
            robot,
            "frame",
            name=name,
            link=body,
            xyz=fmt_vec(X_BL[:3, 3]),
            rpy=fmt_vec(matrix_to_rpy(X_BL[:3, :3])),
        )
        n_frames += 1
    for name, (link, joint) in EXTRA_FRAMES.items():
        if name in up.links:
            raise RuntimeError(f"extra frame {name!r} is already an upstream link")
        j = next(j for j in up.joints if j.get("name") == joint)
        assert j.find("parent").get("link") == link
        etree.SubElement(
            robot,
            "frame",
            name=name,
            link=link,
            xyz=fmt_vec(origin_to_X(j.find("origin"))[:3, 3]),
            rpy="0 0 0",
        )
        n_frames += 1

    # --- actuators ---
    robot.append(etree.Comment(" One actuator per revolute joint; effort limit = joint effort. "))
    for name in revolute:
        tr = etree.SubElement(
            robot, "transmission", name=f"{name}_transmission", type="SimpleTransmission"
        )
        etree.SubElement(tr, "joint", name=name)
        etree.SubElement(tr, "actuator", name=name)

    # --- self-collision filter ---
    group = etree.SubElement(robot, f"{{{DRAKE_NS}}}collision_filter_group", name="icub_self")
    for body in up.bodies:
        etree.SubElement(group, f"{{{DRAKE_NS}}}member", link=body)
    etree.SubElement(group, f"{{{DRAKE_NS}}}ignored_collision_filter_group", name="icub_self")

    summary.update(
        bodies=len(up.bodies),
        frames=n_frames,
        actuators=len(revolute),
        lumped={
            b: [n for n in v if _mass(up.links[n]) > 0]
            for b, v in lumped.items()
            if any(_mass(up.links[n]) > 0 for n in v)
        },
    )
    return robot, summary


def _mass(link) -> float:
    m = link.find("inertial/mass")
    return 0.0 if m is None else float(m.get("value"))


LICENSE_NOTICE = f"""\
models/icub/ of ocra_drake: a Drake-ready iCub model
=====================================================

icub.urdf, meshes/*.obj, package.xml and the model data of README.md in this
directory are adapted from the iCub model {UPSTREAM_MODEL} (and, for the upper-body
effort limits, iCubGenova03) of robotology/icub-models
(https://github.com/robotology/icub-models), version 3.2.0:

    Copyright (c) Istituto Italiano di Tecnologia (IIT).
    Licensed under the Creative Commons Attribution-ShareAlike 4.0
    International License (CC BY-SA 4.0),
    https://creativecommons.org/licenses/by-sa/4.0/

Changes (made by models/icub/generate_model.py, described in README.md): links
attached by fixed joints turned into frames, with the six massive ones lumped into
their parent links; Gazebo plugins, sensors and collision meshes removed; actuators,
real effort limits and upper-body velocity limits added; collision primitives with
contact properties added; visual meshes decimated and converted from STL to OBJ.

This adapted material is licensed under the same license, CC BY-SA 4.0, whose full
text follows. (generate_model.py is ocra_drake code, under the license of the
ocra_drake repository.)

"""


def license_text() -> str:
    """LICENSE: the notice above plus the CC BY-SA 4.0 text shipped with icub-models."""
    from importlib import metadata

    try:
        text = metadata.distribution("icub-models").read_text("LICENSE")
    except metadata.PackageNotFoundError:
        text = None
    if not text or "Attribution-ShareAlike 4.0" not in text:
        raise RuntimeError("the CC BY-SA 4.0 text of the icub-models package was not found")
    return LICENSE_NOTICE + "-" * 71 + "\n\n" + text


def package_xml() -> str:
    return (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by models/icub/generate_model.py. Lets Drake resolve\n"
        f"     package://{PACKAGE_NAME}/ (PackageMap.AddPackageXml). -->\n"
        '<package format="2">\n'
        f"  <name>{PACKAGE_NAME}</name>\n"
        "  <version>0.1.0</version>\n"
        "  <description>Drake-ready iCub (derived from robotology/icub-models "
        f"{UPSTREAM_MODEL}).</description>\n"
        '  <maintainer email="ocra_drake@example.invalid">ocra_drake</maintainer>\n'
        "  <license>CC-BY-SA-4.0</license>\n"
        "</package>\n"
    )


def effort_table() -> str:
    """The Markdown effort-limit table of README.md (with its source definitions)."""
    rows = ["| joint | effort limit [N·m] | source | note |", "|---|---:|---|---|"]
    for name in sorted(EFFORT_LIMITS, key=_joint_sort_key):
        e = EFFORT_LIMITS[name]
        rows.append(f"| `{name}` | {fmt(e.value)} | {e.source} | {e.note} |")
    rows.append("")
    rows += [f"* **{key}**: {text}." for key, text in SOURCES.items()]
    return "\n".join(rows)


def velocity_table() -> str:
    """The Markdown velocity-limit table of README.md (with its source definitions)."""
    rows = ["| joint | velocity limit [rad/s] | source | note |", "|---|---:|---|---|"]
    for name in sorted(VELOCITY_LIMITS, key=_joint_sort_key):
        v = VELOCITY_LIMITS[name]
        rows.append(f"| `{name}` | {v.value:.4g} | {v.source} | {v.note} |")
    rows.append("")
    rows += [f"* **{key}**: {text}." for key, text in VELOCITY_SOURCES.items()]
    return "\n".join(rows)


def _joint_sort_key(name: str):
    order = [
        "torso",
        "neck",
        "l_shoulder",
        "l_elbow",
        "l_wrist",
        "r_shoulder",
        "r_elbow",
        "r_wrist",
        "l_hip",
        "l_knee",
        "l_ankle",
        "r_hip",
        "r_knee",
        "r_ankle",
    ]
    group = next(i for i, p in enumerate(order) if name.startswith(p))
    return group, name


TABLE_BEGIN = "<!-- EFFORT_TABLE BEGIN (generated by generate_model.py, do not edit) -->"
TABLE_END = "<!-- EFFORT_TABLE END -->"
VELOCITY_TABLE_BEGIN = "<!-- VELOCITY_TABLE BEGIN (generated by generate_model.py, do not edit) -->"
VELOCITY_TABLE_END = "<!-- VELOCITY_TABLE END -->"


def _replace_table(text: str, begin: str, end: str, table: str, path: Path) -> str:
    if begin not in text or end not in text:
        raise RuntimeError(f"{path} lacks the markers {begin!r} and {end!r}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{table}\n{end}{tail}"


def update_readme(path: Path) -> None:
    text = path.read_text()
    text = _replace_table(text, TABLE_BEGIN, TABLE_END, effort_table(), path)
    text = _replace_table(text, VELOCITY_TABLE_BEGIN, VELOCITY_TABLE_END, velocity_table(), path)
    path.write_text(text)


def load_upstream() -> Upstream:
    """The upstream model of the installed icub-models package."""
    import icub_models

    urdf = Path(icub_models.get_model_file(UPSTREAM_MODEL))
    return Upstream(urdf, urdf.parents[2])  # meshes are under .../share/iCub


def visual_mesh_names(up: Upstream) -> dict[str, str]:
    """OBJ name (without extension) of every visual mesh URI of the upstream model."""
    uris = sorted(
        {
            m.get("filename")
            for m in up.root.iter("mesh")
            if m.getparent().getparent().tag == "visual"
        }
    )
    names = {u: mesh_name(u) for u in uris}
    if len(set(names.values())) != len(names):
        raise RuntimeError("mesh name clash")
    return names


def render_urdf(up: Upstream) -> tuple[bytes, dict]:
    """The bytes of icub.urdf and a summary of what was generated."""
    robot, summary = build_model(up, visual_mesh_names(up))
    etree.indent(robot, space="  ")
    xml = etree.tostring(robot, xml_declaration=True, encoding="utf-8", pretty_print=True)
    return xml, summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-meshes", action="store_true", help="do not rewrite meshes/*.obj")
    args = ap.parse_args(argv)

    up = load_upstream()

    mesh_names = visual_mesh_names(up)
    mesh_dir = HERE / "meshes"
    if not args.no_meshes:
        mesh_dir.mkdir(exist_ok=True)
        for old in mesh_dir.glob("*.obj"):
            old.unlink()
        total_in = total_out = 0
        for uri, name in mesh_names.items():
            n_in, n_out = convert_mesh(up.mesh_path(uri), mesh_dir / f"{name}.obj")
            total_in += n_in
            total_out += n_out
        size = sum(p.stat().st_size for p in mesh_dir.glob("*.obj"))
        print(
            f"meshes: {len(mesh_names)} OBJ, {total_in} -> {total_out} faces, {size / 1e6:.2f} MB"
        )

    xml, summary = render_urdf(up)
    (HERE / "icub.urdf").write_bytes(xml)
    (HERE / "package.xml").write_text(package_xml())
    (HERE / "LICENSE").write_text(license_text())
    update_readme(HERE / "README.md")
    print(
        f"icub.urdf: {summary['bodies']} links, {summary['actuators']} actuated joints, "
        f"{summary['frames']} frames; lumped: {summary['lumped']}"
    )
    for name, p in summary["sole_spheres"].items():
        print(f"  {name}: {fmt_vec(p)}")
    for name, desc in summary["primitives"].items():
        print(f"  {name}: {desc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

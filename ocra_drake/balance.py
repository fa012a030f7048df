"""The linear inverted pendulum's balance quantities: capture point, CMP, support polygons.

Shared by the capture-point task (:mod:`ocra_drake.tasks.capture_point`) and the
push-recovery client (:mod:`ocra_drake.clients.push_recovery`); the equations are
in ``docs/balance.md``.

With the CoM c at a constant height h above flat ground, the linear inverted
pendulum (LIP) has the natural frequency ω = √(g / h) and its horizontal dynamics

    c̈ = ω² (c − r),        r the centroidal moment pivot (CMP),

where r = p + (k̇_y, −k̇_x) / F_z is the centre of pressure p shifted by the rate of
the centroidal angular momentum k (F_z ≈ m g the normal force). The divergent
component of motion, the (instantaneous) capture point

    ξ = c + ċ / ω,         ξ̇ = ω (ξ − r),

is where the CMP must be for the robot to come to rest above it: it diverges
from the CMP, and a robot whose capture point leaves the support polygon (where p
may be) can only stop by moving the CMP out with angular momentum, for a while,
or by stepping.
"""

from __future__ import annotations

import math

import numpy as np

#: Standard gravity, m/s².
GRAVITY = 9.81
#: The shortest pendulum height accepted, m (a CoM at the ground has no ω).
MIN_HEIGHT = 0.05


def lip_omega(height: float, gravity: float = GRAVITY) -> float:
    """ω = √(g / h), 1/s, of a pendulum of height ``height`` m (at least :data:`MIN_HEIGHT`)."""
    return math.sqrt(gravity / max(float(height), MIN_HEIGHT))


def capture_point(com_xy, com_velocity_xy, omega: float) -> np.ndarray:
    """ξ = c + ċ / ω (2,), m."""
    return (
        np.asarray(com_xy, dtype=float)[:2] + np.asarray(com_velocity_xy, dtype=float)[:2] / omega
    )


def convex_hull(points) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (n, 2) points: (k, 2),
    k ≤ n (fewer than 3 for a point or a segment)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float).reshape(-1, 2)})
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def _edges(polygon: np.ndarray):
    return zip(polygon, np.roll(polygon, -1, axis=0), strict=True)


def polygon_margin(polygon: np.ndarray, point) -> float:
    """Signed distance, m, of ``point`` to a CCW convex polygon's boundary: > 0 inside
    (the distance to the nearest edge), < 0 outside (minus the distance to the polygon).
    A polygon of one or two points has no inside (≤ 0 everywhere)."""
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    p = np.asarray(point, dtype=float)[:2]
    if len(polygon) == 0:
        return -math.inf
    outside = float(np.linalg.norm(p - nearest_point(polygon, p)))
    if outside > 0.0 or len(polygon) < 3:
        return -outside
    inside = math.inf
    for a, b in _edges(polygon):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        inside = min(inside, float(normal @ (p - a)))
    return inside


def nearest_point(polygon: np.ndarray, point) -> np.ndarray:
    """The point of a CCW convex polygon (its inside included) nearest to ``point`` (2,)."""
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    p = np.asarray(point, dtype=float)[:2]
    if len(polygon) == 1:
        return polygon[0].copy()
    if len(polygon) >= 3:
        inside = True
        for a, b in _edges(polygon):
            edge = b - a
            if edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]) < 0.0:
                inside = False
                break
        if inside:
            return p.copy()
    best, best_d = None, math.inf
    for a, b in _edges(polygon) if len(polygon) >= 3 else [(polygon[0], polygon[1])]:
        ab = b - a
        length_sq = float(ab @ ab)
        s = 0.0 if length_sq == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / length_sq))
        q = a + s * ab
        d = float(np.linalg.norm(p - q))
        if d < best_d:
            best, best_d = q, d
    return best


def shrink_polygon(polygon: np.ndarray, margin: float) -> np.ndarray:
    """The CCW convex polygon moved inward by ``margin`` m on every edge (its points at
    least ``margin`` inside); its centroid alone when it is thinner than that, and
    the polygon itself for a point or a segment."""
    polygon = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if margin <= 0.0 or len(polygon) < 3:
        return polygon.copy()
    lines = []
    for a, b in _edges(polygon):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        lines.append((a + margin * normal, edge))
    vertices = []
    for (p1, d1), (p2, d2) in zip(lines, lines[-1:] + lines[:-1], strict=True):
        # The intersection of this edge's line with the previous one's.
        det = d2[0] * d1[1] - d2[1] * d1[0]
        if abs(det) < 1e-15:
            continue
        diff = p1 - p2
        s = (diff[0] * d1[1] - diff[1] * d1[0]) / det
        vertices.append(p2 + s * d2)
    shrunk = convex_hull(np.array(vertices)) if len(vertices) >= 3 else np.zeros((0, 2))
    # Every vertex must keep its margin from every edge of the original polygon.
    if len(shrunk) < 3 or any(polygon_margin(polygon, v) < margin - 1e-9 for v in shrunk):
        return polygon.mean(axis=0, keepdims=True)
    return shrunk


def cmp_split(r_desired, support: np.ndarray, momentum_shift, max_offset: float):
    """Splits a desired CMP between the centre of pressure and the angular momentum.

    Args:
        r_desired: (2,) the CMP the balance law asks for, m.
        support: (k, 2) CCW convex polygon where the centre of pressure may be (the
            support polygon, shrunk by the CoP margin).
        momentum_shift: (2,) the CMP shift d the angular-momentum damping's own k̇
            asks for, m (d = (k̇_y, −k̇_x) / F_z).
        max_offset: The largest shift of the CMP from the centre of pressure the
            angular momentum may make, m.

    Returns:
        (p, δ, r): while r_desired − d is in ``support``, p = r_desired − d, δ = 0 and
        r = r_desired (the CoP does it all, the momentum is damped). Past it, the
        damping is dropped (it would move the CMP back toward the support: the hip
        strategy's momentum is let build up while it is needed): p = the point of
        ``support`` nearest to r_desired, the momentum's whole shift r − p =
        r_desired − p clipped to ``max_offset`` in norm, δ = r − p − d (r = r_desired
        unless the shift was clipped).
    """
    r_desired = np.asarray(r_desired, dtype=float)
    d = np.asarray(momentum_shift, dtype=float)
    wanted = r_desired - d
    p = nearest_point(support, wanted)
    if np.allclose(p, wanted, rtol=0.0, atol=1e-12):
        return p, np.zeros(2), r_desired.copy()
    p = nearest_point(support, r_desired)
    shift = r_desired - p
    norm = float(np.linalg.norm(shift))
    if norm > max_offset:
        shift = shift * (max_offset / norm)
    r = p + shift
    return p, r - p - d, r

"""Friction cones of contacts, in OCRA's contact-frame convention.

The contact frame C has its z axis pointing from the robot into the
environment (OCRA's convention; for a sole, downward), so the force f the
environment applies on the robot pushes along −z_C: its normal component is
f_n = −z_C·f and its tangential part f_t lies in the (x_C, y_C) plane.

- Linearized (the default): ``num_facets`` planes inscribed in the exact
  cone (so the polygon never allows slipping), each row of unit norm as in
  OCRA, so that ``margin`` is a distance in N from the force to every
  facet: G f ≤ −margin.
- Exact second-order cone: μ f_n − ‖f_t‖ ≥ margin·√(1 + μ²) (the same
  distance-to-the-surface meaning of ``margin``), for solvers that take
  cones (Clarabel).
"""

from __future__ import annotations

import functools

import numpy as np

#: Friction cone kinds a contact accepts.
FRICTION_CONES = ("linear", "exact")


@functools.lru_cache(maxsize=64)
def cone_rows_in_contact_frame(mu: float, num_facets: int) -> np.ndarray:
    """Rows G_C (num_facets × 3, each of unit norm) of the inscribed linearized cone
    for a force expressed in contact-frame axes: G_C f_C ≤ −margin.

    Facet i bounds the tangential force along d_i = cos θ_i x_C + sin θ_i y_C
    by μ cos(π/num_facets) times the normal force.
    """
    theta = 2.0 * np.pi * np.arange(num_facets) / num_facets
    mu_inscribed = mu * np.cos(np.pi / num_facets)
    rows = np.column_stack([np.cos(theta), np.sin(theta), np.full(num_facets, mu_inscribed)])
    rows /= np.sqrt(1.0 + mu_inscribed**2)
    rows.setflags(write=False)  # cached: shared by every caller with the same (mu, num_facets)
    return rows


def cone_rows(R_WC: np.ndarray, mu: float, num_facets: int) -> np.ndarray:
    """The rows of :func:`cone_rows_in_contact_frame` for a force in world axes."""
    return cone_rows_in_contact_frame(float(mu), int(num_facets)) @ R_WC.T


def exact_cone_map(R_WC: np.ndarray, mu: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, c) such that z = A f + c lies in the Lorentz cone z₀ ≥ ‖(z₁, z₂)‖ exactly when
    μ f_n − ‖f_t‖ ≥ margin·√(1 + μ²), f in world axes."""
    x_C, y_C, z_C = R_WC[:, 0], R_WC[:, 1], R_WC[:, 2]
    A = np.vstack([-mu * z_C, x_C, y_C])
    c = np.array([-margin * np.sqrt(1.0 + mu**2), 0.0, 0.0])
    return A, c


def friction_margin(R_WC: np.ndarray, f: np.ndarray, mu: float) -> float:
    """μ f_n − ‖f_t‖ of a force f (world axes) on the robot: ≥ 0 inside the exact cone, N."""
    z_C = R_WC[:, 2]
    f_n = -z_C @ f
    f_t = f + f_n * z_C
    return float(mu * f_n - np.linalg.norm(f_t))

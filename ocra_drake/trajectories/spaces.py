"""The value kinds a trajectory interpolates: vectors, orientations (SO(3)) and poses (SE(3)).

Every kind is handled through its *tangent coordinates*, a displacement from a
base value in the units and axes of the task's rate: :class:`VectorSpace`
(x₀ + c), :class:`OrientationSpace` (exp([c]×) R₀, world axes) and
:class:`PoseSpace` (both). How ω and ω̇ follow exactly from (c, ċ, c̈), and how
partial and relative waypoints resolve against a start value
(:meth:`ValueSpace.resolve`), is in docs/trajectories.md ("Value kinds").
"""

from __future__ import annotations

from math import factorial
from typing import NamedTuple

import numpy as np

from ocra_drake.exceptions import InvalidInputError


class Sample(NamedTuple):
    """A trajectory's value and derivatives at one time.

    Attributes:
        value: The value (value_size,): a vector, a (w, x, y, z) quaternion
            or [p; quaternion].
        rate: Its rate (rate_size,): ẋ, ω (world, rad/s) or [v; ω].
        acceleration: The rate's derivative (rate_size,).
        variance: Per tangent coordinate (rate_size,), for trajectories that
            have one (a Gaussian process), else None.
    """

    value: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    variance: np.ndarray | None = None

    def at_rest(self) -> Sample:
        """The same value (and variance) with zero rate and acceleration."""
        zero = np.zeros_like(self.rate)
        return Sample(self.value, zero, zero.copy(), self.variance)


# ----- quaternion helpers (w, x, y, z) ---------------------------------------------------------
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a ⊗ b of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_log(q: np.ndarray) -> np.ndarray:
    """The rotation vector (rad) of a unit quaternion, angle in [0, π] (shortest)."""
    if q[0] < 0:
        q = -q
    v = q[1:]
    s = np.linalg.norm(v)
    if s < 1e-300:
        return np.zeros(3)
    return (2.0 * np.arctan2(s, q[0]) / s) * v


# cos(√x/2) = Σ a_n xⁿ and sin(√x/2)/√x = Σ b_n xⁿ: entire functions of x = |c|²; 30 terms
# are exact to rounding for |c| ≤ 4π (the trajectories stay well inside).
_N_TERMS = 30
_COS_SERIES = np.array([(-1.0) ** n / (4.0**n * factorial(2 * n)) for n in range(_N_TERMS)])
_SINC_SERIES = np.array(
    [(-1.0) ** n / (2.0 * 4.0**n * factorial(2 * n + 1)) for n in range(_N_TERMS)]
)
_POLY = np.polynomial.polynomial


def _series_jet(coefficients: np.ndarray, x: tuple[float, float, float]):
    """(f, ḟ, f̈) of f(x(t)) for a power series f and the jet x = (x, ẋ, ẍ)."""
    x0, x1, x2 = x
    f = _POLY.polyval(x0, coefficients)
    df = _POLY.polyval(x0, _POLY.polyder(coefficients))
    ddf = _POLY.polyval(x0, _POLY.polyder(coefficients, 2))
    return f, df * x1, ddf * x1 * x1 + df * x2


def exp_kinematics(c: np.ndarray, cdot: np.ndarray, cddot: np.ndarray):
    """Quaternion, ω and ω̇ (world axes) of R(t) = exp([c(t)]×) given c, ċ, c̈ (rad, rad/s, rad/s²).

    Exact (to rounding) for any curve: second-order jets through the
    quaternion exponential, then ω = 2 vec(q̇ q*) and ω̇ = 2 vec(q̈ q*) (the
    real part of q̇ q̇* drops out).
    """
    x = (c @ c, 2.0 * (c @ cdot), 2.0 * (cdot @ cdot + c @ cddot))
    w0, w1, w2 = _series_jet(_COS_SERIES, x)
    s0, s1, s2 = _series_jet(_SINC_SERIES, x)
    q = np.concatenate([[w0], s0 * c])
    qd = np.concatenate([[w1], s1 * c + s0 * cdot])
    qdd = np.concatenate([[w2], s2 * c + 2.0 * s1 * cdot + s0 * cddot])
    qc = quat_conjugate(q)
    omega = 2.0 * quat_multiply(qd, qc)[1:]
    omega_dot = 2.0 * quat_multiply(qdd, qc)[1:]
    return q, omega, omega_dot


def quat_exp(c: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation vector c (rad)."""
    zero = np.zeros(3)
    return exp_kinematics(np.asarray(c, dtype=float), zero, zero)[0]


def _finite_vector(owner: str, label: str, value, size: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"{owner}: {label} = {value!r}: expected {size} finite numbers"
        ) from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{owner}: {label} = {value!r}: expected {size} finite numbers")
    return array


def _unit_quaternion(owner: str, label: str, value) -> np.ndarray:
    q = _finite_vector(owner, label, value, 4)
    norm = np.linalg.norm(q)
    if not norm > 1e-9:
        raise InvalidInputError(f"{owner}: {label} = {value!r}: a quaternion of zero norm")
    return q / norm


def _partial_vector(owner: str, label: str, value, size: int) -> np.ndarray:
    """``size`` numbers, each finite or NaN ("not given")."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (size,) or np.any(np.isinf(array)):
        raise InvalidInputError(
            f"{owner}: {label} = {value!r}: expected {size} numbers, each finite or NaN (not given)"
        )
    return array


def _partial_quaternion(owner: str, label: str, value) -> np.ndarray:
    """A unit quaternion, or four NaN (not given)."""
    q = _partial_vector(owner, label, value, 4)
    if np.isnan(q).all():
        return q
    if np.isnan(q).any():
        raise InvalidInputError(
            f"{owner}: {label} = {value!r}: give all four quaternion entries or none (NaN)"
        )
    return _unit_quaternion(owner, label, q)


def _resolve_quaternion(start: np.ndarray, q: np.ndarray, relative: bool) -> np.ndarray:
    if np.isnan(q).any():
        return start.copy()
    if not relative:
        return q.copy()
    value = quat_multiply(q, start)
    return value / np.linalg.norm(value)


# ----- the value kinds -------------------------------------------------------------------------
class ValueSpace:
    """A value kind: sizes, parsing, differences and kinematics in tangent coordinates.

    Attributes:
        name: "vector", "orientation" or "pose".
        value_size: Size of a value.
        rate_size: Size of its rate (and of a tangent displacement).
    """

    name: str
    value_size: int
    rate_size: int

    def parse(self, owner: str, label: str, value) -> np.ndarray:
        """A checked (and, for rotations, normalized) value; raises InvalidInputError."""
        raise NotImplementedError

    def difference(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The tangent displacement d from a to b: b = a ⊕ d (rotations: shortest)."""
        raise NotImplementedError

    def kinematics(self, base, c, cdot, cddot) -> Sample:
        """Value, rate and acceleration of base ⊕ c(t) given c, ċ, c̈."""
        raise NotImplementedError

    def parse_partial(self, owner: str, label: str, value) -> np.ndarray:
        """As :meth:`parse`, with NaN entries allowed ("not given", see :meth:`resolve`)."""
        raise NotImplementedError

    def resolve(self, start: np.ndarray, value: np.ndarray, relative: bool) -> np.ndarray:
        """The full value of a partial waypoint given the start value (see the module
        documentation): absolute, NaN entries are the start's; relative, an offset from it."""
        raise NotImplementedError

    def plus(self, base: np.ndarray, c: np.ndarray) -> np.ndarray:
        """base ⊕ c."""
        zero = np.zeros(self.rate_size)
        return self.kinematics(base, np.asarray(c, dtype=float), zero, zero).value

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """|b ⊖ a|, sign of quaternions ignored."""
        return float(np.linalg.norm(self.difference(a, b)))

    def describe(self) -> str:
        return self.name


class VectorSpace(ValueSpace):
    """Euclidean vectors of size n: [x; ẋ; ẍ]."""

    name = "vector"

    def __init__(self, size: int):
        self.value_size = self.rate_size = int(size)

    def parse(self, owner, label, value):
        return _finite_vector(owner, label, value, self.value_size)

    def parse_partial(self, owner, label, value):
        return _partial_vector(owner, label, value, self.value_size)

    def resolve(self, start, value, relative):
        if relative:
            return start + np.nan_to_num(value, nan=0.0)
        return np.where(np.isnan(value), start, value)

    def difference(self, a, b):
        return b - a

    def kinematics(self, base, c, cdot, cddot):
        return Sample(base + c, np.array(cdot, dtype=float), np.array(cddot, dtype=float))

    def describe(self):
        return f"vector of size {self.value_size}"


class OrientationSpace(ValueSpace):
    """Orientations: [(w, x, y, z) quaternion; ω (world) rad/s; ω̇ rad/s²]."""

    name = "orientation"
    value_size = 4
    rate_size = 3

    def parse(self, owner, label, value):
        return _unit_quaternion(owner, label, value)

    def parse_partial(self, owner, label, value):
        return _partial_quaternion(owner, label, value)

    def resolve(self, start, value, relative):
        return _resolve_quaternion(start, value, relative)

    def difference(self, a, b):
        return quat_log(quat_multiply(b, quat_conjugate(a)))

    def kinematics(self, base, c, cdot, cddot):
        q, omega, omega_dot = exp_kinematics(c, cdot, cddot)
        value = quat_multiply(q, base)
        return Sample(value / np.linalg.norm(value), omega, omega_dot)

    def distance(self, a, b):
        return float(np.linalg.norm(self.difference(a, b)))


class PoseSpace(ValueSpace):
    """Poses: [p (3); quaternion (4); v (3); ω (3); a (3); ω̇ (3)]; tangent [Δp; rotation vector]."""

    name = "pose"
    value_size = 7
    rate_size = 6

    def __init__(self):
        self._rotation = OrientationSpace()

    def parse(self, owner, label, value):
        array = _finite_vector(owner, label, value, 7)
        return np.concatenate(
            [array[:3], _unit_quaternion(owner, f"{label} quaternion", array[3:])]
        )

    def parse_partial(self, owner, label, value):
        array = _partial_vector(owner, label, value, 7)
        return np.concatenate(
            [array[:3], _partial_quaternion(owner, f"{label} quaternion", array[3:])]
        )

    def resolve(self, start, value, relative):
        position = (
            start[:3] + np.nan_to_num(value[:3], nan=0.0)
            if relative
            else np.where(np.isnan(value[:3]), start[:3], value[:3])
        )
        return np.concatenate([position, _resolve_quaternion(start[3:], value[3:], relative)])

    def difference(self, a, b):
        return np.concatenate([b[:3] - a[:3], self._rotation.difference(a[3:], b[3:])])

    def kinematics(self, base, c, cdot, cddot):
        rotation = self._rotation.kinematics(base[3:], c[3:], cdot[3:], cddot[3:])
        return Sample(
            np.concatenate([base[:3] + c[:3], rotation.value]),
            np.concatenate([cdot[:3], rotation.rate]),
            np.concatenate([cddot[:3], rotation.acceleration]),
        )


KINDS = ("vector", "orientation", "pose")


def make_space(owner: str, kind: str, first_waypoint) -> ValueSpace:
    """The space of ``kind``; a vector's size is the first waypoint's."""
    if kind == "orientation":
        return OrientationSpace()
    if kind == "pose":
        return PoseSpace()
    if kind == "vector":
        size = np.size(first_waypoint)
        if np.ndim(first_waypoint) != 1 or size == 0:
            raise InvalidInputError(
                f"{owner}: waypoints[0] = {first_waypoint!r}: a vector waypoint is a non-empty "
                f"1-D sequence of numbers"
            )
        return VectorSpace(size)
    raise InvalidInputError(f"{owner}: kind={kind!r}: valid kinds are {KINDS}")

"""Gaussian-process trajectories through waypoints (OCRA's ``GaussianProcessTrajectory``).

Each tangent coordinate is a Gaussian process over time (squared-exponential
kernel) conditioned on the waypoints (and, with ``rest_at_ends``, rest at both
ends): the reference is the posterior mean, the ``variance`` output that of a
separate variance process, and with ``weight`` a ``weight`` output that lowers
the task's weight where the trajectory is least constrained, as OCRA did. The
hyperparameters and formulas are in docs/trajectories.md ("Gaussian process").
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import hermite_e

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.registry import TrajectoryKind, TrajectoryOption, register_trajectory_kind
from ocra_drake.trajectories.base import Leg, WaypointTrajectory, positive_values
from ocra_drake.trajectories.spaces import Sample

#: Relative jitter on the observation covariance.
JITTER = 1e-12
#: Largest accepted miss of an observation by the mean, relative to the waypoints' spread.
MAX_MISS = 1e-6
#: Default length scales of the mean and of the variance, in mean segment durations.
LENGTH_SCALE_FACTOR = 0.5
VARIANCE_LENGTH_SCALE_FACTOR = 0.25
#: Default weight variance, in signal variances.
WEIGHT_VARIANCE_FACTOR = 0.1


def kernel_derivative(tau: np.ndarray, order: int, length_scale: float) -> np.ndarray:
    """dⁿ/dτⁿ exp(−τ²/(2ℓ²)) = (−1/ℓ)ⁿ Heₙ(τ/ℓ) exp(−τ²/(2ℓ²))."""
    x = np.asarray(tau, dtype=float) / length_scale
    coefficients = np.zeros(order + 1)
    coefficients[order] = 1.0
    return (
        (-1.0 / length_scale) ** order * hermite_e.hermeval(x, coefficients) * np.exp(-0.5 * x * x)
    )


class GaussianProcess1D:
    """A zero-mean unit-variance SE process over time, conditioned on value and derivative
    observations; shared by every coordinate (each with its own data and scale).

    Args:
        times: (J,) observation times, s.
        orders: (J,) derivative order of each observation (0, 1 or 2).
        length_scale: ℓ, s.
    """

    def __init__(self, times, orders, length_scale: float):
        self.times = np.asarray(times, dtype=float)
        self.orders = np.asarray(orders, dtype=int)
        self.length_scale = float(length_scale)
        self.K = self.covariance(self.times[:, None], self.orders[:, None], self.times, self.orders)
        self.K_inv = np.linalg.inv(self.K + JITTER * np.eye(len(self.times)))

    def covariance(self, t, a, t_obs, b) -> np.ndarray:
        """Cov(f^(a)(t), f^(b)(t_obs)) = (−1)^b k^(a+b)(t − t_obs) (broadcast)."""
        tau = t - t_obs
        orders = np.broadcast_to(a + b, np.broadcast(tau, a, b).shape)
        out = np.empty(orders.shape)
        tau = np.broadcast_to(tau, orders.shape)
        for n in np.unique(orders):
            mask = orders == n
            out[mask] = kernel_derivative(tau[mask], int(n), self.length_scale)
        return out * np.where(np.broadcast_to(b, orders.shape) % 2 == 1, -1.0, 1.0)

    def cross(self, t: float, order: int) -> np.ndarray:
        """(J,) Cov(f^(order)(t), observation j)."""
        return self.covariance(np.float64(t), np.int64(order), self.times, self.orders)

    def variance(self, t: float) -> float:
        """Posterior variance of f(t) (unit prior), ≥ 0."""
        k = self.cross(t, 0)
        return max(0.0, 1.0 - float(k @ self.K_inv @ k))


class GaussianProcessLeg(Leg):
    """The posterior mean (and variance) through one waypoint sequence."""

    def __init__(
        self,
        space,
        values,
        durations,
        *,
        length_scale,
        variance_length_scale,
        signal_variance,
        rest_at_ends: bool,
        owner: str,
    ):
        self.space = space
        self.base = values[0]
        # Segments of zero duration (equal waypoints timed by limits) are merged.
        keep = [0, *(k + 1 for k in range(len(durations)) if durations[k] > 0)]
        values = [values[k] for k in keep]
        durations = [durations[k - 1] for k in keep[1:]]
        coordinates = np.array([space.difference(values[0], value) for value in values])
        times = np.concatenate([[0.0], np.cumsum(durations)])
        self.duration = float(times[-1])
        self.waypoint_times = times
        if not durations:  # every waypoint the same: a leg that does not move
            self.signal_variance = np.zeros(space.rate_size)
            return
        mean_duration = self.duration / len(durations)
        self.length_scale = (
            LENGTH_SCALE_FACTOR * mean_duration if length_scale is None else float(length_scale)
        )
        if signal_variance is None:
            variance = np.var(coordinates, axis=0, ddof=1)
        else:
            variance = np.broadcast_to(signal_variance, (space.rate_size,)).astype(float)
        self.signal_variance = variance
        self.prior_mean = coordinates.mean(axis=0)
        obs_times = list(times)
        orders = [0] * len(times)
        data = list(coordinates - self.prior_mean)
        if rest_at_ends:
            zero = np.zeros(space.rate_size)
            for t in (times[0], times[-1]):
                for order in (1, 2):
                    obs_times.append(t)
                    orders.append(order)
                    data.append(zero)
        self.process = GaussianProcess1D(obs_times, orders, self.length_scale)
        # α = K⁻¹ y, one column per coordinate (the scale σ² cancels in the mean).
        data = np.array(data)
        self.alpha = self.process.K_inv @ data
        miss = np.max(np.abs(self.process.K @ self.alpha - data), axis=0)
        spread = np.ptp(coordinates, axis=0)
        if np.any(miss > MAX_MISS * spread):
            raise InvalidInputError(
                f"{owner}: length_scale={self.length_scale!r} s is too long for waypoints "
                f"{np.diff(times).tolist()!r} s apart: the mean misses an observation by "
                f"{float(np.max(miss)):.3g} (spread {float(np.max(spread)):.3g}); use a smaller "
                f"length scale"
            )
        self.variance_length_scale = (
            VARIANCE_LENGTH_SCALE_FACTOR * mean_duration
            if variance_length_scale is None
            else float(variance_length_scale)
        )
        self.variance_process = GaussianProcess1D(
            times, np.zeros(len(times), dtype=int), self.variance_length_scale
        )

    def tangent(self, t: float):
        """(c, ċ, c̈) of the posterior mean at leg time t."""
        gp = self.process
        c = self.prior_mean + gp.cross(t, 0) @ self.alpha
        return c, gp.cross(t, 1) @ self.alpha, gp.cross(t, 2) @ self.alpha

    def evaluate(self, t):
        if self.duration <= 0:
            zero = np.zeros(self.space.rate_size)
            return Sample(self.base, zero, zero.copy(), zero.copy())
        t = min(max(t, 0.0), self.duration)
        c, cdot, cddot = self.tangent(t)
        sample = self.space.kinematics(self.base, c, cdot, cddot)
        return sample._replace(variance=self.signal_variance * self.variance_process.variance(t))


class GaussianProcessTrajectory(WaypointTrajectory):
    """A Gaussian-process trajectory through waypoints, with its variance (and a weight).

    See the module documentation for the model and its hyperparameters.

    .. pydrake_system::

        name: GaussianProcessTrajectory
        input_ports:
        - start (with start_from_input=True)
        output_ports:
        - reference
        - active
        - variance
        - weight (with weight=)

    - ``variance``: posterior variance per tangent coordinate (m², rad²).
    - ``weight``: w₀ / (1 + variance / weight_variance) per coordinate, for
      a task's ``weight`` input port (only when ``weight`` is given).

    Args:
        waypoints: At least two values of the kind (see
            :class:`~ocra_drake.trajectories.base.WaypointTrajectory`).
        options: What every kind takes
            (:class:`~ocra_drake.trajectories.base.TrajectoryOptions`; or its
            fields as keywords); durations are the waypoint times.
        length_scale: ℓ of the mean, s; None for ½ × the mean segment duration.
        variance_length_scale: ℓ_v of the variance, s; None for ¼ × the mean
            segment duration.
        signal_variance: σ² per tangent coordinate (or one for all),
            units²; None for the waypoints' sample variance.
        rest_at_ends: Condition on zero rate and acceleration at the first
            and last waypoints.
        weight: w₀ (one for all or one per coordinate, ≥ 0) to add the
            ``weight`` output, or None.
        weight_variance: s² per coordinate (or one for all), units², > 0;
            None for 0.1 σ².
    """

    def __init__(
        self,
        *,
        waypoints,
        options=None,
        length_scale: float | None = None,
        variance_length_scale: float | None = None,
        signal_variance=None,
        rest_at_ends: bool = True,
        weight=None,
        weight_variance=None,
        **shared,
    ):
        self._gp_options = dict(
            length_scale=length_scale,
            variance_length_scale=variance_length_scale,
            signal_variance=signal_variance,
            weight=weight,
            weight_variance=weight_variance,
        )
        self.rest_at_ends = bool(rest_at_ends)
        super().__init__(waypoints=waypoints, options=options, **shared)
        n = self.rate_size
        self.variance_output = self.DeclareVectorOutputPort("variance", n, self._calc_variance)
        self.weight_output = None
        if self.weight is not None:
            self.weight_output = self.DeclareVectorOutputPort("weight", n, self._calc_weight)

    def check_options(self):
        owner, n = self._owner, self.rate_size
        options = self._gp_options
        for name in ("length_scale", "variance_length_scale"):
            value = positive_values(owner, name, options[name], 1)
            setattr(self, name, None if value is None else float(value.reshape(-1)[0]))
        self.signal_variance = _nonnegative(owner, "signal_variance", options["signal_variance"], n)
        self.weight = _nonnegative(owner, "weight", options["weight"], n)
        self.weight_variance = positive_values(
            owner, "weight_variance", options["weight_variance"], n
        )
        if self.weight is None and self.weight_variance is not None:
            raise InvalidInputError(f"{owner}: weight_variance needs weight= (the base weight w₀)")

    def make_leg(self, values, durations):
        return GaussianProcessLeg(
            self.space,
            values,
            self.segment_durations(values, durations),
            length_scale=self.length_scale,
            variance_length_scale=self.variance_length_scale,
            signal_variance=self.signal_variance,
            rest_at_ends=self.rest_at_ends,
            owner=self._owner,
        )

    def calc_weight(self, sample: Sample, leg: GaussianProcessLeg) -> np.ndarray:
        """w₀ / (1 + var / s²) per coordinate (w₀ where s² = 0)."""
        n = self.rate_size
        w0 = np.broadcast_to(self.weight, (n,))
        if self.weight_variance is None:
            scale = WEIGHT_VARIANCE_FACTOR * leg.signal_variance
        else:
            scale = np.broadcast_to(self.weight_variance, (n,))
        ratio = np.divide(sample.variance, scale, out=np.zeros(n), where=np.asarray(scale) > 0)
        return w0 / (1.0 + ratio)

    def _calc_variance(self, context, output):
        output.SetFromVector(self.sample(context).variance)

    def _calc_weight(self, context, output):
        output.SetFromVector(self.calc_weight(self.sample(context), self.plan(context).leg))


def _nonnegative(owner: str, name: str, value, size: int):
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: {name}={value!r}: expected numbers >= 0") from None
    if not (array.ndim == 0 or array.shape == (size,)):
        raise InvalidInputError(f"{owner}: {name}={value!r}: expected a scalar or {size} values")
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise InvalidInputError(f"{owner}: {name}={value!r}: every value must be finite and >= 0")
    return array


register_trajectory_kind(
    TrajectoryKind(
        name="gaussianProcess",
        system=GaussianProcessTrajectory,
        options={"lengthScale": TrajectoryOption("length_scale", "positive")},
    )
)

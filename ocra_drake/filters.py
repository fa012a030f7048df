"""Filters of the measured state, placed between a robot's sensors and the controller.

:class:`VelocityFilter` is the remedy for velocity noise: the PD laws of the
tasks multiply the measured ν by kd, so encoder noise on ν reaches the
torques directly (at 1 kHz, σ_ν = 0.01 rad/s on iCub's joints makes the
torque jump by about 1 N·m RMS from one tick to the next). A first-order
low-pass on ν removes most of that at the price of a small phase lag
(1/(2π f_c) s of delay at low frequencies: 8 ms at 20 Hz). Position noise
reaches the torques too, through the model (gravity torques change by about
100 N·m/rad at iCub's hips): the same filter can smooth the joint angles with
a higher cut-off of their own.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ocra_drake.exceptions import InvalidInputError


def low_pass_coefficient(cutoff_hz: float, period: float) -> float:
    """α of the sampled first-order low-pass y ← y + α (u − y) with cut-off ``cutoff_hz``.

    α = 1 − exp(−2π f_c T), the exact discretization of the continuous filter
    τ ẏ = u − y with τ = 1/(2π f_c), for an input held over each period T.
    """
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * period)


class VelocityFilter(LeafSystem):
    """A first-order low-pass filter on the velocities ν of a measured state [q; ν].

    .. pydrake_system::

        name: VelocityFilter
        input_ports:
        - state
        output_ports:
        - filtered_state

    ``filtered_state`` = [q; ν_f]: the positions pass through unchanged (but
    for the optional ``position_indices``, filtered the same way with their
    own cut-off ``position_cutoff_hz``), and every velocity (floating base
    included) is filtered, sampled every
    ``period``: at each sample time t_k the filter stores
    ν_f,k = ν_f,k−1 + α (ν_k − ν_f,k−1), with α = :func:`low_pass_coefficient`
    (cut-off ``cutoff_hz``). The output is ν_f,prev + α (ν − ν_f,prev) with the
    value stored at the last sample and the current input, so that a system
    sampled at the same times (the controller) reads ν_f,k at t_k, without a
    period of extra delay. The filter starts from the first velocity it sees
    (no start-up transient from 0).

    Args:
        num_positions: Size of q.
        num_velocities: Size of ν.
        cutoff_hz: Cut-off frequency f_c, Hz, > 0 and below the Nyquist
            frequency 1/(2 period).
        period: Sample period T, s (the controller's period), > 0.
        position_cutoff_hz: Cut-off for the positions ``position_indices``, Hz;
            0 (default) leaves every position unfiltered.
        position_indices: Indices in q of the positions to filter (joint
            angles: never a quaternion's components).

    Raises:
        InvalidInputError: for sizes, a cut-off or a period out of range.
    """

    def __init__(
        self,
        *,
        num_positions: int,
        num_velocities: int,
        cutoff_hz: float,
        period: float,
        position_cutoff_hz: float = 0.0,
        position_indices=(),
    ):
        super().__init__()
        for name, size in (("num_positions", num_positions), ("num_velocities", num_velocities)):
            if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 0:
                raise InvalidInputError(
                    f"VelocityFilter: {name}={size!r}: expected an integer >= 0"
                )
        if not (np.isfinite(period) and period > 0):
            raise InvalidInputError(f"VelocityFilter: period={period!r}: expected > 0 s")
        nyquist = 0.5 / period
        if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist):
            raise InvalidInputError(
                f"VelocityFilter: cutoff_hz={cutoff_hz!r}: expected in (0, {nyquist:g}) Hz "
                f"(below the Nyquist frequency of period {period!r} s)"
            )
        indices = np.asarray(position_indices, dtype=int).reshape(-1)
        if position_cutoff_hz != 0.0:
            if not (np.isfinite(position_cutoff_hz) and 0 < position_cutoff_hz < nyquist):
                raise InvalidInputError(
                    f"VelocityFilter: position_cutoff_hz={position_cutoff_hz!r}: expected 0 (off) "
                    f"or in (0, {nyquist:g}) Hz"
                )
            if indices.size == 0 or np.any((indices < 0) | (indices >= num_positions)):
                raise InvalidInputError(
                    f"VelocityFilter: position_indices={position_indices!r}: expected indices "
                    f"of q in [0, {num_positions}) (the joint positions to filter)"
                )
        else:
            indices = np.zeros(0, dtype=int)
        self.position_cutoff_hz = float(position_cutoff_hz)
        self.position_alpha = (
            low_pass_coefficient(position_cutoff_hz, period) if indices.size else 0.0
        )
        self._q_index = indices
        self.cutoff_hz = float(cutoff_hz)
        self.period = float(period)
        self.alpha = low_pass_coefficient(cutoff_hz, period)
        self._nq, self._nv = int(num_positions), int(num_velocities)
        self.state_input = self.DeclareVectorInputPort("state", self._nq + self._nv)
        # [ν_f (nv); q_f (filtered positions); started flag (1)]: after the last sample.
        size = self._nv + indices.size + 1
        self._state_index = self.DeclareDiscreteState(BasicVector(np.zeros(size)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.filtered_state_output = self.DeclareVectorOutputPort(
            "filtered_state", self._nq + self._nv, self._calc
        )

    def _filtered(self, context) -> tuple[np.ndarray, np.ndarray]:
        """The current output [q; ν_f] and the filter's values [ν_f; q_f] to store."""
        x = self.state_input.Eval(context).copy()
        held = context.get_discrete_state(self._state_index).get_value()
        nq, nv = self._nq, self._nv
        values = np.concatenate([x[nq:], x[self._q_index]])
        if held[-1] >= 0.5:
            previous = held[:-1]
            alpha = np.concatenate(
                [np.full(nv, self.alpha), np.full(self._q_index.size, self.position_alpha)]
            )
            values = previous + alpha * (values - previous)
        x[nq:] = values[:nv]
        x[self._q_index] = values[nv:]
        return x, values

    def _update(self, context, discrete_state) -> None:
        _, values = self._filtered(context)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(np.append(values, 1.0))

    def _calc(self, context, output) -> None:
        x, _ = self._filtered(context)
        output.SetFromVector(x)

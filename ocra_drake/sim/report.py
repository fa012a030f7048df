"""What a simulation run measured: :class:`SimReport` (the ``--json`` content) and its summary."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np


@dataclass
class TaskReport:
    """Error statistics of one task (m or rad; norms of the error vector)."""

    rms_error: float
    max_error: float
    final_error: float
    #: None when the run ended before the settle time.
    max_error_after_settle: float | None


@dataclass
class SimSeries:
    """Time series sampled after every simulator step (for plots).

    Attributes:
        time: (n,) s. task_errors: task name → (n,) error norms, m or rad.
        torque_ratio: (n,) max over joints of |τ|/limit. base_height: (n,) m.
    """

    time: np.ndarray
    task_errors: dict
    torque_ratio: np.ndarray
    base_height: np.ndarray


@dataclass
class SimReport:
    """What ``python -m ocra_drake.sim`` measured (the ``--json`` content).

    Errors are in m or rad, forces in N, times in s unless the name says ms.

    - ``min_normal_force_n``: the smallest total normal force under a support
      frame in contact, after the first 50 ms (the contact builds up).
    - ``max_foot_slip_m``: the largest horizontal displacement of a support
      frame (a frame carrying contacts) from its start.
    - ``max_torque_ratio``: max |τ| over the configured (scaled) limit.
    - ``max_joint_limit_violation_rad``: the largest excursion of an actuated
      joint past a position limit of the model (≤ 0 while inside: then minus
      the smallest distance to a limit); ``max_joint_velocity_ratio`` the
      largest |q̇|/limit. The worst joints are named in ``worst_joints``.
    - ``min_cop_margin_m``: the smallest distance of a support's centre of
      pressure, computed from the simulated plant's contact forces, to the
      edges of its declared support region (> 0 inside; null when no support
      has a region of three or more points).
    """

    taskset: list[str]
    duration_s: float
    simulated_s: float
    control_rate_hz: float
    solver: str
    completed: bool
    fell: bool
    fall_reason: str | None
    qp_failures: int
    max_torque_ratio: float
    min_normal_force_n: float
    max_foot_slip_m: float
    max_joint_limit_violation_rad: float
    max_joint_velocity_ratio: float
    min_cop_margin_m: float | None
    base_height_start_m: float
    base_height_min_m: float
    controller_time_ms: dict
    real_time_factor: float
    wall_time_s: float
    settle_time_s: float
    worst_joints: dict = field(default_factory=dict)
    tasks: dict = field(default_factory=dict)
    error: str | None = None
    #: Task-set warnings and start-up diagnostics, one message each.
    warnings: list = field(default_factory=list)
    #: The sampled time series (not part of the JSON).
    series: SimSeries | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.completed and not self.fell

    def to_json(self) -> str:
        fields = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "series"
        }
        return json.dumps(fields, indent=2, allow_nan=False, default=float)


def task_reports(times, errors: dict, settle_time: float) -> dict[str, TaskReport]:
    """Error statistics per task from the monitor's samples."""
    t = np.asarray(times)
    out = {}
    for name, values in errors.items():
        e = np.asarray(values)
        if e.size == 0:
            continue
        after = e[t >= settle_time]
        out[name] = TaskReport(
            rms_error=float(np.sqrt(np.mean(e**2))),
            max_error=float(e.max()),
            final_error=float(e[-1]),
            max_error_after_settle=float(after.max()) if after.size else None,
        )
    return out


def format_summary(report: SimReport) -> str:
    """The human-readable summary table printed at the end of a run."""
    verdict = (
        "OK"
        if report.ok
        else ("FELL: " + str(report.fall_reason) if report.fell else "FAILED: " + str(report.error))
    )
    ct = report.controller_time_ms
    ticks = max(1, round(report.simulated_s * report.control_rate_hz))
    cop = report.min_cop_margin_m
    worst = report.worst_joints
    lines = [
        f"ocra_drake.sim  {' '.join(report.taskset)}",
        f"  result            {verdict}",
        f"  simulated         {report.simulated_s:.3f} / {report.duration_s:.3f} s "
        f"(real-time factor {report.real_time_factor:.2f}, wall {report.wall_time_s:.1f} s)",
        f"  controller        {report.control_rate_hz:g} Hz, {report.solver}, "
        f"tick median {ct['median']:.3f} ms, p99 {ct['p99']:.3f} ms, max {ct['max']:.3f} ms",
        f"  QP failures       {report.qp_failures}"
        + (f" ({report.qp_failures / ticks:.0%} of {ticks} ticks)" if report.qp_failures else ""),
        f"  max |τ|/limit     {report.max_torque_ratio:.3f}",
        f"  joint limits      max excursion {report.max_joint_limit_violation_rad:+.4f} rad "
        f"({worst.get('position', '-')}), max |q̇|/limit {report.max_joint_velocity_ratio:.3f} "
        f"({worst.get('velocity', '-')})",
        f"  min foot normal   {report.min_normal_force_n:.1f} N",
        "  min CoP margin    " + ("-" if cop is None else f"{cop * 1e3:.1f} mm"),
        f"  max foot slip     {report.max_foot_slip_m * 1e3:.3f} mm",
        f"  base height       start {report.base_height_start_m:.3f} m, "
        f"min {report.base_height_min_m:.3f} m",
        "",
        f"  {'task':<28} {'rms':>10} {'max':>10} {'final':>10} "
        f"{'max t>' + format(report.settle_time_s, 'g') + 's':>10}   (m or rad)",
    ]
    for name, r in report.tasks.items():
        lines.append(
            f"  {name:<28} {r['rms_error']:>10.5f} {r['max_error']:>10.5f} "
            f"{r['final_error']:>10.5f} {_fmt(r['max_error_after_settle']):>10}"
        )
    return "\n".join(lines)


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.5f}"

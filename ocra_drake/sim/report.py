"""What a simulation run measured: :class:`SimReport` (the ``--json`` content) and its summary."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

#: Rule "QP failures": a run fails when its QP failed on more than this share
#: of the ticks outside a deliberate outage (``solver_outage``).
MAX_QP_FAILURE_SHARE = 0.01
#: Rule "slip": a run fails when a support frame slid more than this, m.
MAX_FOOT_SLIP = 5e-3
#: Rule "torque limits": a run fails when a torque exceeded its configured
#: limit by more than this fraction (rounding).
TORQUE_LIMIT_TOLERANCE = 1e-6
#: A task whose error never came below this (m or rad, the error's norm) never
#: reached its target: a warning, not a failure.
TASK_REACHED_TOLERANCE = 0.01


@dataclass
class TaskReport:
    """Error statistics of one task (m or rad; norms of the error vector)."""

    rms_error: float
    max_error: float
    final_error: float
    #: None when the run ended before the settle time.
    max_error_after_settle: float | None
    #: The smallest error of the run.
    min_error: float = 0.0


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
      frame (a frame carrying contacts) while it is a support: from where it
      was when its contacts were last switched on (or at the start).
    - ``contact_events``: each switch of a contact, ``{"time_s", "contact",
      "on"}`` (on: it became active; off: its deactivation started), in time
      order; ``feet``: per support frame, ``{"start", "end"}`` positions (m,
      world) and ``supported_slip_m``, its largest slip while a support.
    - ``controller``: the strategy ("wocra", "hocra" or "ghc").
    - ``limit_relaxations``: ticks whose QP the solver proved infeasible with
      the joint position and velocity limits and that were solved without them
      (weighted controller; see ``ControllerStatus.limit_relaxations``).
    - ``max_torque_ratio``: max |τ| over the configured (scaled) limit.
    - ``max_joint_limit_violation_rad``: the largest excursion of an actuated
      joint past a position limit of the model (≤ 0 while inside: then minus
      the smallest distance to a limit); ``max_joint_velocity_ratio`` the
      largest |q̇|/limit. The worst joints are named in ``worst_joints``.
    - ``min_cop_margin_m``: the smallest distance of a support's centre of
      pressure, computed from the simulated plant's contact forces, to the
      edges of its declared support region (> 0 inside; null when no support
      has a region of three or more points).
    - ``qp_failures``: every failed QP; ``qp_failures_unplanned`` those outside
      a deliberate ``solver_outage`` (whose ticks, ``outage_ticks``, all fail
      on purpose); ``timeouts`` the failed solves that ran out of the
      wall-clock budget ``solver_time_limit`` (0 without one: the default
      has none, so a run's result does not depend on the machine's load;
      they count as failures all the same); ``ticks``: controller ticks done.
    - ``fallback_ticks``: ticks that sent the fallback (HOLD or BALANCE),
      outage included; ``nan_ticks``: ticks whose torques were not finite.
    - ``tick_p999_ms``: the 99.9th percentile of the tick's wall time;
      ``max_solve_ms``: the longest solve call; ``solver_results``: how many
      ticks outside the outage ended with each Drake ``SolutionResult``
      (an infeasible QP "kInfeasibleConstraints", a solve out of its
      iteration limit "kIterationLimit", one out of its wall-clock budget
      "kSolverSpecificError").
    - ``lost_support``: each time a support frame lost its contact, as
      ``{"frame", "start_s", "duration_s"}``: its contacts were active in the
      controller, which commanded more than 5 % of the robot's weight on it,
      but the plant's contact results gave it a total normal force below 1 %
      of the robot's weight for 10 ms or more
      (:data:`~ocra_drake.sim.monitor.LOST_SUPPORT_FORCE_FRACTION`,
      :data:`~ocra_drake.sim.monitor.LOST_SUPPORT_MIN_DURATION`,
      :data:`~ocra_drake.sim.monitor.LOST_SUPPORT_COMMANDED_FRACTION`).
    - ``torque_change_rms_nm``: the RMS over ticks from 0.5 s on and over
      joints of τ_k − τ_(k−1), N·m (how much the command jitters).
    - ``com_offset_xy_max_m``, ``com_offset_xy_final_m``: the largest and the
      final horizontal distance of the simulated robot's centre of mass from
      its start; ``com_sag_m``: its largest drop below the start height.
    - per task, ``min_error`` besides the rms, max, final and after-settle errors.

    **The verdict** (``ok``, and the exit status of ``python -m ocra_drake.sim``):
    a run is OK when it completed, the robot did not fall (base below 70 % of
    its start height, or a link other than a support touching the ground),
    and none of these rules was broken, each a message in ``problems`` (and in
    ``warnings``):

    1. QP failures outside a deliberate outage on more than 1 % of those ticks
       (:data:`MAX_QP_FAILURE_SHARE`); fewer are a warning only;
    2. a tick with a non-finite torque (``nan_ticks`` > 0);
    3. a torque above its configured limit (``max_torque_ratio`` > 1);
    4. a support that lost its contact (``lost_support`` not empty);
    5. a support frame that slid more than 5 mm (:data:`MAX_FOOT_SLIP`).

    A task whose error never came below 1 cm or 0.01 rad
    (:data:`TASK_REACHED_TOLERANCE`) never reached its target: a warning in
    ``warnings``, not a failure (an unreachable target is the task set's
    business, not the controller's).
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
    ticks: int = 0
    qp_failures_unplanned: int = 0
    timeouts: int = 0
    outage_ticks: int = 0
    fallback_ticks: int = 0
    nan_ticks: int = 0
    tick_p999_ms: float = 0.0
    max_solve_ms: float = 0.0
    lost_support: list = field(default_factory=list)
    torque_change_rms_nm: float = 0.0
    com_offset_xy_max_m: float = 0.0
    com_offset_xy_final_m: float = 0.0
    com_sag_m: float = 0.0
    solver_results: dict = field(default_factory=dict)
    controller: str = "wocra"
    limit_relaxations: int = 0
    contact_events: list = field(default_factory=list)
    feet: dict = field(default_factory=dict)
    #: The broken rules of the verdict, one message each (also in ``warnings``).
    problems: list = field(default_factory=list)
    #: The sampled time series (not part of the JSON).
    series: SimSeries | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """Completed, did not fall, and broke none of the rules (see the class doc)."""
        return self.completed and not self.fell and not self.problems

    def to_json(self) -> str:
        fields = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "series"
        }
        fields["ok"] = self.ok
        return json.dumps(fields, indent=2, allow_nan=False, default=float)


def judge(report: SimReport) -> tuple[list[str], list[str]]:
    """The rules of the verdict (see :class:`SimReport`): (problems, warnings).

    ``problems`` are the broken rules (each makes the run fail); ``warnings``
    what is worth knowing but not a failure (a few QP failures, a task that
    never reached its target).
    """
    problems, warnings = [], []
    planned_ticks = report.outage_ticks
    ticks = max(1, report.ticks - planned_ticks)
    failures = report.qp_failures_unplanned
    share = failures / ticks
    where = " outside the deliberate outage" if planned_ticks else ""
    timeouts = (
        f", {report.timeouts} of them out of the solver's time budget" if report.timeouts else ""
    )
    if share > MAX_QP_FAILURE_SHARE:
        problems.append(
            f"the QP failed on {failures} of {ticks} ticks{where} ({share:.1%}; at most "
            f"{MAX_QP_FAILURE_SHARE:.0%} allowed{timeouts}); the fallback ran "
            f"{report.fallback_ticks} ticks"
        )
    elif failures:
        warnings.append(
            f"the QP failed on {failures} of {ticks} ticks{where} ({share:.2%}, within the "
            f"{MAX_QP_FAILURE_SHARE:.0%} allowed{timeouts})"
        )
    if report.nan_ticks:
        problems.append(f"{report.nan_ticks} ticks sent non-finite torques")
    if report.max_torque_ratio > 1.0 + TORQUE_LIMIT_TOLERANCE:
        problems.append(
            f"a torque exceeded its limit: max |τ|/limit {report.max_torque_ratio:.3f} > 1"
        )
    for loss in report.lost_support:
        problems.append(
            f"support {loss['frame']!r} lost its contact at t={loss['start_s']:.3f} s for "
            f"{loss['duration_s'] * 1e3:.0f} ms while its contacts were active (normal force "
            "below 1 % of the weight)"
        )
    if report.max_foot_slip_m > MAX_FOOT_SLIP:
        problems.append(
            f"a support slid {report.max_foot_slip_m * 1e3:.1f} mm (more than "
            f"{MAX_FOOT_SLIP * 1e3:g} mm)"
        )
    for name, task in report.tasks.items():
        if task["min_error"] > TASK_REACHED_TOLERANCE:
            warnings.append(
                f"task {name!r} never reached its target: its error never came below "
                f"{TASK_REACHED_TOLERANCE:g} (smallest {task['min_error']:.4f} m or rad)"
            )
    return problems, warnings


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
            min_error=float(e.min()),
        )
    return out


def format_summary(report: SimReport) -> str:
    """The human-readable summary table printed at the end of a run."""
    if report.ok:
        verdict = "OK"
    elif report.fell:
        verdict = "FELL: " + str(report.fall_reason)
    elif report.error is not None or not report.completed:
        verdict = "FAILED: " + str(report.error)
    else:
        verdict = f"WENT WRONG: {len(report.problems)} rule(s) broken (see below)"
    ct = report.controller_time_ms
    ticks = max(1, round(report.simulated_s * report.control_rate_hz))
    cop = report.min_cop_margin_m
    worst = report.worst_joints
    lines = [
        f"ocra_drake.sim  {' '.join(report.taskset)}",
        f"  result            {verdict}",
        f"  simulated         {report.simulated_s:.3f} / {report.duration_s:.3f} s "
        f"(real-time factor {report.real_time_factor:.2f}, wall {report.wall_time_s:.1f} s)",
        f"  controller        {report.controller}, {report.control_rate_hz:g} Hz, {report.solver}, "
        f"tick median {ct['median']:.3f} ms, p99 {ct['p99']:.3f} ms, max {ct['max']:.3f} ms",
        f"  QP failures       {report.qp_failures}"
        + (f" ({report.qp_failures / ticks:.0%} of {ticks} ticks)" if report.qp_failures else "")
        + (
            f", {report.qp_failures_unplanned} outside the deliberate outage"
            if report.outage_ticks
            else ""
        )
        + f"; fallback {report.fallback_ticks} ticks, NaN torques {report.nan_ticks} ticks"
        + (
            f"; joint limits relaxed on {report.limit_relaxations} ticks"
            if report.limit_relaxations
            else ""
        ),
        f"  tick p99.9        {report.tick_p999_ms:.3f} ms, "
        f"max solve {report.max_solve_ms:.3f} ms, "
        f"tick-to-tick Δτ {report.torque_change_rms_nm:.3g} N·m RMS",
        f"  max |τ|/limit     {report.max_torque_ratio:.3f}",
        f"  joint limits      max excursion {report.max_joint_limit_violation_rad:+.4f} rad "
        f"({worst.get('position', '-')}), max |q̇|/limit {report.max_joint_velocity_ratio:.3f} "
        f"({worst.get('velocity', '-')})",
        f"  min foot normal   {report.min_normal_force_n:.1f} N",
        "  min CoP margin    " + ("-" if cop is None else f"{cop * 1e3:.1f} mm"),
        f"  max foot slip     {report.max_foot_slip_m * 1e3:.3f} mm",
        f"  base height       start {report.base_height_start_m:.3f} m, "
        f"min {report.base_height_min_m:.3f} m",
        f"  CoM offset        horizontal max {report.com_offset_xy_max_m * 1e3:.1f} mm, "
        f"final {report.com_offset_xy_final_m * 1e3:.1f} mm, sag {report.com_sag_m * 1e3:.1f} mm",
    ]
    if report.contact_events:
        on = sum(1 for e in report.contact_events if e["on"])
        lines.append(
            f"  contact switches  {len(report.contact_events) - on} off, {on} on; supports moved "
            + ", ".join(
                f"{frame} {np.linalg.norm(np.subtract(f['end'], f['start'])[:2]) * 1e2:.1f} cm"
                for frame, f in report.feet.items()
                if f["start"] is not None
            )
        )
    lines += [
        "",
        f"  {'task':<28} {'rms':>10} {'max':>10} {'final':>10} "
        f"{'max t>' + format(report.settle_time_s, 'g') + 's':>10}   (m or rad)",
    ]
    for name, r in report.tasks.items():
        lines.append(
            f"  {name:<28} {r['rms_error']:>10.5f} {r['max_error']:>10.5f} "
            f"{r['final_error']:>10.5f} {_fmt(r['max_error_after_settle']):>10}"
        )
    for problem in report.problems:
        lines.append(f"  problem: {problem}")
    return "\n".join(lines)


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.5f}"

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
#: Rule "falling": the robot is falling at the end when, over the last
#: :data:`~ocra_drake.sim.monitor.FALLING_WINDOW` s, its base stayed tilted more
#: than this from its start orientation, degrees, ...
FALLING_TILT_DEG = 30.0
#: ... and tilted further by at least this much, degrees; or when ...
FALLING_TILT_GROWTH_DEG = 1.0
#: ... its capture point stayed outside the support (the convex hull of the points
#: where the robot touches the ground) by more than this, m, and moved away from it.
FALLING_CAPTURE_POINT_OUTSIDE = 0.02
#: Rule "task errors": a task fails when its error exceeded its tolerance on more
#: than this share of the samples after its settle time.
MAX_SHARE_ABOVE_TOLERANCE = 0.5
#: Rule "task errors" after a push or a solver outage: the tasks are held against
#: their tolerances only from this long after its end, s (the robot recovers first).
PUSH_RECOVERY_TIME = 2.0
#: Rule "chatter": a run fails when the median, over the windows of
#: :data:`~ocra_drake.sim.monitor.CHATTER_WINDOW` s after 0.5 s, of the RMS
#: tick-to-tick torque change exceeds this, N·m (measured: standing iCub 1e-5, with the
#: robustness suite's sensor noise 0.09, after a 130 N push 0.005; posture kp 1e5 near
#: its stability edge 1.3).
CHATTER_LIMIT_NM = 0.5
#: Rule "lost support": a loss of contact is a warning only when the support
#: regained its contact before the end, within this time, s, and the task set
#: does not ask for strict contact (``<verdict strictContact="true"/>``).
MAX_RECOVERED_LOSS = 0.25


def _default_tolerances() -> dict:
    """The default error tolerance of each task type, by configuration class:
    (tolerance, unit) of the task's error norm."""
    from ocra_drake.tasks.angular_momentum import AngularMomentumTaskConfig
    from ocra_drake.tasks.cartesian import CartesianTaskConfig
    from ocra_drake.tasks.com import ComTaskConfig
    from ocra_drake.tasks.contact_wrench import ContactWrenchTaskConfig
    from ocra_drake.tasks.full_posture import FullPostureTaskConfig
    from ocra_drake.tasks.joint_torque import JointTorqueTaskConfig
    from ocra_drake.tasks.orientation import OrientationTaskConfig
    from ocra_drake.tasks.partial_posture import PartialPostureTaskConfig
    from ocra_drake.tasks.pose import PoseTaskConfig

    return {
        ComTaskConfig: (0.02, "m"),
        CartesianTaskConfig: (0.03, "m"),
        PoseTaskConfig: (0.05, "m and rad"),
        OrientationTaskConfig: (0.1, "rad"),
        PartialPostureTaskConfig: (0.2, "rad"),
        FullPostureTaskConfig: (0.5, "rad"),
        AngularMomentumTaskConfig: (1.0, "N·m·s"),
        ContactWrenchTaskConfig: (20.0, "N or N·m"),
        JointTorqueTaskConfig: (5.0, "N·m"),
    }


def task_tolerances(taskset) -> dict[str, tuple[float | None, float | None, str]]:
    """Each task's (tolerance, settle time or None, unit) for the "task errors" rule.

    The task set's ``<tolerance task="NAME" error="..." settleTime="..."/>``
    elements set a task's own; the others get their type's default
    (:func:`_default_tolerances`: CoM 0.02 m, Cartesian 0.03 m, Pose 0.05,
    Orientation 0.1 rad, PartialPosture 0.2 rad, FullPosture 0.5 rad (norms of
    the error vector), AngularMomentum 1 N·m·s, ContactWrench 20, JointTorque
    5 N·m); a task of a type without a default has none (tolerance None). A
    settle time None means the run's (``SimScenario.settle_time``).
    """
    defaults = _default_tolerances()
    declared = dict(getattr(taskset, "tolerances", {}) or {})
    out = {}
    for spec, config in zip(taskset.tasks, taskset.configs, strict=False):
        default = next((v for k, v in defaults.items() if isinstance(config, k)), (None, ""))
        tolerance, unit = default
        settle = None
        if spec.name in declared:
            tolerance, settle = declared[spec.name]
        out[spec.name] = (tolerance, settle, unit)
    return out


@dataclass
class TaskReport:
    """Error statistics of one task (norms of the error vector, in ``unit``).

    Attributes:
        rms_error: RMS of the error over the run.
        max_error: Its largest value.
        final_error: Its value at the end.
        max_error_after_settle: Its largest value after the settle time (None
            when the run ended before it).
        min_error: Its smallest value.
        min_error_after_settle: Its smallest value after the settle time (None
            when the run ended before it).
        tolerance: The error the task may keep after its settle time (its type's
            default or the task set's ``<tolerance>``), or None.
        settle_time_s: The task's settle time, s.
        share_above_tolerance: The fraction of the samples after the settle time
            with an error above the tolerance (None: no tolerance or no sample).
        unit: The error's unit ("m", "rad", ...).
    """

    rms_error: float
    max_error: float
    final_error: float
    max_error_after_settle: float | None
    min_error: float = 0.0
    min_error_after_settle: float | None = None
    tolerance: float | None = None
    settle_time_s: float = 0.0
    share_above_tolerance: float | None = None
    unit: str = ""


@dataclass
class SimSeries:
    """Time series sampled during the run (every monitor sample; for plots).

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
      ``{"frame", "start_s", "duration_s", "recovered"}``: its contacts were
      active in the controller, which commanded more than 5 % of the robot's
      weight on it, but the plant's contact results gave it a total normal force
      below 1 % of the robot's weight for 10 ms or more
      (:data:`~ocra_drake.sim.monitor.LOST_SUPPORT_FORCE_FRACTION`,
      :data:`~ocra_drake.sim.monitor.LOST_SUPPORT_MIN_DURATION`,
      :data:`~ocra_drake.sim.monitor.LOST_SUPPORT_COMMANDED_FRACTION`);
      ``recovered``: the contact came back before the end of the run.
    - ``ground_touches``: each body that is not a support (no contact of the task
      set is on it) and touched the ground, ``{"body", "time_s"}`` (its first touch).
    - ``torque_change_rms_nm``: the RMS over ticks from 0.5 s on and over
      joints of τ_k − τ_(k−1), N·m (how much the command jitters);
      ``chatter``: the same over windows of 0.1 s, ``{"window_s", "windows",
      "median_rms_nm", "max_rms_nm"}``.
    - ``falling``: the robot over the last 0.2 s of the run (null for a fixed
      base): ``window_start_s``, ``window_end_s``, the base tilt from its start
      orientation at the window's start and end and its smallest (degrees,
      ``tilt_*_deg``), and the signed distance of the capture point
      ξ = c + ċ/√(g/h) (c the CoM, h its height above the ground contacts) to
      the support, the convex hull of the points where the robot touches the
      ground (> 0 inside, m; null when nothing touches it):
      ``capture_point_margin_start_m``, ``..._end_m``, ``..._max_m``, and the
      CoM's ``com_margin_end_m``. ``max_base_tilt_deg``: the largest base tilt.
    - ``com_offset_xy_max_m``, ``com_offset_xy_final_m``: the largest and the
      final horizontal distance of the simulated robot's centre of mass from
      its start; ``com_sag_m``: its largest drop below the start height.
    - per task (``tasks``), :class:`TaskReport`'s figures: the rms, max, final,
      min and after-settle errors, its ``tolerance``, ``settle_time_s`` and
      ``share_above_tolerance``.
    - ``strict_contact``: the task set asks that no support lose its contact
      (``<verdict strictContact="true"/>``).
    - ``events_left_out``: contact switches and losses of support not listed
      (each list holds at most :data:`~ocra_drake.sim.monitor.MAX_EVENTS`).

    **The verdict** (``ok``, and the exit status of ``python -m ocra_drake.sim``):
    a run is OK when it completed, the robot did not fall and none of the rules
    below was broken, each broken rule a message in ``problems`` (and in
    ``warnings``). ``fell``: the base went below 70 % of its start height
    (:data:`~ocra_drake.sim.monitor.FALL_HEIGHT_FRACTION`; the run stops there),
    or the robot is falling at the end (rule 6). The rules:

    1. QP failures outside a deliberate outage on more than 1 % of those ticks
       (:data:`MAX_QP_FAILURE_SHARE`); fewer are a warning only;
    2. a tick with a non-finite torque (``nan_ticks`` > 0);
    3. a torque above its configured limit (``max_torque_ratio`` > 1);
    4. a support that lost its contact (``lost_support``) and did not regain it
       within 0.25 s (:data:`MAX_RECOVERED_LOSS`) before the end, or any loss
       when the task set asks for strict contact; a loss that was recovered is
       a warning;
    5. a support frame that slid more than 5 mm (:data:`MAX_FOOT_SLIP`);
    6. falling at the end: over the last 0.2 s, the base stayed tilted more than
       30° from its start orientation and tilted further by 1° or more
       (:data:`FALLING_TILT_DEG`, :data:`FALLING_TILT_GROWTH_DEG`), or the
       capture point stayed more than 2 cm outside the support and ended farther
       from it than it started (:data:`FALLING_CAPTURE_POINT_OUTSIDE`): the
       robot cannot stop its CoM over its feet;
    7. a task whose error exceeded its tolerance on more than half of the
       samples after its settle time (:data:`MAX_SHARE_ABOVE_TOLERANCE`;
       :func:`task_tolerances`; after a push or a solver outage, the settle time
       is at least 2 s after its end, :data:`PUSH_RECOVERY_TIME`; a task whose
       samples after it span less than 0.1 s is not judged,
       :data:`~ocra_drake.sim.monitor.MIN_SETTLED_SPAN`); a task that ends above
       its tolerance on fewer is a warning;
    8. chatter: the median over 0.1 s windows of the RMS tick-to-tick torque
       change above 0.5 N·m (:data:`CHATTER_LIMIT_NM`), a command jumping far
       more than a steady controller's (1e-5 N·m for standing iCub, 0.09 with
       sensor noise).

    A body that is not a declared support touching the ground (e.g. the other
    foot of a task set with contacts on one sole) is a warning, not a fall.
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
    ground_touches: list = field(default_factory=list)
    torque_change_rms_nm: float = 0.0
    chatter: dict = field(default_factory=dict)
    falling: dict | None = None
    max_base_tilt_deg: float = 0.0
    strict_contact: bool = False
    events_left_out: int = 0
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
    #: Whether the robot has a floating base (False: welded to the world, e.g. the arm:
    #: no supports, base height or CoM rows in the summary, no base-height panel).
    floating_base: bool = True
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


def falling_reason(falling: dict | None) -> str | None:
    """Rule 6 of the verdict (see :class:`SimReport`): why the robot is falling at the
    end of the run, or None when it is not (or for a fixed base, ``falling`` None)."""
    if not falling:
        return None
    reasons = []
    growth = falling["tilt_end_deg"] - falling["tilt_start_deg"]
    if falling["tilt_min_deg"] > FALLING_TILT_DEG and growth >= FALLING_TILT_GROWTH_DEG:
        reasons.append(
            f"the base tilt stayed above {FALLING_TILT_DEG:g}° and grew from "
            f"{falling['tilt_start_deg']:.0f}° to {falling['tilt_end_deg']:.0f}°"
        )

    def margin(key):  # None: nothing touches the ground (no support at all)
        value = falling[key]
        return -np.inf if value is None else value

    start, end = margin("capture_point_margin_start_m"), margin("capture_point_margin_end_m")
    if margin("capture_point_margin_max_m") < -FALLING_CAPTURE_POINT_OUTSIDE and end <= start:
        where = (
            "nothing touches the ground"
            if not np.isfinite(end)
            else f"the capture point ended {-end * 1e2:.1f} cm outside the support"
        )
        reasons.append(
            f"{where}, more than {FALLING_CAPTURE_POINT_OUTSIDE * 1e2:g} cm outside all "
            "along and moving away"
        )
    if not reasons:
        return None
    return (
        f"falling at the end of the run (t={falling['window_start_s']:.3f}-"
        f"{falling['window_end_s']:.3f} s): " + "; ".join(reasons)
    )


def judge(report: SimReport) -> tuple[list[str], list[str]]:
    """The rules of the verdict (see :class:`SimReport`): (problems, warnings).

    ``problems`` are the broken rules (each makes the run fail); ``warnings``
    what is worth knowing but not a failure (a few QP failures, a recovered
    loss of contact, a body that is not a support touching the ground, a task
    that ended above its tolerance).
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
        recovered = loss.get("recovered", False)
        message = (
            f"support {loss['frame']!r} lost its contact at t={loss['start_s']:.3f} s for "
            f"{loss['duration_s'] * 1e3:.0f} ms while its contacts were active (normal force "
            "below 1 % of the weight)"
        )
        if not recovered:
            problems.append(message + " and had not regained it at the end")
        elif loss["duration_s"] > MAX_RECOVERED_LOSS:
            problems.append(
                message + f", longer than the {MAX_RECOVERED_LOSS * 1e3:.0f} ms a recovered "
                "loss may last"
            )
        elif report.strict_contact:
            problems.append(message + " (the task set asks for strict contact)")
        else:
            warnings.append(message + "; it regained it")
    if report.max_foot_slip_m > MAX_FOOT_SLIP:
        problems.append(
            f"a support slid {report.max_foot_slip_m * 1e3:.1f} mm (more than "
            f"{MAX_FOOT_SLIP * 1e3:g} mm)"
        )
    reason = falling_reason(report.falling)
    if reason is not None:
        problems.append(f"the robot is {reason}")
    for name, task in report.tasks.items():
        share = task.get("share_above_tolerance")
        if share is None:
            continue
        tolerance, unit = task["tolerance"], task.get("unit", "")
        figures = (
            f"(tolerance {tolerance:g} {unit}; after t={task['settle_time_s']:g} s: smallest "
            f"{task['min_error_after_settle']:.4g}, largest {task['max_error_after_settle']:.4g}, "
            f"final {task['final_error']:.4g})"
        )
        if share > MAX_SHARE_ABOVE_TOLERANCE:
            problems.append(
                f"task {name!r} did not hold its target: its error was above its tolerance on "
                f"{share:.0%} of the time after its settle time {figures}"
            )
        elif task["final_error"] > tolerance:
            warnings.append(f"task {name!r} ended above its tolerance {figures}")
    median = report.chatter.get("median_rms_nm") if report.chatter else None
    if median is not None and median > CHATTER_LIMIT_NM:
        problems.append(
            f"the torques chatter: the tick-to-tick change is {median:.3g} N·m RMS (median "
            f"over {report.chatter['windows']} windows of {report.chatter['window_s']:g} s), "
            f"more than {CHATTER_LIMIT_NM:g} N·m"
        )
    for touch in report.ground_touches:
        warnings.append(
            f"{touch['body']} touched the ground at t={touch['time_s']:.3f} s but carries no "
            "contact of the task set (not a declared support)"
        )
    if report.events_left_out:
        warnings.append(
            f"{report.events_left_out} contact switches or losses of support were not listed "
            "(each list is capped)"
        )
    return problems, warnings


def task_reports(stats: dict, units: dict | None = None) -> dict[str, TaskReport]:
    """Error statistics per task from the monitor's running statistics
    (:class:`~ocra_drake.sim.monitor.ErrorStats`, by task name)."""
    units = units or {}
    out = {}
    for name, st in stats.items():
        if st.count == 0:
            continue
        after = st.count_after_settle > 0
        out[name] = TaskReport(
            rms_error=float(np.sqrt(st.sum_sq / st.count)),
            max_error=float(st.max),
            final_error=float(st.final),
            max_error_after_settle=float(st.max_after_settle) if after else None,
            min_error=float(st.min),
            min_error_after_settle=float(st.min_after_settle) if after else None,
            tolerance=st.tolerance,
            settle_time_s=st.settle_time,
            share_above_tolerance=st.share_above_tolerance,
            unit=units.get(name, ""),
        )
    return out


def limit_distance(excursion_rad: float) -> str:
    """The joint-limit row's words for ``max_joint_limit_violation_rad``: a distance, inside
    or past the limit ("0.1700 rad inside the nearest limit", not "max excursion -0.17")."""
    if excursion_rad <= 0.0:
        return f"{-excursion_rad:.4f} rad inside the nearest limit at the closest"
    return f"{excursion_rad:.4f} rad PAST a limit at the worst"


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
        f"tick-to-tick Δτ {report.torque_change_rms_nm:.3g} N·m RMS"
        + (
            f" (median window {report.chatter['median_rms_nm']:.3g})"
            if report.chatter.get("median_rms_nm") is not None
            else ""
        ),
        f"  max |τ|/limit     {report.max_torque_ratio:.3f}",
        f"  joint limits      {limit_distance(report.max_joint_limit_violation_rad)} "
        f"({worst.get('position', '-')}), max |q̇|/limit {report.max_joint_velocity_ratio:.3f} "
        f"({worst.get('velocity', '-')})",
    ]
    if report.floating_base:
        lines += [
            f"  min foot normal   {report.min_normal_force_n:.1f} N",
            "  min CoP margin    " + ("-" if cop is None else f"{cop * 1e3:.1f} mm"),
            f"  max foot slip     {report.max_foot_slip_m * 1e3:.3f} mm",
            f"  base height       start {report.base_height_start_m:.3f} m, "
            f"min {report.base_height_min_m:.3f} m",
            f"  CoM offset        horizontal max {report.com_offset_xy_max_m * 1e3:.1f} mm, "
            f"final {report.com_offset_xy_final_m * 1e3:.1f} mm, "
            f"sag {report.com_sag_m * 1e3:.1f} mm",
        ]
    else:
        lines.append("  base              fixed (welded to the world): no supports, base or CoM")
    falling = report.falling
    if falling:
        cp = falling["capture_point_margin_end_m"]
        lines.append(
            f"  at the end        base tilt {falling['tilt_end_deg']:.1f}° (max "
            f"{report.max_base_tilt_deg:.1f}°), capture point "
            + ("- (nothing on the ground)" if cp is None else f"{cp * 1e3:+.1f} mm")
            + " from the support's edge (+ inside)"
        )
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
        f"  {'task':<28} {'rms':>10} {'max':>10} {'final':>10} {'max settled':>11} "
        f"{'tolerance':>9} {'above':>5}  (settled: after each task's settle time)",
    ]
    for name, r in report.tasks.items():
        share = r.get("share_above_tolerance")
        lines.append(
            f"  {name:<28} {r['rms_error']:>10.5f} {r['max_error']:>10.5f} "
            f"{r['final_error']:>10.5f} {_fmt(r['max_error_after_settle']):>11} "
            f"{_fmt(r.get('tolerance'), 'g'):>9} {'-' if share is None else f'{share:.0%}':>5}"
            f"  {r.get('unit', '')}"
        )
    for problem in report.problems:
        lines.append(f"  problem: {problem}")
    return "\n".join(lines)


def _fmt(value, spec: str = ".5f") -> str:
    return "-" if value is None else format(value, spec)

"""The run monitor: what ``ocra_drake.sim`` measures during a run (every 5 ms).

Everything it looks at comes from the robot and the task set, not from
iCub's names: the base is the plant's floating base body (a fixed-base robot
cannot fall), the supports are the frames of the task set's contacts, the
support regions are the convex hulls of their contact points (or a planar
contact's rectangle), and the limits are the control model's.

Its memory does not grow with the run's length: task errors are kept as
running statistics (:class:`ErrorStats`), the tick times as a histogram
(:class:`LogHistogram`), the plotted series decimated to at most
:data:`SERIES_CAPACITY` samples (:class:`DecimatedSeries`), the state used by
the falling rule only over the last :data:`FALLING_WINDOW` s, and the event
lists are capped at :data:`MAX_EVENTS` entries each.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from pydrake.systems.framework import EventStatus

from ocra_drake.sim.disturbances import in_outage_of

#: A fall: the base lower than this fraction of its start height.
FALL_HEIGHT_FRACTION = 0.7
#: The robot starts with its sole spheres exactly touching the ground, so the
#: contact forces build up during the first steps: force and centre-of-pressure
#: figures are taken after this time, s.
CONTACT_SETTLE_TIME = 0.05
#: A support carrying less than this fraction of the robot's weight has no
#: meaningful centre of pressure.
COP_MIN_LOAD_FRACTION = 0.05
#: A support whose contacts are active but whose measured normal force stays
#: below this fraction of the robot's weight (about 3 N for iCub) ...
LOST_SUPPORT_FORCE_FRACTION = 0.01
#: ... for at least this long, s, has lost its contact (a shorter dip is a bounce),
#: if the controller meanwhile counts on it: its commanded normal force on the support
#: is above this fraction of the weight (a support the controller unloads on purpose,
#: e.g. a foot about to step, may leave the ground).
LOST_SUPPORT_MIN_DURATION = 0.01
LOST_SUPPORT_COMMANDED_FRACTION = 0.05
#: The tick-to-tick torque change is measured from this time on, s (the first
#: ticks build the torques up from zero).
TORQUE_CHANGE_START = 0.5
#: The falling rule looks at the last this many seconds of the run (or the whole
#: run when it is shorter).
FALLING_WINDOW = 0.2
#: The task-error rule judges a task only when its samples after its settle time span
#: at least this long, s (a run that ends at the settle time is not judged on one sample).
MIN_SETTLED_SPAN = 0.1
#: Standard gravity, m/s² (the capture point's ω = √(g / h)).
GRAVITY = 9.81
#: At most this many samples of the plotted series are kept (decimated by 2
#: each time the buffer fills).
SERIES_CAPACITY = 4096
#: The chatter figure: the RMS tick-to-tick torque change over windows of this many
#: seconds (after :data:`TORQUE_CHANGE_START`).
CHATTER_WINDOW = 0.1
#: At most this many entries are kept in each event list (contact switches,
#: losses of support); the number left out is counted.
MAX_EVENTS = 1000
#: The monitor samples the robot (pose, contacts, supports, task errors) every this many
#: seconds, s; the controller's ticks (status, torques) and the joints are booked at every
#: step. At 200 Hz a sample costs a fraction of a 1 ms plant step; per step it cost as much.
SAMPLE_PERIOD = 0.005


class LogHistogram:
    """Counts of positive values in logarithmic bins: percentiles in constant memory.

    The bins cover [``low``, ``high``) with ``per_decade`` bins per decade
    (the default 200: a percentile within 1.2 % of the exact one); values
    below or above go to the first or the last bin. The largest value is kept
    exactly.

    Args:
        low: Lower edge of the first bin (the values' unit).
        high: Upper edge of the last bin.
        per_decade: Bins per factor of 10.
    """

    def __init__(self, low: float = 1e-7, high: float = 1e3, per_decade: int = 200):
        self.low = float(low)
        self.per_decade = int(per_decade)
        self.counts = np.zeros(round(math.log10(high / low) * per_decade), dtype=np.int64)
        self.count = 0
        self.max = 0.0

    def add(self, value: float) -> None:
        value = float(value)
        if not math.isfinite(value):
            return
        self.count += 1
        self.max = max(self.max, value)
        if value <= self.low:
            index = 0
        else:
            index = min(int(math.log10(value / self.low) * self.per_decade), self.counts.size - 1)
        self.counts[index] += 1

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0-100): the geometric centre of its bin (0 when empty),
        never above the largest value."""
        if self.count == 0:
            return 0.0
        rank = max(1, math.ceil(q / 100.0 * self.count))
        index = int(np.searchsorted(np.cumsum(self.counts), rank))
        centre = self.low * 10.0 ** ((index + 0.5) / self.per_decade)
        return min(centre, self.max)


class DecimatedSeries:
    """Time series of several channels, at most ``capacity`` samples of each.

    Every ``stride``-th sample is kept; when the buffer is full every other
    kept sample is dropped and the stride doubles, so that the samples stay
    evenly spread over the whole run in constant memory.

    Args:
        channels: The channel names (each sample gives one value per channel).
        capacity: The largest number of samples kept (even, ≥ 2).
    """

    def __init__(self, channels, capacity: int = SERIES_CAPACITY):
        if capacity < 2 or capacity % 2:
            raise ValueError(f"capacity={capacity!r}: expected an even number >= 2")
        self.channels = list(channels)
        self.capacity = int(capacity)
        self.data = np.empty((self.capacity, 1 + len(self.channels)))
        self.size = 0
        self.stride = 1
        self._seen = 0

    def add(self, time: float, values) -> None:
        """Offers one sample (time, then one value per channel, in channel order)."""
        keep = self._seen % self.stride == 0
        self._seen += 1
        if not keep:
            return
        if self.size == self.capacity:
            self.data[: self.capacity // 2] = self.data[0 : self.capacity : 2]
            self.size = self.capacity // 2
            self.stride *= 2
            if (self._seen - 1) % self.stride:
                return
        self.data[self.size, 0] = time
        self.data[self.size, 1:] = values
        self.size += 1

    @property
    def time(self) -> np.ndarray:
        return self.data[: self.size, 0].copy()

    def channel(self, name: str) -> np.ndarray:
        return self.data[: self.size, 1 + self.channels.index(name)].copy()


class ErrorStats:
    """Running statistics of one task's error norm (constant memory).

    Args:
        settle_time: Samples from this time on count as "after the settle time", s.
        tolerance: The error the task may keep after its settle time (its
            unit), or None for no tolerance.
    """

    def __init__(self, settle_time: float, tolerance: float | None):
        self.settle_time = float(settle_time)
        self.tolerance = tolerance
        self.count = 0
        self.sum_sq = 0.0
        self.max = -np.inf
        self.min = np.inf
        self.final = np.nan
        self.max_after_settle = -np.inf
        self.min_after_settle = np.inf
        self.count_after_settle = 0
        self.count_above_tolerance = 0
        #: The first and the last sample time after the settle time, s.
        self.first_after_settle = np.inf
        self.last_after_settle = -np.inf

    def add(self, t: float, error: float) -> None:
        if not math.isfinite(error):
            return
        self.count += 1
        self.sum_sq += error * error
        self.max = max(self.max, error)
        self.min = min(self.min, error)
        self.final = error
        if t >= self.settle_time - 1e-12:
            self.first_after_settle = min(self.first_after_settle, t)
            self.last_after_settle = t
            self.count_after_settle += 1
            self.max_after_settle = max(self.max_after_settle, error)
            self.min_after_settle = min(self.min_after_settle, error)
            if self.tolerance is not None and error > self.tolerance:
                self.count_above_tolerance += 1

    @property
    def share_above_tolerance(self) -> float | None:
        """The fraction of the samples after the settle time whose error exceeded the
        tolerance (None without a tolerance, or when the samples after the settle time
        span less than :data:`MIN_SETTLED_SPAN`: too short a time to judge)."""
        if self.tolerance is None or self.count_after_settle == 0:
            return None
        if self.last_after_settle - self.first_after_settle < MIN_SETTLED_SPAN - 1e-9:
            return None
        return self.count_above_tolerance / self.count_after_settle


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (n, 2) points."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(polygon: np.ndarray, point: np.ndarray) -> float:
    """Signed distance from ``point`` to the edges of a CCW convex polygon: > 0 inside,
    < 0 outside (then at least the distance to the polygon)."""
    margins = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)  # inward for CCW
        margins.append(float(normal @ (point - a)))
    return min(margins)


class _Support:
    """A robot frame that carries contacts: its body, region and the start of its pose."""

    def __init__(self, plant, frame_name: str, contacts):
        self.frame = plant.GetFrameByName(frame_name)
        self.body = self.frame.body().index()
        self.contacts = contacts
        first = contacts[0]
        # 2-D coordinates in the first contact's frame C (x_C, y_C): the contact plane.
        self.R_FC = first.term.R_FC
        self.p_FC = np.asarray(first.config.p_FC, dtype=float)
        points_F = np.vstack([c.term.support_points() for c in contacts])
        uv = (points_F - self.p_FC) @ self.R_FC
        self.polygon = convex_hull_2d(uv[:, :2])
        if len(self.polygon) < 3 or _area(self.polygon) < 1e-8:
            self.polygon = None
        self.start = None
        self.end = None
        #: Where it was when it last became a support (None: not a support now).
        self.anchor = None
        #: Its largest horizontal slip while a support, m.
        self.slip = 0.0


def _area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def support_margin(points: np.ndarray, point: np.ndarray) -> float:
    """Signed distance, m, from ``point`` (2,) to the convex hull of ``points`` (n, 2):
    > 0 inside (the distance to the nearest edge), < 0 outside (minus the distance to
    the hull); a hull of one or two points (a point, a segment) has no inside.

    With no point at all (nothing touches the ground) it is −inf.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if points.shape[0] == 0:
        return -np.inf
    hull = convex_hull_2d(points)
    if len(hull) >= 3 and _area(hull) > 1e-10:
        inside = polygon_margin(hull, point)
        if inside >= 0.0:
            return inside
    return -min(
        _segment_distance(point, a, b) for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True)
    )


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    length_sq = float(ab @ ab)
    s = 0.0 if length_sq == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / length_sq))
    return float(np.linalg.norm(p - (a + s * ab)))


def base_tilt(R_WB: np.ndarray, R_WB0: np.ndarray) -> float:
    """The angle, rad, between the world vertical seen from the base now and at the start
    (a turn about the vertical does not tilt)."""
    up_now = R_WB.T[:, 2]
    up_start = R_WB0.T[:, 2]
    return float(np.arccos(np.clip(up_now @ up_start, -1.0, 1.0)))


class RunMonitor:
    """Collects the run's figures: the controller's ticks at every step, the robot every
    :data:`SAMPLE_PERIOD` (a Simulator monitor).

    Args:
        diagram: The whole simulated Diagram.
        plant: The simulated plant.
        controller: The :class:`~ocra_drake.server.WholeBodyController` in it.
        model_instance: The robot's model instance in ``plant``.
        settle_time: Errors after this time are reported separately, s (a task's
            own settle time, from the task set's ``<tolerance>``, overrides it).
        outage: (start, duration) in s of a deliberate solver outage, or None:
            the ticks in it are counted apart (``outage_ticks``,
            ``planned_failures``). Time-outs (``timeouts``) are the
            controller's own count (``ControllerStatus.timeouts``; only with a
            ``solver_time_limit``).
        end_time: When the run is planned to end, s: the falling rule's window
            is the last :data:`FALLING_WINDOW` s before it. None: the window
            follows the latest step.
        tolerances: Task name → (tolerance, settle time or None): the error the
            task may keep after its settle time (see
            :func:`ocra_drake.sim.report.task_tolerances`); tasks not in it have
            no tolerance.
        series_capacity: At most this many samples of the plotted series.
        sample_period: How often the robot is sampled, s (see :data:`SAMPLE_PERIOD`;
            0: at every step). The step at ``end_time`` is always sampled.
    """

    def __init__(
        self,
        diagram,
        plant,
        controller,
        model_instance,
        settle_time,
        outage=None,
        *,
        end_time: float | None = None,
        tolerances: dict | None = None,
        series_capacity: int = SERIES_CAPACITY,
        sample_period: float = SAMPLE_PERIOD,
    ):
        if not sample_period >= 0.0:
            raise ValueError(f"sample_period={sample_period!r}: expected a period >= 0 s")
        self.diagram, self.plant, self.controller = diagram, plant, controller
        self.sample_period = float(sample_period)
        self._next_sample = 0.0
        self.model_instance = model_instance
        self.settle_time = settle_time
        self.end_time = end_time
        model = controller.model
        floating = [
            plant.get_body(b)
            for b in plant.GetFloatingBaseBodies()
            if plant.get_body(b).model_instance() == model_instance
        ]
        self.base = floating[0] if floating else None
        by_frame: dict[str, list] = {}
        for contact in controller.contacts.values():
            by_frame.setdefault(contact.frame_name, []).append(contact)
        self.supports = [_Support(plant, name, cs) for name, cs in by_frame.items()]
        self.support_bodies = {s.body for s in self.supports}
        self.world = plant.world_body().index()
        self.weight = model.total_mass * 9.81
        self.limits = controller.controller.torque_upper
        self.q_index = model.actuated_position_indices
        self.v_index = model.actuated_velocity_indices
        self.q_lower = model.position_lower[self.q_index]
        self.q_upper = model.position_upper[self.q_index]
        self.v_limit = np.minimum(
            -model.velocity_lower[self.v_index], model.velocity_upper[self.v_index]
        )
        self.joint_names = model.actuated_joint_names
        tolerances = dict(tolerances or {})
        self.error_stats = {}
        for name in controller.tasks:
            tolerance, own_settle = tolerances.get(name, (None, None))
            self.error_stats[name] = ErrorStats(
                settle_time if own_settle is None else own_settle, tolerance
            )
        self.series = DecimatedSeries(
            ["torque_ratio", "base_height", *(f"error:{n}" for n in controller.tasks)],
            capacity=series_capacity,
        )
        self.tick_times = LogHistogram()
        self.last_tick = 0
        self.samples = 0
        self.max_torque_ratio = 0.0
        self.min_normal_force = np.inf
        self.max_slip = 0.0
        self.max_joint_limit_violation = -np.inf
        self.worst_limit_joint = None
        self.max_velocity_ratio = 0.0
        self.worst_velocity_joint = None
        self.min_cop_margin = np.inf
        self.base_start = None
        self.base_min = np.inf
        self._R_WB0 = None
        self.max_tilt = 0.0
        self.fell = False
        self.fall_reason = None
        self.qp_failures = 0
        self.limit_relaxations = 0
        # Per tick.
        self.period = controller.controller.period
        self.outage = None if not outage else (outage[0], outage[0] + outage[1])
        self.max_solve_time = 0.0
        self.solver_results: dict[str, int] = {}
        self.planned_failures = 0
        self.timeouts = 0
        self.outage_ticks = 0
        self.fallback_ticks = 0
        self.nan_ticks = 0
        self._last_tau = None
        self._torque_change_sq = 0.0
        self._torque_change_count = 0
        # Chatter: the RMS tick-to-tick change of each CHATTER_WINDOW of ticks.
        self.chatter_windows = LogHistogram(low=1e-9, high=1e6)
        self._window_sq = 0.0
        self._window_count = 0
        self._window_ticks = 0
        # Centre of mass of the simulated robot.
        self.com_start = None
        self.com_offset_xy_max = 0.0
        self.com_offset_xy_final = 0.0
        self.com_sag = 0.0
        # The falling rule's window: (t, tilt rad, capture-point margin m, CoM margin m).
        self.falling_window: deque = deque()
        # Lost supports: frame → time its force went below the threshold (None: it has force).
        self._low_since: dict[str, float | None] = {s.frame.name(): None for s in self.supports}
        self._by_name = {s.frame.name(): s for s in self.supports}
        self.lost_support: list[dict] = []
        self._open_loss: dict[str, dict] = {}
        self.contact_events: list[dict] = []
        self.events_left_out = 0
        self._contact_on: dict[str, bool] = {}
        #: Bodies that are not supports and touched the ground: name → first time, s.
        self.ground_touches: dict[str, float] = {}
        # Where each support's force variables sit in the controller's contact_forces output.
        ctrl = controller.controller
        offsets, start = {}, 0
        for block in ctrl.layout.force_blocks():
            size = ctrl.layout.sizes[block]
            offsets[block.contact] = slice(start, start + size)
            start += size
        self._force_slices = {
            s.frame.name(): [offsets[c.get_name()] for c in s.contacts if c.get_name() in offsets]
            for s in self.supports
        }

    @property
    def ticks(self) -> int:
        return self.last_tick

    @property
    def torque_change_rms(self) -> float:
        """RMS over ticks (from :data:`TORQUE_CHANGE_START`) and joints of τ_k − τ_k−1, N·m."""
        if self._torque_change_count == 0:
            return 0.0
        return float(np.sqrt(self._torque_change_sq / self._torque_change_count))

    @property
    def chatter_window_ticks(self) -> int:
        """Ticks per window of the chatter figure (:data:`CHATTER_WINDOW` s)."""
        return max(2, round(CHATTER_WINDOW / self.period))

    def _tick(self, status, tau) -> None:
        """Books one controller tick (its status and the torques it sent)."""
        from ocra_drake.controllers.fallback import ControlMode

        self.tick_times.add(status.tick_time)
        self.max_solve_time = max(self.max_solve_time, float(status.solve_time))
        t_tick = (status.ticks - 1) * self.period
        in_outage = in_outage_of(self.outage, t_tick)
        if in_outage:
            self.outage_ticks += 1
        else:
            result = status.solver_result
            self.solver_results[result] = self.solver_results.get(result, 0) + 1
        if not status.success and in_outage:
            self.planned_failures += 1
        if status.mode in (ControlMode.HOLD, ControlMode.BALANCE):
            self.fallback_ticks += 1
        finite = bool(np.all(np.isfinite(tau)))
        if not finite:
            self.nan_ticks += 1
        if finite and self._last_tau is not None and t_tick >= TORQUE_CHANGE_START:
            change = tau - self._last_tau
            squares = float(change @ change)
            self._torque_change_sq += squares
            self._torque_change_count += change.size
            self._window_sq += squares
            self._window_count += change.size
            self._window_ticks += 1
            if self._window_ticks >= self.chatter_window_ticks:
                self.chatter_windows.add(math.sqrt(self._window_sq / self._window_count))
                self._window_sq = self._window_count = self._window_ticks = 0
        self._last_tau = tau.copy() if finite else None

    def _book_event(self, entries: list, entry: dict) -> bool:
        """Appends ``entry`` unless the list holds :data:`MAX_EVENTS` already."""
        if len(entries) >= MAX_EVENTS:
            self.events_left_out += 1
            return False
        entries.append(entry)
        return True

    def __call__(self, root_context):
        diagram, plant, wbc = self.diagram, self.plant, self.controller
        t = root_context.get_time()
        plant_context = diagram.GetSubsystemContext(plant, root_context)
        ctrl_context = diagram.GetSubsystemContext(wbc, root_context)
        status = wbc.GetOutputPort("status").Eval(ctrl_context)
        tau = wbc.GetOutputPort("actuation").Eval(ctrl_context)
        if status.ticks > self.last_tick:
            self.last_tick = status.ticks
            self._tick(status, tau)
        self.qp_failures = status.total_failures
        self.limit_relaxations = status.limit_relaxations
        self.timeouts = status.timeouts
        # Non-finite torques are counted apart (nan_ticks); the ratio is that of the others.
        ratios = np.abs(tau) / self.limits
        torque_ratio = float(np.max(np.where(np.isfinite(ratios), ratios, 0.0)))
        self.max_torque_ratio = max(self.max_torque_ratio, torque_ratio)

        self._joints(plant.GetPositionsAndVelocities(plant_context, self.model_instance))
        if not self._sample_due(t):
            return EventStatus.Succeeded()
        z = np.nan
        tilt = 0.0
        if self.base is not None:
            X_WB = self.base.EvalPoseInWorld(plant_context)
            z = X_WB.translation()[2]
            R_WB = X_WB.rotation().matrix()
            if self.base_start is None:
                self.base_start = z
                self._R_WB0 = R_WB
            self.base_min = min(self.base_min, z)
            tilt = base_tilt(R_WB, self._R_WB0)
            self.max_tilt = max(self.max_tilt, tilt)
            if z < FALL_HEIGHT_FRACTION * self.base_start and not self.fell:
                self.fell = True
                self.fall_reason = (
                    f"base height {z:.3f} m at t={t:.3f} s, below "
                    f"{FALL_HEIGHT_FRACTION:.0%} of its start height {self.base_start:.3f} m"
                )
        self._contact_switches(ctrl_context, t)
        for support in self.supports:
            p = support.frame.CalcPoseInWorld(plant_context).translation()
            if support.start is None:
                support.start = p
            support.end = p
            if self._support_active(support.frame.name(), ctrl_context):
                if support.anchor is None:  # a support again: slip counts from here
                    support.anchor = p
                slip = float(np.linalg.norm((p - support.anchor)[:2]))
                support.slip = max(support.slip, slip)
                self.max_slip = max(self.max_slip, slip)
            else:
                support.anchor = None
        com, com_velocity = self._com(plant_context)
        ground_points = self._contacts(plant_context, ctrl_context, t)
        if self.base is not None and self._in_falling_window(t):
            self._falling_sample(t, tilt, com, com_velocity, ground_points)

        self.samples += 1
        errors = []
        for name, task in wbc.tasks.items():
            task_context = wbc.GetSubsystemContext(task, ctrl_context)
            error = float(np.linalg.norm(task.error_output.Eval(task_context)))
            self.error_stats[name].add(t, error)
            errors.append(error)
        self.series.add(t, [torque_ratio, float(z), *errors])
        return EventStatus.Succeeded()

    def _sample_due(self, t: float) -> bool:
        """Whether the robot is sampled at this step: every :attr:`sample_period` and at
        the end time."""
        at_end = self.end_time is not None and t >= self.end_time - 1e-9
        if t < self._next_sample - 1e-9 and not at_end:
            return False
        if self.sample_period > 0.0:
            # The next multiple of the period after t (no drift over a long run).
            self._next_sample = (math.floor(t / self.sample_period + 1e-6) + 1) * self.sample_period
        return True

    def _in_falling_window(self, t: float) -> bool:
        return self.end_time is None or t >= self.end_time - FALLING_WINDOW - 1e-9

    def _falling_sample(self, t, tilt, com, com_velocity, ground_points) -> None:
        """Books the falling rule's figures at one step of its window: the base tilt, the
        signed distances of the CoM's and of the capture point's ground projections to
        the convex hull of the points where the robot touches the ground."""
        points = np.asarray(ground_points).reshape(-1, 3)
        ground_z = float(points[:, 2].mean()) if len(points) else 0.0
        height = max(float(com[2]) - ground_z, 1e-3)
        omega = math.sqrt(GRAVITY / height)
        capture_point = com[:2] + com_velocity[:2] / omega
        self.falling_window.append(
            (
                t,
                tilt,
                support_margin(points[:, :2], capture_point),
                support_margin(points[:, :2], com[:2]),
            )
        )
        while self.falling_window and self.falling_window[0][0] < t - FALLING_WINDOW - 1e-9:
            self.falling_window.popleft()

    def falling(self) -> dict | None:
        """The falling rule's figures over the last :data:`FALLING_WINDOW` s (None for a
        fixed-base robot or before any step): the window's span, the base tilt at its
        start and end (degrees), and the capture point's and the CoM's signed distances to
        the support (the hull of the ground contact points; > 0 inside, m) at its start,
        end and their largest over the window.

        See :func:`ocra_drake.sim.report.falling_problem` for the rule.
        """
        if not self.falling_window:
            return None
        first, last = self.falling_window[0], self.falling_window[-1]
        margins = [sample[2] for sample in self.falling_window]
        tilts = [sample[1] for sample in self.falling_window]

        def finite(x):
            return float(x) if math.isfinite(x) else None

        return {
            "window_start_s": float(first[0]),
            "window_end_s": float(last[0]),
            "tilt_start_deg": math.degrees(first[1]),
            "tilt_end_deg": math.degrees(last[1]),
            "tilt_min_deg": math.degrees(min(tilts)),
            "capture_point_margin_start_m": finite(first[2]),
            "capture_point_margin_end_m": finite(last[2]),
            "capture_point_margin_max_m": finite(max(margins)),
            "com_margin_end_m": finite(last[3]),
        }

    def _joints(self, x: np.ndarray) -> None:
        nq = self.plant.num_positions(self.model_instance)
        q, v = x[:nq][self.q_index], x[nq:][self.v_index]
        excess = np.maximum(q - self.q_upper, self.q_lower - q)
        worst = int(np.argmax(excess))
        if excess[worst] > self.max_joint_limit_violation:
            self.max_joint_limit_violation = float(excess[worst])
            self.worst_limit_joint = self.joint_names[worst]
        ratio = np.abs(v) / self.v_limit
        worst = int(np.argmax(ratio))
        if ratio[worst] > self.max_velocity_ratio:
            self.max_velocity_ratio = float(ratio[worst])
            self.worst_velocity_joint = self.joint_names[worst]

    def _com(self, plant_context):
        """Books the CoM offsets; returns the CoM's position and velocity (world, m, m/s)."""
        instances = [self.model_instance]
        p = self.plant.CalcCenterOfMassPositionInWorld(plant_context, instances)
        if self.com_start is None:
            self.com_start = p.copy()
        d = p - self.com_start
        self.com_offset_xy_final = float(np.linalg.norm(d[:2]))
        self.com_offset_xy_max = max(self.com_offset_xy_max, self.com_offset_xy_final)
        self.com_sag = max(self.com_sag, float(-d[2]))
        v = None
        if self._in_falling_window(plant_context.get_time()):
            v = self.plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context, instances)
        return p, v

    def _contact_switches(self, ctrl_context, t: float) -> None:
        """Books each contact switch: its ``active`` value in effect crossing ½ (the
        middle of its ramp, either way)."""
        wbc = self.controller
        for name, contact in wbc.contacts.items():
            context = wbc.GetSubsystemContext(contact, ctrl_context)
            on = bool(contact.parameters.get(context, "active")[0] > 0.5)
            was = self._contact_on.get(name)
            if was is not None and on != was:
                self._book_event(self.contact_events, {"time_s": t, "contact": name, "on": on})
            self._contact_on[name] = on

    def feet(self) -> dict:
        """Per support frame: start and end positions (m) and its largest slip as a support."""
        return {
            s.frame.name(): {
                "start": [float(v) for v in s.start] if s.start is not None else None,
                "end": [float(v) for v in s.end] if s.end is not None else None,
                "supported_slip_m": float(s.slip),
            }
            for s in self.supports
        }

    def _support_active(self, name: str, ctrl_context) -> bool:
        wbc = self.controller
        return any(
            c.is_active(wbc.GetSubsystemContext(c, ctrl_context))
            for c in self._by_name[name].contacts
        )

    def _commanded_load(self, name: str, ctrl_context) -> float:
        """The controller's total normal force on a support (its QP's; 0 after a failed QP)."""
        forces = self.controller.GetOutputPort("contact_forces").Eval(ctrl_context)
        total = 0.0
        for rows in self._force_slices[name]:
            f = forces[rows].reshape(-1, 3)  # world axes, force on the robot: z is up
            total += float(np.nansum(f[:, 2]))
        return total

    def _lost_support(self, support, load: float, ctrl_context, t: float) -> None:
        name = support.frame.name()
        low = (
            load < LOST_SUPPORT_FORCE_FRACTION * self.weight
            and self._support_active(name, ctrl_context)
            and self._commanded_load(name, ctrl_context)
            > LOST_SUPPORT_COMMANDED_FRACTION * self.weight
        )
        since = self._low_since[name]
        if not low:
            self._low_since[name] = None
            entry = self._open_loss.pop(name, None)
            if entry is not None:
                entry["recovered"] = True
            return
        if since is None:
            self._low_since[name] = since = t
        if t - since >= LOST_SUPPORT_MIN_DURATION - 1e-9:
            entry = self._open_loss.get(name)
            if entry is None:
                entry = {"frame": name, "start_s": since, "duration_s": 0.0, "recovered": False}
                self._open_loss[name] = entry
                self._book_event(self.lost_support, entry)
            entry["duration_s"] = t - since

    def _contacts(self, plant_context, ctrl_context, t: float) -> list:
        """Books the contact figures; returns the points where the robot touches the
        ground (world, m)."""
        plant = self.plant
        contacts = plant.get_contact_results_output_port().Eval(plant_context)
        normal: dict = {}
        moment: dict = {}
        points = []
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            if self.world not in (a, b):
                continue  # the robot touching itself
            robot_body, sign = (b, 1.0) if a == self.world else (a, -1.0)
            if robot_body not in self.support_bodies:
                name = plant.get_body(robot_body).name()
                self.ground_touches.setdefault(name, t)
            # contact_force() is the force on body B.
            f_n = sign * info.contact_force()[2]
            normal[robot_body] = normal.get(robot_body, 0.0) + f_n
            moment[robot_body] = moment.get(robot_body, 0.0) + f_n * info.contact_point()
            points.append(info.contact_point())
        if t < CONTACT_SETTLE_TIME:
            return points
        for support in self.supports:
            load = normal.get(support.body, 0.0)
            self._lost_support(support, load, ctrl_context, t)
            if support.body in normal:
                self.min_normal_force = min(self.min_normal_force, load)
            if support.polygon is None or load < COP_MIN_LOAD_FRACTION * self.weight:
                continue
            p_WCop = moment[support.body] / load
            X_WF = support.frame.CalcPoseInWorld(plant_context)
            uv = (X_WF.inverse().multiply(p_WCop) - support.p_FC) @ support.R_FC
            self.min_cop_margin = min(self.min_cop_margin, polygon_margin(support.polygon, uv[:2]))
        return points

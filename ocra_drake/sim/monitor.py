"""The run monitor: what ``ocra_drake.sim`` measures after every simulator step.

Everything it looks at comes from the robot and the task set, not from
iCub's names: the base is the plant's floating base body (a fixed-base robot
cannot fall), the supports are the frames of the task set's contacts, the
support regions are the convex hulls of their contact points (or a planar
contact's rectangle), and the limits are the control model's.
"""

from __future__ import annotations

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


class RunMonitor:
    """Collects the run's figures after every simulator step (a Simulator monitor).

    Args:
        diagram: The whole simulated Diagram.
        plant: The simulated plant.
        controller: The :class:`~ocra_drake.server.WholeBodyController` in it.
        model_instance: The robot's model instance in ``plant``.
        settle_time: Errors after this time are reported separately, s.
        outage: (start, duration) in s of a deliberate solver outage, or None:
            the ticks in it are counted apart (``outage_ticks``,
            ``planned_failures``). Time-outs (``timeouts``) are the
            controller's own count (``ControllerStatus.timeouts``; only with a
            ``solver_time_limit``).
    """

    def __init__(
        self,
        diagram,
        plant,
        controller,
        model_instance,
        settle_time,
        outage=None,
    ):
        self.diagram, self.plant, self.controller = diagram, plant, controller
        self.model_instance = model_instance
        self.settle_time = settle_time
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
        self.errors = {name: [] for name in controller.tasks}
        self.times: list[float] = []
        self.torque_ratios: list[float] = []
        self.base_heights: list[float] = []
        self.tick_times: list[float] = []
        self.last_tick = 0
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
        self.fell = False
        self.fall_reason = None
        self.qp_failures = 0
        self.limit_relaxations = 0
        # Per tick.
        self.period = controller.controller.period
        self.outage = None if not outage else (outage[0], outage[0] + outage[1])
        self.solve_times: list[float] = []
        self.solver_results: dict[str, int] = {}
        self.planned_failures = 0
        self.timeouts = 0
        self.outage_ticks = 0
        self.fallback_ticks = 0
        self.nan_ticks = 0
        self._last_tau = None
        self._torque_change_sq = 0.0
        self._torque_change_count = 0
        # Centre of mass of the simulated robot.
        self.com_start = None
        self.com_offset_xy_max = 0.0
        self.com_offset_xy_final = 0.0
        self.com_sag = 0.0
        # Lost supports: frame → time its force went below the threshold (None: it has force).
        self._low_since: dict[str, float | None] = {s.frame.name(): None for s in self.supports}
        self._by_name = {s.frame.name(): s for s in self.supports}
        self.lost_support: list[dict] = []
        self._open_loss: dict[str, dict] = {}
        self.contact_events: list[dict] = []
        self._contact_on: dict[str, bool] = {}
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

    def _tick(self, status, tau) -> None:
        """Books one controller tick (its status and the torques it sent)."""
        from ocra_drake.controllers.fallback import ControlMode

        self.tick_times.append(status.tick_time)
        self.solve_times.append(status.solve_time)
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
            self._torque_change_sq += float(change @ change)
            self._torque_change_count += change.size
        self._last_tau = tau.copy() if finite else None

    def __call__(self, root_context):
        diagram, plant, wbc = self.diagram, self.plant, self.controller
        t = root_context.get_time()
        plant_context = diagram.GetSubsystemContext(plant, root_context)
        ctrl_context = diagram.GetSubsystemContext(wbc, root_context)
        status = wbc.GetOutputPort("status").Eval(ctrl_context)
        tau = wbc.GetOutputPort("torques").Eval(ctrl_context)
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
        z = np.nan
        if self.base is not None:
            z = self.base.EvalPoseInWorld(plant_context).translation()[2]
            if self.base_start is None:
                self.base_start = z
            self.base_min = min(self.base_min, z)
            if z < FALL_HEIGHT_FRACTION * self.base_start and not self.fell:
                self.fell, self.fall_reason = True, f"base height {z:.3f} m at t={t:.3f} s"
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
        self._com(plant_context)
        self._contacts(plant_context, ctrl_context, t)

        self.times.append(t)
        self.torque_ratios.append(torque_ratio)
        self.base_heights.append(float(z))
        for name, task in wbc.tasks.items():
            task_context = wbc.GetSubsystemContext(task, ctrl_context)
            self.errors[name].append(float(np.linalg.norm(task.error_output.Eval(task_context))))
        return EventStatus.Succeeded()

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

    def _com(self, plant_context) -> None:
        p = self.plant.CalcCenterOfMassPositionInWorld(plant_context, [self.model_instance])
        if self.com_start is None:
            self.com_start = p.copy()
        d = p - self.com_start
        self.com_offset_xy_final = float(np.linalg.norm(d[:2]))
        self.com_offset_xy_max = max(self.com_offset_xy_max, self.com_offset_xy_final)
        self.com_sag = max(self.com_sag, float(-d[2]))

    def _contact_switches(self, ctrl_context, t: float) -> None:
        """Books each contact switch: its ``active`` value in effect crossing ½ (the
        middle of its ramp, either way)."""
        wbc = self.controller
        for name, contact in wbc.contacts.items():
            context = wbc.GetSubsystemContext(contact, ctrl_context)
            on = bool(contact.parameters.get(context, "active")[0] > 0.5)
            was = self._contact_on.get(name)
            if was is not None and on != was:
                self.contact_events.append({"time_s": t, "contact": name, "on": on})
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
            self._open_loss.pop(name, None)
            return
        if since is None:
            self._low_since[name] = since = t
        if t - since >= LOST_SUPPORT_MIN_DURATION - 1e-9:
            entry = self._open_loss.get(name)
            if entry is None:
                entry = {"frame": name, "start_s": since, "duration_s": 0.0}
                self._open_loss[name] = entry
                self.lost_support.append(entry)
            entry["duration_s"] = t - since

    def _contacts(self, plant_context, ctrl_context, t: float) -> None:
        plant = self.plant
        contacts = plant.get_contact_results_output_port().Eval(plant_context)
        normal: dict = {}
        moment: dict = {}
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            robot_body, sign = (b, 1.0) if a == self.world else (a, -1.0)
            if robot_body not in self.support_bodies and not self.fell:
                name = plant.get_body(robot_body).name()
                self.fell, self.fall_reason = True, f"{name} touched the ground at t={t:.3f} s"
            # contact_force() is the force on body B.
            f_n = sign * info.contact_force()[2]
            normal[robot_body] = normal.get(robot_body, 0.0) + f_n
            moment[robot_body] = moment.get(robot_body, 0.0) + f_n * info.contact_point()
        if t < CONTACT_SETTLE_TIME:
            return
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

    def task_errors_after(self, time: float) -> dict[str, np.ndarray]:
        t = np.array(self.times)
        return {name: np.array(values)[t >= time] for name, values in self.errors.items()}

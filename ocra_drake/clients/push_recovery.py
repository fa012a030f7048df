"""Push recovery: a step where the capture point goes, taken with the stepping machinery.

:class:`PushRecoveryClient` is a :class:`~ocra_drake.clients.stepping.SteppingClient`
(the same ports, phases and sensed touch-down: contact off, swing, touch-down,
contact on) that watches the robot's capture point ξ = c + ċ/ω every period:

- standing or between steps, when ξ is more than ``trigger_margin`` outside the
  soles' support polygon, a recovery step starts at once, toward ξ predicted at
  touch-down (ξ_land = p + (ξ − p) e^(ω T)), clamped into the stance sole's
  reachable, collision-free box; the swing sole is the one that leaves ξ_land
  deepest inside the new support;
- during a swing, when the planned landing would leave ξ_land outside, the swing
  is re-targeted (a quintic from where the sole is);
- after a touch-down, the other sole steps while ξ is still outside (at most
  ``max_steps`` in a row), else the CoM reference goes where ξ is and the
  stepping client's settle and shift bring the CoM between the soles.

With no planned step (``steps: 0``) the client starts done and holds the CoM where
it is. Everything it decides is in its discrete state. :func:`add_push_recovery`
adds it to a Diagram like :func:`~ocra_drake.clients.stepping.add_stepping`. The
manual and measured figures: docs/balance.md.
"""

# No "from __future__ import annotations": Drake's yaml_load_typed reads the
# configuration's field types, which must stay real types.

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus

from ocra_drake.balance import (
    capture_point,
    convex_hull,
    lip_omega,
    nearest_point,
    polygon_margin,
    shrink_polygon,
)
from ocra_drake.clients import stepping
from ocra_drake.clients.stepping import (
    StepPhase,
    SteppingClient,
    SteppingConfig,
    SwingTiming,
    add_stepping,
)
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.rotations import quaternion_to_matrix

# The stepping client's state, and this client's after it.
_PHASE, _SWING, _T0 = stepping._PHASE, stepping._SWING, stepping._T0
_STEP = stepping._STEP
_COM1 = stepping._COM1
_FOOT0, _LEFT, _RIGHT = stepping._FOOT0, stepping._LEFT, stepping._RIGHT
_TARGET = stepping._TARGET
_BASE = stepping._SIZE
_RECOVERING = _BASE  # 1 while the step under way is a recovery step
_IN_A_ROW = _BASE + 1  # recovery steps since the capture point was last inside
_RETARGETED = _BASE + 2  # 1 when the swing follows its re-targeted quintic
_T_R = _BASE + 3  # swing time of the re-targeting, s
_DURATION = _BASE + 4  # the quintic's duration, s
_P0 = slice(_BASE + 5, _BASE + 7)  # its start: displacement, velocity, acceleration
_V0 = slice(_BASE + 7, _BASE + 9)
_A0 = slice(_BASE + 9, _BASE + 11)
_PF = slice(_BASE + 11, _BASE + 13)  # its end displacement
_RECOVERIES = _BASE + 13  # recovery steps taken
_ADAPTATIONS = _BASE + 14  # swings re-targeted
_SIZE = _BASE + 15

#: The shortest re-targeted quintic, s (a later re-target would ask too much of the foot).
MIN_RETARGET_TIME = 0.1
#: A re-target moves the landing at least this far, m (smaller changes are left alone).
RETARGET_THRESHOLD = 0.01
#: The CoM reference after a recovery: the capture point, this far inside the support, m.
RECENTER_MARGIN = 0.02


@dataclass
class PushRecoveryConfig:
    """When and how the client steps (m, s, m/s); defaults for iCub (also the
    ``push_recovery:`` entry of a scenario file).

    Attributes:
        trigger_margin: A recovery step starts (and a swing is re-targeted) when the
            capture point is more than this outside the support polygon, m (0: as
            it leaves it; the balance task's angular momentum absorbs a little).
        max_steps: Recovery steps in a row at most.
        release_time, swing_time: A recovery step's phases, s (the sole's contact
            ramps off over its own transition time: keep that ≤ release_time).
        step_height: How high a recovery swing lifts the sole, m.
        approach_height, approach_speed, press_depth: The swing's end and its
            approach of the ground (as :class:`SteppingConfig`'s), m, m/s, m.
        touchdown_timeout: Longest wait for a recovery step's touch-down after its
            swing, s.
        max_forward, max_backward: How far ahead of and behind the stance sole's
            frame the swing sole's frame may land, along the stance sole's heading, m.
        min_width, max_width: How far to its own side of the stance sole's frame the
            swing sole's frame lands, m (min_width keeps the soles apart).
        landing_margin: How far beyond the predicted capture point the swing sole's
            support centre lands, m.
        adapt: Whether a swing is re-targeted when its landing would leave the
            predicted capture point outside the support.
        adapt_until: Re-target a swing only before this fraction of it.
        enabled: False: the client is a stepping client and never steps to recover.
    """

    trigger_margin: float = 0.0
    max_steps: int = 2
    release_time: float = 0.04
    swing_time: float = 0.3
    step_height: float = 0.025
    approach_height: float = 0.004
    approach_speed: float = 0.08
    press_depth: float = 0.01
    touchdown_timeout: float = 0.4
    max_forward: float = 0.15
    max_backward: float = 0.12
    min_width: float = 0.1
    max_width: float = 0.26
    landing_margin: float = 0.02
    adapt: bool = True
    adapt_until: float = 0.6
    enabled: bool = True

    def validate(self) -> None:
        """Raises InvalidInputError naming a bad field (the client calls it)."""
        steps = self.max_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or not 0 <= steps <= 10:
            raise InvalidInputError(f"max_steps={steps!r}: expected an integer in [0, 10]")
        for name, low, high in (
            ("trigger_margin", -0.1, 0.2),
            ("release_time", 0.0, 2.0),
            ("step_height", 0.0, 0.2),
            ("approach_height", 0.0, 0.2),
            ("press_depth", 0.0, 0.1),
            ("max_forward", 0.0, 1.0),
            ("max_backward", 0.0, 1.0),
            ("min_width", 0.0, 1.0),
            ("landing_margin", 0.0, 0.2),
            ("adapt_until", 0.0, 1.0),
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and low <= value <= high):
                raise InvalidInputError(f"{name}={value!r}: expected a number in [{low}, {high}]")
        for name in ("swing_time", "approach_speed", "touchdown_timeout"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 < value <= 10):
                raise InvalidInputError(f"{name}={value!r}: expected a number in (0, 10]")
        if self.approach_height > self.step_height:
            raise InvalidInputError(
                f"approach_height={self.approach_height!r}: expected at most "
                f"step_height={self.step_height!r}"
            )
        if not (np.isfinite(self.max_width) and self.min_width <= self.max_width <= 1.0):
            raise InvalidInputError(
                f"max_width={self.max_width!r}: expected a number in [min_width="
                f"{self.min_width!r}, 1]"
            )

    def timing(self) -> SwingTiming:
        return SwingTiming.of(self)


class PushRecoveryClient(SteppingClient):
    """A stepping client that also steps where the capture point goes.

    .. pydrake_system::

        name: PushRecoveryClient
        input_ports:
        - state
        - left_force
        - right_force
        output_ports:
        - com_reference
        - left_foot_reference
        - right_foot_reference
        - left_contact_active
        - right_contact_active
        - left_foot_active
        - right_foot_active
        - phase
        - recovery

    The ports are the :class:`~ocra_drake.clients.stepping.SteppingClient`'s,
    plus ``recovery`` (3): [recovery steps taken, swings re-targeted, 1 while a
    recovery step is under way].

    Args:
        plant: A control plant of the robot.
        config: The planned steps (``steps: 0`` for a robot that stands and
            steps only to recover).
        recovery: When and how to step to recover.
        supports: ((k, 3), (k, 3)): each sole's support points (its contacts'
            corners) in its foot frame, m: left, right.
        period: How often the client checks, s.

    Raises:
        InvalidInputError: for a foot frame the plant lacks or a bad configuration.
    """

    state_size = _SIZE

    def __init__(
        self,
        *,
        plant,
        config: SteppingConfig,
        recovery: PushRecoveryConfig,
        supports,
        period: float = 1e-3,
    ):
        recovery.validate()
        super().__init__(plant=plant, config=config, period=period)
        self.set_name("PushRecoveryClient")
        self.recovery = recovery
        self._recovery_timing = recovery.timing()
        self._supports = []
        for side, points in zip(("left", "right"), supports, strict=True):
            points = np.asarray(points, dtype=float)
            if points.ndim != 2 or points.shape[1] != 3 or len(points) < 1:
                raise InvalidInputError(
                    f"supports ({side}): expected (k, 3) points in the foot frame, got "
                    f"{points.shape}"
                )
            self._supports.append(points)
        self._gravity = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
        self.recovery_output = self.DeclareVectorOutputPort(
            "recovery",
            3,
            lambda context, output: output.SetFromVector(
                self._state(context)[[_RECOVERIES, _ADAPTATIONS, _RECOVERING]]
            ),
            prerequisites_of_calc={self.discrete_state_ticket(self._state_index)},
        )

    # ----- timing and the swing ----------------------------------------------------------------
    def swing_timing(self, x) -> SwingTiming:
        return self._recovery_timing if x[_RECOVERING] > 0 else self._timing

    def swing_displacement(self, x, t: float):
        if x[_RETARGETED] > 0 and t >= x[_T_R]:
            return _quintic(x[_P0], x[_V0], x[_A0], x[_PF], x[_DURATION], t - x[_T_R])
        return super().swing_displacement(x, t)

    # ----- measurements ----------------------------------------------------------------------
    def _balance(self, context):
        """(ξ (2), ω, [left pose (7), right pose (7)], [left points (k, 2), right points]):
        the capture point and the soles' support points in the world now."""
        plant_context = self._plant_context.Eval(context)
        plant = self._plant
        com, poses = self._measure(context)
        velocity = plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context)
        points = [self._world_points(pose, i) for i, pose in enumerate(poses)]
        ground = float(np.mean(np.concatenate([p[:, 2] for p in points])))
        omega = lip_omega(float(com[2]) - ground, self._gravity)
        return capture_point(com, velocity, omega), omega, poses, [p[:, :2] for p in points]

    def _world_points(self, pose, foot: int) -> np.ndarray:
        R = quaternion_to_matrix(pose[3:7])
        return pose[:3] + self._supports[foot] @ R.T

    # ----- events ----------------------------------------------------------------------------
    def _initialize(self, context, discrete_state):
        status = super()._initialize(context, discrete_state)
        if self.config.steps == 0:
            # Nothing planned: stand where the robot starts (no shift between the soles)
            # until a recovery step.
            discrete_state.get_mutable_vector(self._state_index).get_mutable_value()[_PHASE] = (
                StepPhase.DONE
            )
        return status

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._state_index).get_value().copy()
        before = StepPhase(int(x[_PHASE]))
        stepped = False
        if self.recovery.enabled:
            stepped = self._recover(context, x)
        if not stepped:
            self._transitions(context, x)
            after = StepPhase(int(x[_PHASE]))
            if after is StepPhase.RELEASE and before is not StepPhase.RELEASE:
                x[_RECOVERING] = x[_RETARGETED] = 0.0  # a planned step
            elif after is StepPhase.SETTLE and before in (StepPhase.SWING, StepPhase.TOUCHDOWN):
                self._landed(context, x)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)
        return EventStatus.Succeeded()

    def _recover(self, context, x) -> bool:
        """Starts a recovery step or re-targets the swing when the capture point asks for
        it; returns whether a recovery step started (the phase changed)."""
        r = self.recovery
        phase = StepPhase(int(x[_PHASE]))
        t = context.get_time()
        if phase in (StepPhase.SETTLE, StepPhase.SHIFT, StepPhase.DONE):
            xi, omega, poses, points = self._balance(context)
            hull = convex_hull(np.vstack(points))
            if polygon_margin(hull, xi) >= -r.trigger_margin:
                if phase is not StepPhase.SETTLE:
                    x[_IN_A_ROW] = 0.0
                return False
            if x[_IN_A_ROW] >= r.max_steps:
                return False
            self._start_recovery_step(x, t, xi, omega, poses, points)
            return True
        if phase in (StepPhase.RELEASE, StepPhase.SWING) and r.adapt:
            self._adapt(context, x, phase, t)
        return False

    def _landing_time(self, timing: SwingTiming) -> float:
        """A swing's time from its release to its touch-down, s."""
        return (
            timing.release_time
            + timing.swing_time
            + timing.approach_height / max(timing.approach_speed, 1e-9)
        )

    def _step_target(self, swing: int, xi, omega, T: float, poses, points):
        """(foot frame origin (2), the predicted capture point (2), its margin in the
        support of the stance sole and the landed swing sole, m) for a step of sole
        ``swing`` landing in T seconds."""
        stance = 1 - swing
        stance_hull = convex_hull(points[stance])
        p = nearest_point(stance_hull, xi)
        landing = p + (xi - p) * math.exp(omega * T)
        away = landing - p
        norm = float(np.linalg.norm(away))
        centre = landing + (self.recovery.landing_margin * away / norm if norm > 1e-9 else 0.0)
        R_swing = quaternion_to_matrix(poses[swing][3:7])
        origin = centre - (R_swing @ self._offset)[:2]
        origin = self._reachable(origin, swing, poses[stance])
        landed = origin + (points[swing] - poses[swing][:2])
        margin = polygon_margin(convex_hull(np.vstack([points[stance], landed])), landing)
        return origin, landing, margin

    def _reachable(self, origin, swing: int, stance_pose) -> np.ndarray:
        """The swing sole frame's origin clamped into the reachable, collision-free box
        of the stance sole (its heading axes)."""
        r = self.recovery
        R = quaternion_to_matrix(stance_pose[3:7])
        heading = R[:2, 0] / max(np.linalg.norm(R[:2, 0]), 1e-9)
        lateral = np.array([-heading[1], heading[0]])
        d = origin - stance_pose[:2]
        ahead = float(np.clip(d @ heading, -r.max_backward, r.max_forward))
        side = 1.0 if swing == 0 else -1.0  # the left sole lands to the left
        across = float(np.clip(side * (d @ lateral), r.min_width, r.max_width))
        return stance_pose[:2] + ahead * heading + side * across * lateral

    def _start_recovery_step(self, x, t, xi, omega, poses, points) -> None:
        T = self._landing_time(self._recovery_timing)
        options = [self._step_target(s, xi, omega, T, poses, points) for s in (0, 1)]
        margins = [o[2] for o in options]
        if abs(margins[0] - margins[1]) > 1e-3:
            swing = int(np.argmax(margins))
        else:  # a tie: the sole farther from the capture point (the less loaded)
            distances = [np.linalg.norm(nearest_point(convex_hull(p), xi) - xi) for p in points]
            swing = int(np.argmax(distances))
        origin = options[swing][0]
        # The CoM reference holds where it is now (mid-shift too).
        x[_COM1] = self.com_reference(x, t)[:3]
        x[_SWING] = swing
        x[_FOOT0] = poses[swing]
        x[(_LEFT, _RIGHT)[swing]] = poses[swing]
        x[_TARGET] = origin - poses[swing][:2]
        x[_PHASE] = StepPhase.RELEASE
        x[_T0] = t
        x[_RECOVERING] = 1.0
        x[_RETARGETED] = 0.0
        x[_IN_A_ROW] += 1
        x[_RECOVERIES] += 1

    def _adapt(self, context, x, phase: StepPhase, t: float) -> None:
        """Re-targets the swing under way when its landing would leave the predicted
        capture point outside the support."""
        timing = self.swing_timing(x)
        T = timing.swing_time
        elapsed = t - x[_T0]
        t_swing = elapsed if phase is StepPhase.SWING else elapsed - timing.release_time
        if t_swing > self.recovery.adapt_until * T:
            return
        xi, omega, _, points = self._balance(context)
        swing = int(x[_SWING])
        remaining = self._landing_time(timing) - timing.release_time - t_swing
        # The planned landing: where the swing's displacement ends.
        end = x[_PF] if x[_RETARGETED] > 0 else x[_TARGET]
        planned = x[_FOOT0][:2] + end
        start_points = self._world_points(x[_FOOT0], swing)[:, :2]
        stance_hull = convex_hull(points[1 - swing])
        p = nearest_point(stance_hull, xi)
        landing = p + (xi - p) * math.exp(omega * remaining)
        landed = start_points + (planned - x[_FOOT0][:2])
        margin = polygon_margin(convex_hull(np.vstack([points[1 - swing], landed])), landing)
        if margin >= -self.recovery.trigger_margin:
            return
        origin, new_margin = self._retarget_origin(swing, xi, omega, remaining, x, points)
        if new_margin <= margin or np.linalg.norm(origin - planned) < RETARGET_THRESHOLD:
            return
        new_end = origin - x[_FOOT0][:2]
        u_start = 0.1 * T
        if t_swing <= u_start:  # the horizontal motion has not started: a new target
            x[_TARGET] = new_end
            x[_RETARGETED] = 0.0
        else:
            duration = 0.9 * T - t_swing
            if duration < MIN_RETARGET_TIME:
                return
            p0, v0, a0 = self.swing_displacement(x, t_swing)
            x[_P0], x[_V0], x[_A0], x[_PF] = p0, v0, a0, new_end
            x[_T_R] = t_swing
            x[_DURATION] = duration
            x[_RETARGETED] = 1.0
        x[_ADAPTATIONS] += 1

    def _retarget_origin(self, swing, xi, omega, remaining, x, points):
        """The swing sole frame's new origin (2) and the predicted capture point's margin
        in the support it makes (m), for the swing under way."""
        stance = 1 - swing
        poses = [None, None]
        poses[swing] = x[_FOOT0]
        poses[stance] = x[(_LEFT, _RIGHT)[stance]]
        pts = [None, None]
        pts[swing] = self._world_points(x[_FOOT0], swing)[:, :2]
        pts[stance] = points[stance]
        origin, _, margin = self._step_target(swing, xi, omega, remaining, poses, pts)
        return origin, margin

    def _landed(self, context, x) -> None:
        """After a touch-down: a recovery step does not count toward the plan, and the
        CoM reference goes where the capture point is (inside the new support)."""
        if x[_RECOVERING] <= 0:
            return
        x[_STEP] -= 1
        xi, _, _, points = self._balance(context)
        region = shrink_polygon(convex_hull(np.vstack(points)), RECENTER_MARGIN)
        held = nearest_point(region, xi)
        x[_COM1] = [held[0], held[1], x[_COM1][2]]
        x[_RECOVERING] = 0.0

    def recoveries(self, context) -> int:
        """Recovery steps taken so far."""
        return int(self._state(context)[_RECOVERIES])


def _quintic(p0, v0, a0, pf, duration: float, tau: float):
    """(position, velocity, acceleration) at τ of the quintic from (p0, v0, a0) at 0 to
    (pf, 0, 0) at ``duration`` (and pf after it)."""
    p0, v0, a0, pf = (np.asarray(a, dtype=float) for a in (p0, v0, a0, pf))
    D = float(duration)
    if tau >= D:
        return pf.copy(), np.zeros_like(pf), np.zeros_like(pf)
    delta = pf - p0
    c3 = (20.0 * delta - 12.0 * v0 * D - 3.0 * a0 * D**2) / (2.0 * D**3)
    c4 = (-30.0 * delta + 16.0 * v0 * D + 3.0 * a0 * D**2) / (2.0 * D**4)
    c5 = (12.0 * delta - 6.0 * v0 * D - a0 * D**2) / (2.0 * D**5)
    s = float(tau)
    position = p0 + v0 * s + 0.5 * a0 * s**2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    velocity = v0 + a0 * s + 3.0 * c3 * s**2 + 4.0 * c4 * s**3 + 5.0 * c5 * s**4
    acceleration = a0 + 6.0 * c3 * s + 12.0 * c4 * s**2 + 20.0 * c5 * s**3
    return position, velocity, acceleration


def foot_supports(controller, config: SteppingConfig):
    """Each sole's support points in its foot frame ((k, 3) left, right), from the
    controller's contacts on it.

    Raises:
        InvalidInputError: naming a contact the controller does not have.
    """
    out = []
    for foot in (config.left, config.right):
        points = []
        for name in foot.contacts:
            if name not in controller.contacts:
                raise InvalidInputError(
                    f"push recovery: no contact {name!r}; contacts: {list(controller.contacts)}"
                )
            contact = controller.contacts[name]
            if contact.frame_name != foot.frame:
                raise InvalidInputError(
                    f"push recovery: contact {name!r} is on {contact.frame_name!r}, not on the "
                    f"foot frame {foot.frame!r}"
                )
            points.append(np.asarray(contact.term.support_points(), dtype=float).reshape(-1, 3))
        out.append(np.vstack(points))
    return tuple(out)


def add_push_recovery(
    builder, *, controller, plant, model_instance, control_plant, config, recovery, period
):
    """Adds a :class:`PushRecoveryClient` and its two sole force sensors to ``builder``
    and wires them to ``controller`` and the simulated ``plant`` (as
    :func:`~ocra_drake.clients.stepping.add_stepping` does).

    Raises:
        InvalidInputError: naming a task or contact the controller does not have.
    """
    supports = foot_supports(controller, config)

    def make(plant_for_client, stepping_config, client_period):
        return PushRecoveryClient(
            plant=plant_for_client,
            config=stepping_config,
            recovery=recovery,
            supports=supports,
            period=client_period,
        )

    return add_stepping(
        builder,
        controller=controller,
        plant=plant,
        model_instance=model_instance,
        control_plant=control_plant,
        config=config,
        period=period,
        make_client=make,
    )

"""A stepping client: shift the CoM over one foot, lift the other, put it down ahead, repeat.

:class:`SteppingClient` drives a :class:`~ocra_drake.server.WholeBodyController`
through the ports it exports for clients (the CoM task's reference, each foot's
pose task and contact): shift, release, swing, touch-down on the measured
contact force, settle, then the other foot. It keeps its plan in discrete state;
:func:`add_stepping` adds it and the two foot sensors to a Diagram. The phases
and their parameters: docs/clients.md ("Stepping").
"""

# No "from __future__ import annotations": Drake's yaml_load_typed reads the
# configurations' field types, which must stay real types.

import enum
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.rotations import matrix_to_quaternion
from ocra_drake.sensors import ContactWrenchSensor
from ocra_drake.trajectories.minimum_jerk import minimum_jerk_profile


class StepPhase(enum.IntEnum):
    """Where the stepping client is."""

    SHIFT = 0
    RELEASE = 1
    SWING = 2
    TOUCHDOWN = 3
    SETTLE = 4
    DONE = 5
    FAILED = 6


@dataclass
class Foot:
    """The names a foot goes by (defaults: iCub's left foot in ``tasksets/stepping.xml``).

    Attributes:
        frame: The foot frame (e.g. iCub's "l_sole"); the pose task's frame.
        contact: The controller's contact on that foot (a PlanarContact, or
            the name of each of its point contacts, comma-separated).
        task: The controller's Pose task on that frame (zero offset), off at the start.
    """

    frame: str = "l_sole"
    contact: str = "LeftSole"
    task: str = "LeftFoot"

    @property
    def contacts(self) -> tuple[str, ...]:
        return tuple(c.strip() for c in self.contact.split(",") if c.strip())


def _right_foot() -> Foot:
    return Foot(frame="r_sole", contact="RightSole", task="RightFoot")


@dataclass
class SteppingConfig:
    """The steps to take (lengths m, times s, forces N); defaults for iCub and
    ``tasksets/stepping.xml`` (also the ``stepping:`` entry of a scenario file).

    Attributes:
        left, right: The feet.
        com_task: The CoM task.
        steps: Number of steps (each foot in turn).
        first_swing: "left" or "right".
        step_length: How far forward (world x) each step puts the swing foot, m.
        step_height: How high the swing foot rises, m.
        approach_height: Where the swing's descent ends, above the start
            height (the ground the foot left), m; the slow approach starts there.
            At most ``step_height``.
        approach_speed: Speed of the foot's reference at the end of the swing
            and during the approach that follows, m/s (the foot meets the
            ground at about this speed). The descent is monotonic while
            approach_speed · swing_time / 2 ≤ 2.5 (step_height − approach_height).
        press_depth: How far below its start height the approach goes at
            most, m; the reference stops there (a ground up to that much
            lower than the one the foot left is still found).
        support_offset: (3,) the support's centre in the foot frame, m (where
            the CoM goes over; iCub's sole rectangles are centred 2 cm ahead of
            the sole frame).
        shift_time, release_time, swing_time, settle_time: Phase durations, s.
            The shift's peak CoM acceleration is 5.77 d / T² for a shift d: the
            centre of pressure leads the CoM by that over g/h (the linear
            inverted pendulum; h ≈ 0.53 m on iCub), and must stay on the soles.
            The default 1.6 s moves iCub's CoM 14 cm (one sole centre to the
            other, 5 cm ahead) with a lead of 1.7 cm, inside the 4 cm soles.
        touchdown_force: Normal force that counts as touch-down, N. The slow
            approach meets the ground gently and then presses on it with little
            more than its pose task's error times the foot's inertia (1–2 N on
            iCub in the simulation, where a foot in the air measures exactly 0);
            raise it for a noisy force sensor.
        touchdown_timeout: Longest wait for touch-down after the swing, s. The
            approach reaches ``press_depth`` after
            (approach_height + press_depth) / approach_speed (0.8 s by default).
        start_delay: Time before the first shift, s.
    """

    left: Foot = field(default_factory=Foot)
    right: Foot = field(default_factory=_right_foot)
    com_task: str = "ComTask"
    steps: int = 4
    first_swing: str = "left"
    step_length: float = 0.05
    step_height: float = 0.03
    approach_height: float = 0.002
    approach_speed: float = 0.005
    press_depth: float = 0.002
    support_offset: list[float] = field(default_factory=lambda: [0.02, 0.0, 0.0])
    shift_time: float = 1.6
    release_time: float = 0.15
    swing_time: float = 0.8
    settle_time: float = 0.2
    touchdown_force: float = 1.0
    touchdown_timeout: float = 1.0
    start_delay: float = 0.2

    def validate(self) -> None:
        """Raises InvalidInputError naming a bad field (the client calls it)."""
        if self.first_swing not in ("left", "right"):
            raise InvalidInputError(
                f"first_swing={self.first_swing!r}: valid choices are ('left', 'right')"
            )
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 0:
            raise InvalidInputError(f"steps={self.steps!r}: expected an integer >= 0")
        for name in (
            "step_height",
            "approach_height",
            "press_depth",
            "start_delay",
            "release_time",
            "settle_time",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name}={value!r}: expected a number >= 0")
        if self.approach_height > self.step_height:
            raise InvalidInputError(
                f"approach_height={self.approach_height!r}: expected at most "
                f"step_height={self.step_height!r}"
            )
        for name in (
            "shift_time",
            "swing_time",
            "approach_speed",
            "touchdown_force",
            "touchdown_timeout",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name}={value!r}: expected a number > 0")
        if not np.isfinite(self.step_length):
            raise InvalidInputError(f"step_length={self.step_length!r}: expected a number")
        offset = np.asarray(self.support_offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise InvalidInputError(f"support_offset={self.support_offset!r}: expected 3 numbers")


# Discrete state layout.
_PHASE, _STEP, _SWING, _T0 = range(4)  # swing foot: 0 left, 1 right
_COM0 = slice(4, 7)
_COM1 = slice(7, 10)
_FOOT0 = slice(10, 17)  # the swing foot's pose when released: p (3), quaternion (4)
_LEFT = slice(17, 24)  # each foot's pose reference when held (p, quaternion)
_RIGHT = slice(24, 31)
_EVENTS = 31  # touch-downs so far
_SIZE = 32


class SteppingClient(LeafSystem):
    """Takes steps by driving a controller's CoM task, foot pose tasks and foot contacts.

    .. pydrake_system::

        name: SteppingClient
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

    - ``state``: the robot's [q; ν] (the control plant's layout);
    - ``left_force``, ``right_force`` (3, N, world axes): each foot's measured
      contact force on the robot (a :class:`~ocra_drake.sensors.ContactWrenchSensor`);
    - ``com_reference`` (9): the CoM task's [p; v; a];
    - ``*_foot_reference`` (19): a Pose task's [p; quaternion; v; ω; a; ω̇];
    - ``*_contact_active``, ``*_foot_active`` (1): 1 on, 0 off;
    - ``phase`` (3): [:class:`StepPhase`, steps completed, touch-downs].

    Args:
        plant: A control plant of the robot (the client measures the CoM and
            the feet on its own Context).
        config: The steps.
        period: How often the client checks its phase, s.

    Raises:
        InvalidInputError: for a foot frame the plant lacks.
    """

    def __init__(self, *, plant, config: SteppingConfig, period: float = 1e-3):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise InvalidInputError(f"period={period!r}: expected a positive number of seconds")
        config.validate()
        self.set_name("SteppingClient")
        self.config = config
        self.period = float(period)
        self._plant = plant
        self._frames = []
        for foot in (config.left, config.right):
            if not plant.HasFrameNamed(foot.frame):
                raise InvalidInputError(
                    f"SteppingClient: the plant has no foot frame {foot.frame!r}"
                )
            self._frames.append(plant.GetFrameByName(foot.frame))
        self._offset = np.asarray(config.support_offset, dtype=float)
        self.state_input = self.DeclareVectorInputPort(
            "state", plant.num_positions() + plant.num_velocities()
        )
        self.force_inputs = [
            self.DeclareVectorInputPort("left_force", 3),
            self.DeclareVectorInputPort("right_force", 3),
        ]
        self._state_index = self.DeclareDiscreteState(_SIZE)
        self._plant_context = self.DeclareCacheEntry(
            "plant_context",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                calc=self._calc_plant_context,
            ),
            {self.input_port_ticket(self.state_input.get_index())},
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        state = {self.discrete_state_ticket(self._state_index), self.time_ticket()}
        self.com_reference_output = self.DeclareVectorOutputPort(
            "com_reference", 9, self._calc_com, prerequisites_of_calc=state
        )
        self.foot_reference_outputs = [
            self.DeclareVectorOutputPort(
                f"{side}_foot_reference",
                19,
                lambda context, output, i=i: self._calc_foot(context, output, i),
                prerequisites_of_calc=state,
            )
            for i, side in enumerate(("left", "right"))
        ]
        state_only = {self.discrete_state_ticket(self._state_index)}
        self.contact_active_outputs = [
            self.DeclareVectorOutputPort(
                f"{side}_contact_active",
                1,
                lambda context, output, i=i: output.SetAtIndex(0, self._contact_on(context, i)),
                prerequisites_of_calc=state_only,
            )
            for i, side in enumerate(("left", "right"))
        ]
        self.foot_active_outputs = [
            self.DeclareVectorOutputPort(
                f"{side}_foot_active",
                1,
                lambda context, output, i=i: output.SetAtIndex(
                    0, 1.0 - self._contact_on(context, i)
                ),
                prerequisites_of_calc=state_only,
            )
            for i, side in enumerate(("left", "right"))
        ]
        self.phase_output = self.DeclareVectorOutputPort(
            "phase", 3, self._calc_phase, prerequisites_of_calc=state_only
        )

    # ----- measurements ----------------------------------------------------------------------
    def _calc_plant_context(self, context, value) -> None:
        plant_context = value.get_mutable_value()
        self._plant.SetPositionsAndVelocities(plant_context, self.state_input.Eval(context))

    def _measure(self, context):
        """(p_WCom, [left pose (7), right pose (7)]) of the robot now."""
        plant_context = self._plant_context.Eval(context)
        com = self._plant.CalcCenterOfMassPositionInWorld(plant_context)
        poses = []
        for frame in self._frames:
            X = frame.CalcPoseInWorld(plant_context)
            poses.append(
                np.concatenate([X.translation(), matrix_to_quaternion(X.rotation().matrix())])
            )
        return com, poses

    def _support_centre(self, context, foot: int) -> np.ndarray:
        plant_context = self._plant_context.Eval(context)
        X = self._frames[foot].CalcPoseInWorld(plant_context)
        return X.multiply(self._offset)

    # ----- events ----------------------------------------------------------------------------
    def _initialize(self, context, discrete_state) -> EventStatus:
        com, (left, right) = self._measure(context)
        x = np.zeros(_SIZE)
        x[_PHASE] = StepPhase.SETTLE
        x[_STEP] = 0
        x[_SWING] = 0 if self.config.first_swing == "left" else 1
        # The first "settle" ends at start_delay; the CoM holds where it is.
        x[_T0] = context.get_time() - self.config.settle_time + self.config.start_delay
        x[_COM0] = com
        x[_COM1] = com
        x[_LEFT] = left
        x[_RIGHT] = right
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state) -> EventStatus:
        c = self.config
        x = context.get_discrete_state(self._state_index).get_value().copy()
        t = context.get_time()
        phase = StepPhase(int(x[_PHASE]))
        elapsed = t - x[_T0]
        swing = int(x[_SWING])
        stance = 1 - swing
        feet = (_LEFT, _RIGHT)

        def start(new_phase):
            x[_PHASE] = new_phase
            x[_T0] = t

        if phase is StepPhase.SETTLE and elapsed >= c.settle_time:
            x[_COM0] = x[_COM1]
            if x[_STEP] < c.steps:
                target = self._support_centre(context, stance)
            else:
                target = 0.5 * (self._support_centre(context, 0) + self._support_centre(context, 1))
            x[_COM1] = [target[0], target[1], x[_COM0][2]]
            start(StepPhase.SHIFT)
        elif phase is StepPhase.SHIFT and elapsed >= c.shift_time:
            if x[_STEP] >= c.steps:
                start(StepPhase.DONE)
            else:
                _, poses = self._measure(context)
                x[_FOOT0] = poses[swing]
                x[feet[swing]] = poses[swing]
                start(StepPhase.RELEASE)
        elif phase is StepPhase.RELEASE and elapsed >= c.release_time:
            start(StepPhase.SWING)
        elif phase in (StepPhase.SWING, StepPhase.TOUCHDOWN):
            force = self.force_inputs[swing].Eval(context)[2]
            late = phase is StepPhase.TOUCHDOWN or elapsed >= 0.75 * c.swing_time
            if late and force > c.touchdown_force:
                _, poses = self._measure(context)
                x[feet[swing]] = poses[swing]
                x[_EVENTS] += 1
                x[_STEP] += 1
                x[_SWING] = stance
                start(StepPhase.SETTLE)
            elif phase is StepPhase.SWING and elapsed >= c.swing_time:
                # The approach goes on from the swing's end (its clock runs on exactly).
                x[_PHASE] = StepPhase.TOUCHDOWN
                x[_T0] += c.swing_time
            elif phase is StepPhase.TOUCHDOWN and elapsed >= c.touchdown_timeout:
                x[feet[swing]] = self._swing_pose(x, c.swing_time + elapsed)[0]
                start(StepPhase.FAILED)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)
        return EventStatus.Succeeded()

    # ----- outputs ---------------------------------------------------------------------------
    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _contact_on(self, context, foot: int) -> float:
        x = self._state(context)
        phase = StepPhase(int(x[_PHASE]))
        swinging = phase in (
            StepPhase.RELEASE,
            StepPhase.SWING,
            StepPhase.TOUCHDOWN,
            StepPhase.FAILED,
        )
        return 0.0 if swinging and int(x[_SWING]) == foot else 1.0

    def _calc_com(self, context, output) -> None:
        x = self._state(context)
        out = np.zeros(9)
        if int(x[_PHASE]) == StepPhase.SHIFT:
            T = self.config.shift_time
            s = min(max((context.get_time() - x[_T0]) / T, 0.0), 1.0)
            sigma, dsigma, ddsigma = minimum_jerk_profile(s)
            d = x[_COM1] - x[_COM0]
            out[:3] = x[_COM0] + sigma * d
            out[3:6] = dsigma * d / T
            out[6:] = ddsigma * d / T**2
        else:
            out[:3] = x[_COM1]
        output.SetFromVector(out)

    def _swing_pose(self, x, t: float):
        """The swing foot's reference t seconds after the swing began (the approach
        after ``swing_time``): (pose (7), velocity (3), acceleration (3)).

        Vertically (z, from the start height z₀; T = swing_time, h = step_height,
        c = approach_height, v = approach_speed):

        - rise, t ∈ [0, T/2]: z₀ + h σ(u), u = 2t/T (minimum jerk, rest to rest);
        - descent, t ∈ [T/2, T]: from z₀ + h at rest to z₀ + c at velocity −v and
          zero acceleration, z₀ + h + (c − h) σ(u) − v (T/2) β(u), u = 2t/T − 1,
          with β(u) = −4u³ + 7u⁴ − 3u⁵ (β = β' = β'' = 0 at 0, β' = 1 at 1);
        - approach, t > T: z₀ + c − v (t − T) at velocity −v, down to
          z₀ − ``press_depth``, then at rest there.

        Forward by ``step_length`` over the middle 80 % of the swing (minimum jerk):
        the foot leaves the ground and comes down vertically.
        """
        c = self.config
        T = c.swing_time
        s = t / T
        start = x[_FOOT0]
        pose = start.copy()
        velocity = np.zeros(3)
        acceleration = np.zeros(3)
        # forward
        u = min(max((s - 0.1) / 0.8, 0.0), 1.0)
        sigma, dsigma, ddsigma = minimum_jerk_profile(u)
        inside = 0.0 < u < 1.0
        span = 0.8 * T
        pose[0] += sigma * c.step_length
        velocity[0] = dsigma * c.step_length / span if inside else 0.0
        acceleration[0] = ddsigma * c.step_length / span**2 if inside else 0.0
        # up, down to the approach height, then the approach
        half = 0.5 * T
        if s < 0.5:
            sigma, dsigma, ddsigma = minimum_jerk_profile(max(2.0 * s, 0.0))
            pose[2] += sigma * c.step_height
            velocity[2] = dsigma * c.step_height / half
            acceleration[2] = ddsigma * c.step_height / half**2
        elif s < 1.0:
            u = 2.0 * s - 1.0
            sigma, dsigma, ddsigma = minimum_jerk_profile(u)
            drop = c.approach_height - c.step_height
            end_rate = -c.approach_speed * half  # dz/du at u = 1
            beta = u**3 * (-4.0 + 7.0 * u - 3.0 * u**2)
            dbeta = u**2 * (-12.0 + 28.0 * u - 15.0 * u**2)
            ddbeta = u * (-24.0 + 84.0 * u - 60.0 * u**2)
            pose[2] += c.step_height + sigma * drop + beta * end_rate
            velocity[2] = (dsigma * drop + dbeta * end_rate) / half
            acceleration[2] = (ddsigma * drop + ddbeta * end_rate) / half**2
        else:
            lowest = -c.press_depth
            z = c.approach_height - c.approach_speed * (t - T)
            pose[2] += max(z, lowest)
            velocity[2] = -c.approach_speed if z > lowest else 0.0
        return pose, velocity, acceleration

    def _calc_foot(self, context, output, foot: int) -> None:
        x = self._state(context)
        phase = StepPhase(int(x[_PHASE]))
        out = np.zeros(19)
        moving = phase in (StepPhase.SWING, StepPhase.TOUCHDOWN)
        if moving and int(x[_SWING]) == foot:
            t = context.get_time() - x[_T0]
            if phase is StepPhase.TOUCHDOWN:
                t += self.config.swing_time
            pose, v, a = self._swing_pose(x, max(t, 0.0))
            out[:7] = pose
            out[7:10] = v
            out[13:16] = a
        else:
            out[:7] = x[(_LEFT, _RIGHT)[foot]]
        output.SetFromVector(out)

    def _calc_phase(self, context, output) -> None:
        x = self._state(context)
        output.SetFromVector([x[_PHASE], x[_STEP], x[_EVENTS]])

    def phase(self, context) -> StepPhase:
        """The phase the client is in."""
        return StepPhase(int(self._state(context)[_PHASE]))


def add_stepping(builder, *, controller, plant, model_instance, control_plant, config, period):
    """Adds a :class:`SteppingClient` and its two foot sensors to ``builder`` and wires
    them to ``controller`` (a :class:`~ocra_drake.server.WholeBodyController`) and to the
    simulated ``plant``.

    Raises:
        InvalidInputError: naming a task or contact the controller does not have.
    """
    names = {
        "task": list(controller.tasks),
        "contact": list(controller.contacts),
    }
    for foot in (config.left, config.right):
        if foot.task not in controller.tasks:
            raise InvalidInputError(f"stepping: no task {foot.task!r}; tasks: {names['task']}")
        for contact in foot.contacts:
            if contact not in controller.contacts:
                raise InvalidInputError(
                    f"stepping: no contact {contact!r}; contacts: {names['contact']}"
                )
    if config.com_task not in controller.tasks:
        raise InvalidInputError(f"stepping: no task {config.com_task!r}; tasks: {names['task']}")
    client = builder.AddSystem(SteppingClient(plant=control_plant, config=config, period=period))
    builder.Connect(plant.get_state_output_port(model_instance), client.state_input)
    for i, foot in enumerate((config.left, config.right)):
        sensor = builder.AddNamedSystem(
            f"stepping_force_{foot.frame}",
            ContactWrenchSensor(plant=plant, frame=foot.frame, model_instance=model_instance),
        )
        sensor.connect(builder, plant)
        builder.Connect(sensor.wrench_output, client.force_inputs[i])
        builder.Connect(
            client.foot_reference_outputs[i], controller.GetInputPort(f"reference_{foot.task}")
        )
        builder.Connect(
            client.foot_active_outputs[i], controller.GetInputPort(f"active_{foot.task}")
        )
        for contact in foot.contacts:
            builder.Connect(
                client.contact_active_outputs[i], controller.GetInputPort(f"active_{contact}")
            )
    builder.Connect(
        client.com_reference_output, controller.GetInputPort(f"reference_{config.com_task}")
    )
    return client

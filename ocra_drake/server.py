"""Builds a whole-body controller Diagram from a control plant and a task set.

This is OCRA's "server": it creates the shared robot model, one system per
task, contact and constraint of the task set (each of a type registered in
:mod:`ocra_drake.registry`), the default constraints the task set does not
disable (torque limits, joint limits, ...), the model system that computes
what they all declared, and the QP controller, wires them, and exports

- input ``estimated_state``: the plant state [q; ν] (the name of Drake's
  controllers' state input);
- input ``reference_<task>``: one per task (optional: a task whose
  reference is not connected holds its desired or initial value);
- input ``qp_enabled`` (optional): 0 makes the controller skip its QP and send
  its fallback (a deliberate solver outage, or a supervisor's stop);
- inputs ``weight_<task>``, ``active_<task>``, ``active_<contact>`` (optional):
  a client system's commands, which win over the parameters of the same name
  (:mod:`ocra_drake.parameters`);
- input ``<port>_<task>`` for each port a task system lists in its
  ``exported_inputs`` class attribute (e.g. ``measured_<task>`` of a
  contact-wrench task; optional);
- outputs ``actuation`` (τ, N·m, actuator order: what the plant's actuation
  input takes), ``accelerations``, ``contact_forces``, ``status``,
  ``solve_time`` (see :class:`~ocra_drake.controllers.controller.QpController`;
  its ``torques`` output is the Diagram's ``actuation``) and ``error_<task>``
  (each task's error).

:meth:`WholeBodyController.AddToBuilder` adds one to a builder and wires it to a
plant in one call; :meth:`WholeBodyController.tick` computes one tick of a
Context without a Simulator (docs/drake_users.md).

A task system may also map some of its input ports to controller outputs in
a ``controller_inputs`` class attribute (input port → controller output port,
e.g. ``{"commanded_torques": "torques"}``): the server connects them. The
controller's outputs are held discrete state, so this adds no algebraic loop.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder

from ocra_drake import registry
from ocra_drake.constraints.contact import ContactSystem
from ocra_drake.constraints.friction_cone import FRICTION_CONES
from ocra_drake.constraints.joint_velocity_limits import JointVelocityLimitsConfig
from ocra_drake.controllers.controller import ControllerStatus, QpController
from ocra_drake.controllers.fallback import FallbackPolicy
from ocra_drake.controllers.formulations import DEFAULT_FORMULATION
from ocra_drake.controllers.kernel import DEFAULT_KERNEL
from ocra_drake.controllers.qp import Regularization
from ocra_drake.controllers.strategies import DEFAULT_STRATEGY, strategy_class
from ocra_drake.controllers.strategies.ghc import Ghc, priorities_from_levels
from ocra_drake.exceptions import ConfigError, InvalidInputError, ModelError, TaskSetError
from ocra_drake.model import Requirements, RobotModel, RobotModelSystem
from ocra_drake.parameters import DEFAULT_TRANSITION_TIME
from ocra_drake.registry import BuildContext, Kind
from ocra_drake.tasks.base import (
    GainStabilityWarning,
    ServoTaskConfig,
    TaskSystem,
    check_gain_stability,
)
from ocra_drake.taskset.spec import TaskSet

#: The default name of a controller built from configurations (no file).
DEFAULT_NAME = "WholeBodyController"


def controller_name(taskset: TaskSet) -> str:
    """The default name of a controller of ``taskset``: "WholeBodyController_<stem>" of
    its files ("WholeBodyController_standing" for ``standing.xml``), or
    "WholeBodyController" for a task set made in Python."""
    stems = [Path(f).stem for f in taskset.files]
    return f"{DEFAULT_NAME}_{'+'.join(stems)}" if stems else DEFAULT_NAME


class TickResult(NamedTuple):
    """What one tick of :meth:`WholeBodyController.tick` computed.

    Attributes:
        actuation: (na,) the command sent to the plant, N·m, actuator order (the
            ``actuation`` output after the tick).
        status: The controller's :class:`~ocra_drake.controllers.controller.ControllerStatus`
            (``success``, ``mode``, ``solver_result``, ``ticks``, ...).
        accelerations: (nv,) the accelerations ν̇ the controller planned.
        contact_forces: (3 per contact point,) the contact forces it planned, N,
            world axes, in ``controller.contact_names`` order.
    """

    actuation: np.ndarray
    status: ControllerStatus
    accelerations: np.ndarray
    contact_forces: np.ndarray


def _located(error: Exception, config, fallback_file: str | None) -> TaskSetError:
    source = config.source
    return TaskSetError(
        str(error),
        file=source.file if source is not None else fallback_file,
        line=None if source is None else source.line,
        task=config.name,
    )


def _actuated_instance(plant):
    """The plant's one model instance with actuators (AddToBuilder's default)."""
    from pydrake.multibody.tree import ModelInstanceIndex

    instances = [
        ModelInstanceIndex(i)
        for i in range(plant.num_model_instances())
        if plant.num_actuated_dofs(ModelInstanceIndex(i)) > 0
    ]
    if len(instances) != 1:
        names = [plant.GetModelInstanceName(i) for i in instances]
        raise InvalidInputError(
            f"AddToBuilder: the plant has {len(instances)} model instances with actuators "
            f"({names}): give model_instance="
        )
    return instances[0]


def make_system(config, model: RobotModel, build: BuildContext | None = None):
    """Creates the system of one configuration (any registered type).

    Raises:
        TaskSetError: naming the file and line of the entry when it was read
            from a task set, for a frame or joint the robot lacks or a value
            the robot cannot take (with the valid choices).
    """
    info = registry.type_of_config(config)
    try:
        return info.system(model=model, config=config, build=build)
    except TaskSetError:
        raise
    except (ModelError, ValueError) as e:
        raise _located(e, config, None) from None


def _warn_about_gains(config, period: float) -> None:
    """Warns (:class:`GainStabilityWarning`) about PD gains unstable or near the edge at
    ``period`` (``python -m ocra_drake.taskset`` refuses the unstable ones)."""
    if not isinstance(config, ServoTaskConfig):
        return
    try:
        messages = check_gain_stability(config, period)
    except ConfigError as e:
        messages = [f"{e} (the controller is built anyway)"]
    for message in messages:
        warnings.warn(message, GainStabilityWarning, stacklevel=3)


class WholeBodyController(Diagram):
    """The controller Diagram for a plant and a task set (OCRA's server).

    .. pydrake_system::

        name: WholeBodyController
        input_ports:
        - estimated_state
        - qp_enabled (optional)
        - reference_<task> (one per task)
        - <port>_<task> (a task's exported_inputs, e.g. measured_<task>)
        - weight_<task>, active_<task>, active_<contact> (optional)
        output_ports:
        - actuation
        - accelerations
        - contact_forces
        - status
        - solve_time
        - error_<task> (one per task)

    Args:
        plant: A finalized control plant (kinematics and dynamics only; a
            plant without SceneGraph is fastest). Its state layout is the
            ``estimated_state`` input's.
        taskset: The tasks, contacts and constraints: a
            :class:`~ocra_drake.taskset.spec.TaskSet` (read from files) or
            an iterable of configurations.
        period: Control period, s.
        solver: One of :data:`~ocra_drake.controllers.solvers.SOLVERS`; None:
            the strategy's default ("osqp" weighted, "daqp" hierarchical).
        solver_options: Extra solver options.
        solver_time_limit: Wall-clock budget of each solve, s, for a real-time
            deployment (a solve out of time fails, the fallback takes over and
            ``status.timeouts`` counts it); None (the default): solvers stop on
            their iteration limits only, so a result never depends on the
            machine's load.
        command_delay_periods: The loop's command delay in control periods (0 for
            a Drake Diagram with a discrete MultibodyPlant; see
            :class:`~ocra_drake.controllers.controller.QpController`): the
            joint limits predict the state the commands in flight lead to.
        kernel: "compiled" (the default: the terms' rows written by the C++
            kernel in one call per tick) or "python" (the Python terms, the
            readable reference); see :mod:`ocra_drake.controllers.kernel`.
        torque_limit_scale: Fraction of the effort limits the controller may
            use (QP, output clip and fallback alike).
        friction_cone: "linear" or "exact" for every contact, or None to keep
            each contact's own setting.
        joint_limits: False leaves out the default joint position and
            velocity limit constraints (for comparisons; a task set may also
            disable each with ``<constraint type="..."><params
            enabled="false"/></constraint>``).
        formulation: The solver's variables: "full", "acc-force" or "reduced"
            (:mod:`ocra_drake.controllers.formulations`).
        regularization: QP regularization.
        fallback: The safe command on QP failure.
        strategy: How the tasks are combined (a registered strategy's name,
            :func:`~ocra_drake.registry.strategy_names`): "wocra"
            (weighted sum), "hocra" (strict hierarchy by each task's
            ``hierarchy_level``, one QP per level) or "ghc" (generalized
            hierarchy: a priority matrix α that ramps when changed); None: the
            task set's ``<controller strategy="..."/>``, else "wocra".
        priorities: GHC only: overrides of α from the levels' default,
            {(task, under): α} (how much ``task`` yields to ``under``);
            None: the task set's ``<priority>`` entries, if any.
        priority_transition_time: GHC only: how long a change of α takes to
            complete, s (a smooth step; 0: at once).
        strategy_settings: The strategy's own keyword settings (e.g.
            ``{"relaxation": 1e-8}`` for "hocra", or a custom strategy's).
        name: The Diagram's name; None: derived from the task set's files
            (:func:`controller_name`: "WholeBodyController_standing"). Two
            controllers in one Diagram need different names (Drake requires unique
            names): give them, or add them with :meth:`AddToBuilder`, which makes
            the derived name unique in its builder.

    Attributes:
        estimated_state_input: The ``estimated_state`` input port.
        actuation_output: The ``actuation`` output port.
        status_output: The ``status`` output port.
        model: The :class:`RobotModel`.
        taskset: The task set it was built from.
        tasks: Task name → task system.
        contacts: Contact name → contact system.
        constraints: Constraint name → constraint system (contacts excluded).
        controller: The controller system
            (:class:`~ocra_drake.controllers.controller.QpController`, with its
            strategy object).
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        taskset: TaskSet | Iterable,
        period: float = 1e-3,
        solver: str | None = None,
        solver_options: dict | None = None,
        solver_time_limit: float | None = None,
        command_delay_periods: int = 0,
        kernel: str = DEFAULT_KERNEL,
        torque_limit_scale: float = 1.0,
        friction_cone: str | None = None,
        joint_limits: bool = True,
        formulation: str = DEFAULT_FORMULATION,
        regularization: Regularization = Regularization(),
        fallback: FallbackPolicy = FallbackPolicy(),
        strategy: str | None = None,
        priorities: dict | None = None,
        priority_transition_time: float = DEFAULT_TRANSITION_TIME,
        strategy_settings: dict | None = None,
        name: str | None = None,
    ):
        super().__init__()
        if not isinstance(taskset, TaskSet):
            taskset = TaskSet.from_configs(list(taskset))
        if strategy is None:
            strategy = taskset.strategy or DEFAULT_STRATEGY
        strategy_class(strategy)  # an unknown name fails here, with the valid ones
        if priorities is not None and strategy != Ghc.name:
            raise InvalidInputError(
                f"priorities={priorities!r} is for strategy='ghc' (strategy={strategy!r})"
            )
        if name is None:
            name = controller_name(taskset)
        elif not isinstance(name, str) or not name:
            raise InvalidInputError(f"name={name!r}: expected a non-empty string")
        diagram_name = name
        if friction_cone is not None and friction_cone not in FRICTION_CONES:
            raise InvalidInputError(
                f"friction_cone={friction_cone!r}: valid choices are {FRICTION_CONES} or None"
            )
        if not (0 < torque_limit_scale <= 1):
            raise InvalidInputError(
                f"torque_limit_scale={torque_limit_scale!r}: expected a fraction in (0, 1]"
            )
        model = RobotModel(plant)
        self.model = model
        self.taskset = taskset
        file = ", ".join(taskset.files) or None
        by_kind = {kind: [] for kind in Kind}
        for config in taskset.configs:
            by_kind[registry.type_of_config(config).kind].append(config)

        build = BuildContext(
            period=period, torque_limit_scale=torque_limit_scale, friction_cone=friction_cone
        )
        self.contacts: dict[str, ContactSystem] = {}
        for config in by_kind[Kind.CONTACT]:
            self.contacts[config.name] = make_system(config, model, build)
        constraint_configs = self._constraint_configs(by_kind[Kind.CONSTRAINT], joint_limits)
        velocity_scales = [
            c.scale for c in constraint_configs if isinstance(c, JointVelocityLimitsConfig)
        ]
        build = BuildContext(
            period=period,
            torque_limit_scale=torque_limit_scale,
            friction_cone=friction_cone,
            contacts=dict(self.contacts),
            velocity_limit_scale=min(velocity_scales, default=1.0),
            command_delay_periods=command_delay_periods,
        )
        self.tasks: dict[str, TaskSystem] = {}
        for config in by_kind[Kind.TASK]:
            self.tasks[config.name] = make_system(config, model, build)
            _warn_about_gains(config, period)
        if not self.tasks:
            raise TaskSetError("the task set has no task to optimize (only contacts)", file=file)
        self.constraints = {}
        for config in constraint_configs:
            self.constraints[config.name] = make_system(config, model, build)

        constraint_systems = [*self.constraints.values(), *self.contacts.values()]
        common = dict(
            model=model,
            constraints=constraint_systems,
            period=period,
            solver=solver,
            solver_options=solver_options,
            solver_time_limit=solver_time_limit,
            command_delay_periods=command_delay_periods,
            kernel=kernel,
            regularization=regularization,
            fallback=fallback,
            torque_limit_scale=torque_limit_scale,
            formulation=formulation,
        )
        settings = dict(strategy_settings or {})
        if strategy == Ghc.name:
            settings.setdefault(
                "priorities",
                self._priority_matrix(
                    taskset.priorities if priorities is None else priorities, file
                ),
            )
            settings.setdefault("priority_transition_time", priority_transition_time)
        controller = QpController(
            tasks=list(self.tasks.values()), strategy=strategy, strategy_settings=settings, **common
        )
        self.strategy = strategy
        terms = [s.term for s in (*self.tasks.values(), *constraint_systems)]
        requirements = Requirements.union(
            [controller.requirements, *(t.requirements for t in terms)]
        )
        builder = DiagramBuilder()
        model_system = builder.AddNamedSystem(
            "robot_model",
            RobotModelSystem(
                model=model,
                requirements=requirements,
                command_delay_periods=controller.command_delay_periods,
            ),
        )
        self.model_system = model_system
        self.controller = builder.AddSystem(controller)
        builder.ExportInput(model_system.state_input, "estimated_state")
        builder.ExportInput(controller.qp_enabled_input, "qp_enabled")
        for port in controller.parameters.ports.values():  # the strategy's (GHC: priorities)
            builder.ExportInput(port, port.get_name())
        robot_state = model_system.robot_state_output
        builder.Connect(robot_state, controller.robot_state_input)
        if controller.command_delay_periods:
            # The commands in flight (held state): the joint limits predict where they lead.
            builder.Connect(
                controller.accelerations_in_flight_output,
                model_system.accelerations_in_flight_input,
            )
        for name, task in self.tasks.items():
            builder.AddSystem(task)
            builder.Connect(robot_state, task.robot_state_input)
            builder.Connect(task.command_output, controller.command_inputs[name])
            builder.ExportInput(task.reference_input, f"reference_{name}")
        for system in constraint_systems:
            builder.AddSystem(system)
            builder.Connect(robot_state, system.robot_state_input)
            builder.Connect(system.command_output, controller.command_inputs[system.get_name()])
        builder.ExportOutput(controller.torques_output, "actuation")
        for port in ("accelerations", "contact_forces", "status", "solve_time"):
            builder.ExportOutput(controller.GetOutputPort(port), port)
        for name, task in self.tasks.items():
            builder.ExportOutput(task.error_output, f"error_{name}")
            # A task may read a controller output (e.g. the commanded torques for its error)
            # and expose more inputs (e.g. a measurement): both declared by its system class.
            for port, output in getattr(task, "controller_inputs", {}).items():
                builder.Connect(controller.GetOutputPort(output), task.GetInputPort(port))
            for port in getattr(task, "exported_inputs", ()):
                builder.ExportInput(task.GetInputPort(port), f"{port}_{name}")
        # Client systems drive a task's or a contact's port parameters (weight, active).
        for name, system in {**self.tasks, **self.contacts}.items():
            for parameter, port in system.parameters.ports.items():
                builder.ExportInput(port, f"{parameter}_{name}")
        builder.BuildInto(self)
        self.set_name(diagram_name)
        self.estimated_state_input = self.GetInputPort("estimated_state")
        self.actuation_output = self.GetOutputPort("actuation")
        self.status_output = self.GetOutputPort("status")

    @staticmethod
    def AddToBuilder(
        builder: DiagramBuilder,
        *,
        plant: MultibodyPlant,
        taskset: TaskSet | Iterable,
        model_instance=None,
        control_plant: MultibodyPlant | None = None,
        name: str | None = None,
        **options,
    ) -> WholeBodyController:
        """Adds a controller to ``builder`` and wires it to the simulated ``plant``, in
        the manner of Drake's ``*.AddToBuilder`` helpers: the plant's state output (of
        ``model_instance``) to ``estimated_state``, ``actuation`` to the plant's
        actuation input (of ``model_instance``). Returns the controller (its other
        ports stay free: references, weights, ``qp_enabled``).

        Example (iCub standing)::

            builder = DiagramBuilder()
            sim = add_icub_simulation(builder)
            wbc = WholeBodyController.AddToBuilder(
                builder, plant=sim.plant, model_instance=sim.model_instance,
                control_plant=make_icub_control_plant(),
                taskset=read_taskset("tasksets/standing.xml"))

        Args:
            builder: The DiagramBuilder that holds ``plant``.
            plant: The simulated (or real robot's) plant, finalized.
            taskset: As for the constructor.
            model_instance: The robot's model instance in ``plant``; None: the plant's
                only instance with actuators.
            control_plant: The controller's own plant of the same robot (kinematics
                and dynamics, no SceneGraph: fastest); None: ``plant`` itself (its
                state must then be the robot's alone, e.g. the robot on a welded
                ground).
            name: The controller's name; None: :func:`controller_name` of the task
                set, made unique in ``builder`` by a suffix "_2", "_3", ...
            options: The constructor's other keyword arguments (``period``,
                ``solver``, ``strategy``, ...).

        Raises:
            InvalidInputError: for a plant whose instance's state or actuation does not
                match the control plant's (naming both sizes).
        """
        if model_instance is None:
            model_instance = _actuated_instance(plant)
        control = plant if control_plant is None else control_plant
        if not isinstance(taskset, TaskSet):
            taskset = TaskSet.from_configs(list(taskset))
        if name is None:
            taken = {s.get_name() for s in builder.GetSystems()}
            base = controller_name(taskset)
            name, k = base, 2
            while name in taken:
                name, k = f"{base}_{k}", k + 1
        controller = builder.AddSystem(
            WholeBodyController(plant=control, taskset=taskset, name=name, **options)
        )
        state = plant.get_state_output_port(model_instance)
        actuation = plant.get_actuation_input_port(model_instance)
        expected = control.num_positions() + control.num_velocities()
        if state.size() != expected or actuation.size() != control.num_actuated_dofs():
            raise InvalidInputError(
                f"AddToBuilder: the plant's instance {plant.GetModelInstanceName(model_instance)!r}"
                f" has a state of {state.size()} and an actuation of {actuation.size()}, the "
                f"control plant {expected} and {control.num_actuated_dofs()}: give the robot's "
                "model_instance, or a control_plant of the same robot"
            )
        builder.Connect(state, controller.estimated_state_input)
        builder.Connect(controller.actuation_output, actuation)
        return controller

    def _priority_matrix(self, overrides, file) -> np.ndarray:
        """GHC's initial α: strict by the tasks' levels, then the overrides
        {(task, under): α} (a task set's ``<priority>`` entries)."""
        names = list(self.tasks)
        alpha = priorities_from_levels(names, {n: t.level for n, t in self.tasks.items()})
        for (task, under), value in dict(overrides).items():
            for which in (task, under):
                if which not in self.tasks:
                    raise TaskSetError(
                        f"priority of {task!r} under {under!r}: no task {which!r}; tasks: {names}",
                        file=file,
                    )
            if task == under or not (np.isfinite(value) and 0.0 <= value <= 1.0):
                raise TaskSetError(
                    f"priority of {task!r} under {under!r}: alpha={value!r}: expected a "
                    "number in [0, 1] between two different tasks",
                    file=file,
                )
            alpha[names.index(task), names.index(under)] = value
        return alpha

    def _constraint_configs(self, given: list, joint_limits: bool) -> list:
        """The task set's constraints plus the default ones it does not configure."""
        configured = {registry.type_of_config(c).name: c for c in given}
        configs = []
        for info in registry.types():
            if info.kind is not Kind.CONSTRAINT:
                continue
            config = configured.pop(info.name, None)
            if config is None:
                if not info.default:
                    continue
                config = info.config(name=info.name)
            if not config.enabled:
                continue
            if not joint_limits and getattr(config, "joint_limit", False):
                continue
            configs.append(config)
        return configs

    # ----- GHC priorities ---------------------------------------------------------------------
    def _ghc(self):
        if self.strategy != Ghc.name:
            raise InvalidInputError(
                f"priorities are GHC's (strategy={Ghc.name!r}); this controller's strategy is "
                f"{self.strategy!r}"
            )
        return self.controller

    def _priority_matrix_in_effect(self, context) -> np.ndarray:
        ghc = self._ghc()
        n = len(ghc.task_names)
        return ghc.parameters.get(self.GetSubsystemContext(ghc, context), "priorities").reshape(
            n, n
        )

    def priorities(self, context) -> dict[tuple[str, str], float]:
        """GHC: the priority matrix in effect, {(task, under): α} (α > 0 entries only)."""
        alpha = self._priority_matrix_in_effect(context)
        names = self.controller.task_names
        return {
            (names[i], names[j]): float(alpha[i, j])
            for i in range(len(names))
            for j in range(len(names))
            if i != j and alpha[i, j] > 0
        }

    def set_priority(self, context, task: str, under: str, alpha: float) -> None:
        """GHC: sets how much ``task`` yields to ``under`` (α in [0, 1]); the
        matrix in effect ramps there over the priority transition time.

        Raises:
            InvalidInputError: for another strategy, an unknown task or a bad α.
        """
        ghc = self._ghc()
        names = ghc.task_names
        for which in (task, under):
            if which not in names:
                raise InvalidInputError(f"no task {which!r}; tasks: {names}")
        if task == under or not (np.isfinite(alpha) and 0.0 <= alpha <= 1.0):
            raise InvalidInputError(
                f"priority of {task!r} under {under!r}: alpha={alpha!r}: expected a number "
                "in [0, 1] between two different tasks"
            )
        sub = self.GetMutableSubsystemContext(ghc, context)
        n = len(names)
        matrix = ghc.parameters.get_stored(sub, "priorities").reshape(n, n)
        matrix[names.index(task), names.index(under)] = alpha
        ghc.parameters.set(sub, "priorities", matrix.reshape(-1))

    def swap_priorities(self, context, a: str, b: str) -> None:
        """GHC: exchanges α(a, b) and α(b, a) (e.g. puts ``a`` above ``b`` when it was
        under it), ramped over the priority transition time."""
        ghc = self._ghc()
        current = ghc.parameters.get_stored(self.GetSubsystemContext(ghc, context), "priorities")
        n = len(ghc.task_names)
        matrix = current.reshape(n, n)
        for which in (a, b):
            if which not in ghc.task_names:
                raise InvalidInputError(f"no task {which!r}; tasks: {ghc.task_names}")
        i, j = ghc.task_names.index(a), ghc.task_names.index(b)
        self.set_priority(context, a, b, float(matrix[j, i]))
        self.set_priority(context, b, a, float(matrix[i, j]))

    # ----- one tick, without a Simulator --------------------------------------------------------
    def tick(self, context, *, advance_time: bool = True) -> TickResult:
        """Computes one control tick in ``context`` and returns its command and status.

        The one-shot evaluation, for unit tests and for programs that call the
        controller from their own loop (a ``compute(q, v, t) → τ``)::

            context = wbc.CreateDefaultContext()
            context.SetTime(t)
            wbc.estimated_state_input.FixValue(context, np.concatenate([q, v]))
            tau, status = wbc.tick(context)[:2]

        Why a method: the controller's outputs are held discrete state (a command
        is sent one period after the state it was computed from, as on a real
        robot), so ``FixValue`` then ``Eval(actuation)`` reads the held command
        (zeros before the first tick), and ``ExecuteForcedEvents`` does nothing (the
        tick is a periodic event). ``tick`` does what a Simulator does at a tick
        time: when the Context was not initialized yet, the initialization events
        run first (the tasks latch their references at the current state), then
        every periodic update of the Diagram at the Context's time (the QP, the
        ramps, a contact-wrench task's integral) is applied; with ``advance_time``
        the Context's time then moves on by one control period, as a Simulator's
        would before the next tick (activation ramps follow the time). The result
        is what the first tick of a Simulator started from the same Context
        computes (``tests/test_drake_users.py`` checks it to the bit), and the
        ``actuation`` output then holds it.

        Args:
            context: A Context of this Diagram (its ``estimated_state`` input fixed,
                and any reference or parameter port a test wants).
            advance_time: Whether to advance the Context's time by one period.

        Returns:
            A :class:`TickResult` (``actuation``, ``status``, ``accelerations``,
            ``contact_forces``; copies).

        Raises:
            InvalidInputError: when the ``estimated_state`` input has no value.
        """
        if not self.estimated_state_input.HasValue(context):
            raise InvalidInputError(
                f"{self.get_name()}.tick: the 'estimated_state' input port has no value "
                "(FixValue it to the plant state [q; v])"
            )
        controller = self.controller
        sub = self.GetSubsystemContext(controller, context)
        if not controller.is_initialized(sub):
            self.ExecuteInitializationEvents(context)
        context.SetDiscreteState(self.EvalUniquePeriodicDiscreteUpdate(context))
        result = TickResult(
            actuation=self.actuation_output.Eval(context).copy(),
            status=controller.status_output.Eval(sub),
            accelerations=self.GetOutputPort("accelerations").Eval(context).copy(),
            contact_forces=self.GetOutputPort("contact_forces").Eval(context).copy(),
        )
        if advance_time:
            context.SetTime(context.get_time() + controller.period)
        return result

    # ----- run-time parameters ---------------------------------------------------------------
    def _system(self, name: str):
        for group in (self.tasks, self.contacts, self.constraints):
            if name in group:
                return group[name]
        names = [*self.tasks, *self.contacts, *self.constraints]
        raise InvalidInputError(f"no task, contact or constraint {name!r}; names: {names}")

    def parameter_names(self) -> dict[str, tuple[str, ...]]:
        """Every system's run-time parameter names (system name → names)."""
        return {
            name: system.parameters.names
            for group in (self.tasks, self.contacts, self.constraints)
            for name, system in group.items()
        }

    def get_parameter(self, context, system: str, name: str):
        """The value in effect of run-time parameter ``name`` of task, contact or
        constraint ``system``, in this controller's ``context``."""
        s = self._system(system)
        return s.get_parameter(self.GetSubsystemContext(s, context), name)

    def set_parameter(self, context, system: str, name: str, value) -> None:
        """Sets run-time parameter ``name`` of ``system`` in this controller's ``context``
        (e.g. inside a running Simulator; see :mod:`ocra_drake.parameters`)."""
        s = self._system(system)
        s.set_parameter(self.GetMutableSubsystemContext(s, context), name, value)

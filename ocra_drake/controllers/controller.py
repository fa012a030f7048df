"""The whole-body QP controller: one Drake system, one pass over the terms per tick, and a
strategy object that decides what is solved.

Each tick it reads the robot state once and each task's and constraint's
``command`` (reference and run-time parameters), evaluates every term, assembles
a :class:`~ocra_drake.controllers.problem.TickProblem` and hands it to its
strategy (:mod:`ocra_drake.controllers.strategies`); a failed solve takes the
fallback (:mod:`ocra_drake.controllers.fallback`). The manual is
``docs/controller.md``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.solvers import SolutionResult
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from ocra_drake.controllers.blas import single_threaded_blas
from ocra_drake.controllers.fallback import (
    ControlMode,
    FallbackPolicy,
    cone_balance,
    contact_force_rows,
)
from ocra_drake.controllers.formulations import DEFAULT_FORMULATION, FORMULATIONS, Formulation
from ocra_drake.controllers.kernel import (
    DEFAULT_KERNEL,
    KERNELS,
    CompiledAssembly,
    require_kernel,
)
from ocra_drake.controllers.problem import TickProblem
from ocra_drake.controllers.qp import QpAssembler, Regularization, VariableLayout
from ocra_drake.controllers.solvers import make_backend
from ocra_drake.controllers.strategies import (
    DEFAULT_STRATEGY,
    StrategySetup,
    StrategySolution,
    strategy_class,
)
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import Requirements, RobotModel
from ocra_drake.parameters import RuntimeParameters
from ocra_drake.terms import DV, TAU

#: The largest command delay accepted, control periods.
MAX_COMMAND_DELAY = 10


def check_command_delay(command_delay_periods) -> None:
    """Raises InvalidInputError unless the command delay is an integer in [0, MAX_COMMAND_DELAY]."""
    value = command_delay_periods
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not 0 <= value <= MAX_COMMAND_DELAY
    ):
        raise InvalidInputError(
            f"command_delay_periods={value!r}: expected an integer number of control periods "
            f"in [0, {MAX_COMMAND_DELAY}] (0 for a Drake Diagram with a discrete MultibodyPlant)"
        )


@dataclass(frozen=True)
class ControllerStatus:
    """The controller's diagnostics at its last tick.

    Attributes:
        mode: The :class:`ControlMode` of the command being sent.
        success: Whether the last QP solved.
        consecutive_failures: Failed solves in a row.
        total_failures: Failed solves since the start.
        solve_time: Wall time of the last solve calls, s (kept outside the
            Context's state, so that identical Contexts stay identical).
        tick_time: Wall time of the whole last tick (terms, assembly, solve), s
            (also outside the state).
        ticks: Number of ticks done.
        solver_result: The solver's result at the last tick (Drake's
            ``SolutionResult`` name, e.g. "kSolutionFound", "kIterationLimit").
        limit_relaxations: Ticks whose QP the solver proved infeasible with the
            joint position and velocity limits and that was solved without them
            (mode :attr:`ControlMode.RELAXED`: every other constraint kept).
        timeouts: Failed solves that ran out of the wall-clock budget
            (``solver_time_limit``; always 0 without one). Each is also a failure.
        strategy: The strategy's own record (e.g. the hierarchy's level
            residuals), or None.
    """

    mode: ControlMode
    success: bool
    consecutive_failures: int
    total_failures: int
    solve_time: float
    tick_time: float
    ticks: int
    solver_result: str = "kSolutionResultNotSet"
    limit_relaxations: int = 0
    timeouts: int = 0
    strategy: Any = None

    @property
    def limits_relaxed(self) -> bool:
        """Whether the command of the last tick comes from the QP without the joint limits."""
        return self.mode == ControlMode.RELAXED


#: What a tick with its QP disabled (``qp_enabled`` input at 0) reports.
_DISABLED = StrategySolution(
    z=np.zeros(0),
    success=False,
    status="QP disabled (qp_enabled input)",
    status_code=int(SolutionResult.kSolverSpecificError),
    solve_time=0.0,
)

# Layout of the "info" discrete state group (no wall-clock times: those live in
# the workspace, so that two Contexts that went through the same ticks are equal).
(
    _I_MODE,
    _I_SUCCESS,
    _I_CONSEC,
    _I_TOTAL,
    _I_TICKS,
    _I_HOLD,
    _I_RESULT,
    _I_RELAXED,
    _I_TIMEOUTS,
    _I_INITIALIZED,
) = range(10)
_INFO_SIZE = 10
#: The phases of a tick, as :meth:`QpController.last_timing_split` reports them.
TIMING_KEYS = ("model", "commands", "assembly", "update", "solve")


class _Workspace:
    """Per-Context assembly and solver objects (a cache entry; a copy starts fresh ones,
    whose results depend only on the Context's state) and the last tick's timings."""

    def __init__(self, make):
        self._make = make
        self.formulation, self.assembler, self.compiled, self.strategy = make()
        self.last_split = dict.fromkeys(TIMING_KEYS, 0.0)
        self.last_status = ""
        self.problem: TickProblem | None = None
        self.relaxed = False
        self.solve_time = 0.0
        self.tick_time = 0.0

    def __deepcopy__(self, memo):
        return _Workspace(self._make)


class QpController(LeafSystem):
    """Whole-body QP controller, periodic, its outputs held between ticks.

    .. pydrake_system::

        name: QpController
        input_ports:
        - robot_state
        - command_<task> (one per task)
        - command_<constraint> (one per constraint system)
        - qp_enabled (optional)
        - <strategy parameter> (optional, e.g. priorities under GHC)
        output_ports:
        - torques
        - accelerations
        - contact_forces
        - status
        - solve_time
        - accelerations_in_flight

    - ``torques`` (na, N·m, actuator order): the command, always within the
      actuator limits;
    - ``accelerations`` (nv): the QP's ν̇ (NaN after a failed QP);
    - ``contact_forces`` (each contact's force variables: 3 for a point
      contact, 3 per corner for a planar one; N, world axes, force on the
      robot), in the order of :attr:`contact_names` (NaN after a failed QP);
    - ``status``: abstract :class:`ControllerStatus`;
    - ``solve_time`` (1, s): wall time of the last solve;
    - ``accelerations_in_flight`` (D·nv, rad/s²): the ν̇ of the last D
      commands, oldest first (NaN for a failed QP's), D =
      ``command_delay_periods``.

    All outputs come from the controller's discrete state: they change only
    at ticks (every ``period`` seconds, from t = 0).

    Args:
        model: Shared robot model.
        tasks: The task systems (their ``command`` outputs feed
            ``command_<task>``; their terms are evaluated here).
        constraints: The constraint and contact systems (likewise).
        strategy: How the tasks are combined: a registered strategy's name
            (:func:`~ocra_drake.controllers.strategies.strategy_names`).
        strategy_settings: The strategy's own settings (e.g. ``relaxation``
            for "hocra", ``priorities`` for "ghc").
        period: Control period, s (default 1 ms = 1 kHz).
        solver: The QP backend (:data:`~ocra_drake.controllers.solvers.SOLVERS`);
            None: the strategy's default.
        solver_options: Extra solver options.
        regularization: Diagonal regularization of ν̇, τ, f.
        fallback: The safe command used when the QP fails.
        torque_limit_scale: Fraction of the effort limits the command may use
            (the output clip and the fallback use the same limits).
        formulation: The solver's variables: "full" (x = [ν̇; τ; f]),
            "acc-force" (τ eliminated) or "reduced" (ν̇ eliminated).
        solver_time_limit: Wall-clock budget of each solve, s, for a real-time
            deployment that wants one (a solve out of time fails: the fallback
            takes over and ``status.timeouts`` counts it). None (the default):
            iteration limits only, so a Context's result never depends on the
            machine's load.
        command_delay_periods: D, how many control periods pass between the
            state a command is computed from and the state it starts to act on
            (0 in a Drake Diagram with a discrete MultibodyPlant; a
            ``DiscreteTimeDelay`` of N ticks makes it N + 1): the joint limits
            predict the state the commands in flight lead to.
        kernel: How the terms are assembled each tick: "compiled" (the default,
            :mod:`~ocra_drake.controllers.kernel`: one C++ call; a task type the
            kernel lacks runs through its Python term) or "python" (every term's
            Python code: the readable reference, slower).

    Raises:
        InvalidInputError: for a bad argument.
        OcraDrakeError: with ``kernel="compiled"`` when the kernel was not built
            (it names what the build needs).
    """

    #: What the controller itself reads from the robot state (the fallback's gravity).
    requirements = Requirements(dynamics=True)

    def __init__(
        self,
        *,
        model: RobotModel,
        tasks: Sequence,
        constraints: Sequence,
        strategy: str = DEFAULT_STRATEGY,
        strategy_settings: Mapping | None = None,
        period: float = 1e-3,
        solver: str | None = None,
        solver_options: dict | None = None,
        regularization: Regularization = Regularization(),
        fallback: FallbackPolicy = FallbackPolicy(),
        torque_limit_scale: float = 1.0,
        formulation: str = DEFAULT_FORMULATION,
        solver_time_limit: float | None = None,
        command_delay_periods: int = 0,
        kernel: str = DEFAULT_KERNEL,
    ):
        super().__init__()
        single_threaded_blas()
        check_command_delay(command_delay_periods)
        strategy_type = strategy_class(strategy)
        unknown = sorted(set(strategy_settings or {}) - set(strategy_type.settings))
        if unknown:
            raise InvalidInputError(
                f"strategy {strategy!r}: unknown settings {unknown!r}; it takes "
                f"{list(strategy_type.settings) or 'none'}"
            )
        if formulation not in FORMULATIONS:
            raise InvalidInputError(
                f"formulation={formulation!r}: valid choices are {FORMULATIONS}"
            )
        if kernel not in KERNELS:
            raise InvalidInputError(f"kernel={kernel!r}: valid choices are {KERNELS}")
        if kernel == "compiled":
            require_kernel()
        #: "compiled" or "python": how the terms are assembled.
        self.kernel = kernel
        if not (np.isfinite(period) and period > 0):
            raise InvalidInputError(f"period={period!r}: expected a positive number of seconds")
        if not (np.isfinite(torque_limit_scale) and 0 < torque_limit_scale <= 1):
            raise InvalidInputError(
                f"torque_limit_scale={torque_limit_scale!r}: expected a fraction in (0, 1]"
            )
        tasks, constraints = list(tasks), list(constraints)
        if not tasks:
            raise InvalidInputError("a controller needs at least one task")
        solver = strategy_type.default_solver if solver is None else solver
        shapes = [tuple(c.shape) for c in constraints]
        cones = any(r.cone for shape in shapes for r in shape)
        # A bad solver, option or budget fails here, not at the first tick.
        self.solver_time_limit = make_backend(
            solver, solver_options, cones=cones, time_limit=solver_time_limit
        ).time_limit
        self.set_name("QpController")
        self.model = model
        self.period = float(period)
        self.solver = solver
        self.strategy = strategy
        self.fallback = fallback
        self.torque_lower = torque_limit_scale * model.torque_min
        self.torque_upper = torque_limit_scale * model.torque_max
        blocks = {DV: model.nv, TAU: model.na}
        for c in constraints:
            for block, size in c.blocks.items():
                if block in blocks:
                    raise InvalidInputError(f"variable block {block} declared twice")
                blocks[block] = size
        self.layout = VariableLayout(blocks)
        self.formulation = formulation
        self.task_names = [t.get_name() for t in tasks]
        self.constraint_names = [c.get_name() for c in constraints]
        self.contact_names = [b.contact for b in self.layout.force_blocks()]
        self._task_terms = tuple(t.term for t in tasks)
        self._constraint_terms = tuple(c.term for c in constraints)
        #: The contacts' terms (for the fallback's Jacobians), by force block.
        self._contact_terms = {
            c.term.force_block: c.term for c in constraints if hasattr(c.term, "force_block")
        }

        def make():
            form = Formulation(formulation, self.layout, model)
            assembler = QpAssembler(self.layout, shapes, regularization, form)
            compiled = None
            if kernel == "compiled":
                compiled = CompiledAssembly(
                    assembler,
                    self._task_terms,
                    self._constraint_terms,
                    model,
                    self._relaxable_rows,
                )
            strategy_object = strategy_type(setup, **dict(strategy_settings or {}))
            return form, assembler, compiled, strategy_object

        # Learn the problem's shape, and refuse an unusable formulation, now.
        probe = QpAssembler(
            self.layout, shapes, regularization, Formulation(formulation, self.layout, model)
        )
        setup = StrategySetup(
            num_z=probe.formulation.num_z,
            num_rows=probe.qp.A.shape[0],
            cones=cones,
            task_names=tuple(self.task_names),
            task_levels=tuple(t.level for t in tasks),
            task_sizes=tuple(t.num_rows for t in tasks),
            solver=solver,
            solver_options=solver_options,
            time_limit=self.solver_time_limit,
        )
        self.strategy_setup = setup
        #: Where each block sits in the solver's variables z.
        self.z_slices = dict(probe.formulation.z_slices)
        #: Each linear constraint's rows in the problem's A (name → slice).
        self.constraint_rows = dict(
            zip(probe.qp.constraint_names, probe.qp.constraint_rows, strict=True)
        )
        prototype = strategy_type(setup, **dict(strategy_settings or {}))
        # The joint position and velocity limits' rows: a QP that the solver proves
        # infeasible with them is solved again without them (see _solve).
        relaxable = {c.get_name() for c in constraints if getattr(c.config, "joint_limit", False)}
        rows = [
            np.arange(r.start, r.stop)
            for name, r in zip(probe.qp.constraint_names, probe.qp.constraint_rows, strict=True)
            if name in relaxable
        ]
        self._relaxable_rows = np.concatenate(rows) if rows else None
        n = self.layout.num_variables

        self.robot_state_input = self.DeclareAbstractInputPort(
            "robot_state", AbstractValue.Make(object())
        )
        self.command_inputs = {
            name: self.DeclareAbstractInputPort(f"command_{name}", AbstractValue.Make(object()))
            for name in [*self.task_names, *self.constraint_names]
        }
        self._task_command_ports = tuple(self.command_inputs[n_] for n_ in self.task_names)
        self._constraint_command_ports = tuple(
            self.command_inputs[n_] for n_ in self.constraint_names
        )
        #: Optional: 0 makes every tick skip the QP and send the fallback
        #: (a solver outage on purpose, or a supervisor's stop); 1 or unconnected: normal.
        self.qp_enabled_input = self.DeclareVectorInputPort("qp_enabled", 1)
        #: The strategy's run-time parameters (e.g. GHC's priorities), with their ports.
        self.parameters = RuntimeParameters(
            self,
            prototype.parameter_specs(),
            f"strategy {strategy!r}",
            transition_time=getattr(prototype, "transition_time", 0.0),
            period=self.period,
        )
        self._stiffness = fallback.stiffness * self.torque_upper
        self._damping = fallback.damping * self.torque_upper
        self._actuated = np.asarray(model.actuated_velocity_indices)
        self._unactuated = np.setdiff1d(np.arange(model.nv), self._actuated)
        self._tau_index = self.DeclareDiscreteState(model.na)
        # No solution before the first tick: accelerations and forces read NaN.
        self._dv_index = self.DeclareDiscreteState(np.full(model.nv, np.nan))
        num_forces = sum(self.layout.sizes[b] for b in self.layout.force_blocks())
        self._f_index = self.DeclareDiscreteState(np.full(num_forces, np.nan))
        self._x_index = self.DeclareDiscreteState(np.full(n, np.nan))
        self._good_tau_index = self.DeclareDiscreteState(model.na)
        # The actuated joints' positions at the last solved tick (the fallback's PD target).
        self._good_q_index = self.DeclareDiscreteState(model.na)
        self._info_index = self.DeclareDiscreteState(_INFO_SIZE)
        #: D, the command delay of the loop, in control periods.
        self.command_delay_periods = int(command_delay_periods)
        self._in_flight_index = self.DeclareDiscreteState(
            np.full(self.command_delay_periods * model.nv, np.nan)
        )
        #: The strategy's state entries: name → discrete state index.
        self._strategy_state = {
            name: self.DeclareDiscreteState(np.asarray(value, dtype=float))
            for name, value in prototype.state().items()
        }
        self._workspace = self.DeclareCacheEntry(
            "qp_workspace",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(_Workspace(make)),
                calc=lambda context, value: None,
            ),
            {self.nothing_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._tick)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

        self.torques_output = self.DeclareStateOutputPort("torques", self._tau_index)
        self.accelerations_output = self.DeclareStateOutputPort("accelerations", self._dv_index)
        self.contact_forces_output = self.DeclareStateOutputPort("contact_forces", self._f_index)
        self.accelerations_in_flight_output = self.DeclareStateOutputPort(
            "accelerations_in_flight", self._in_flight_index
        )
        # The timings come from the workspace, which the tick writes together
        # with the info state: the state ticket covers both.
        timing_tickets = {self.discrete_state_ticket(self._info_index)}
        self.status_output = self.DeclareAbstractOutputPort(
            "status",
            alloc=lambda: AbstractValue.Make(
                ControllerStatus(ControlMode.NONE, False, 0, 0, 0.0, 0.0, 0)
            ),
            calc=self._calc_status,
            prerequisites_of_calc=timing_tickets
            | {self.discrete_state_ticket(i) for i in self._strategy_state.values()},
        )
        self.solve_time_output = self.DeclareVectorOutputPort(
            "solve_time",
            1,
            self._calc_solve_time,
            prerequisites_of_calc=timing_tickets,
        )

    # ----- the tick --------------------------------------------------------------------------
    def _initialize(self, context, discrete_state) -> EventStatus:
        info = context.get_discrete_state(self._info_index).get_value().copy()
        info[_I_INITIALIZED] = 1.0
        discrete_state.get_mutable_vector(self._info_index).SetFromVector(info)
        return EventStatus.Succeeded()

    def is_initialized(self, context) -> bool:
        """Whether the initialization events ran in this Context (a Simulator's
        ``Initialize``, or ``ExecuteInitializationEvents``)."""
        return bool(self._info(context)[_I_INITIALIZED])

    def commands(self, context) -> tuple[list, list]:
        """This tick's commands: each task's (reference and parameters) and each
        constraint's (its parameters), from the systems' ``command`` outputs."""
        return (
            [port.Eval(context) for port in self._task_command_ports],
            [port.Eval(context) for port in self._constraint_command_ports],
        )

    def assemble(self, ws: _Workspace, state, task_commands, constraint_params) -> TickProblem:
        """This tick's problem: every term evaluated once at ``state`` with its system's
        command, assembled in the solver's variables (by the compiled kernel, or the
        Python terms)."""
        if ws.compiled is not None:
            return ws.compiled.assemble(state, task_commands, constraint_params)
        objectives = [
            term.objective(state, command.reference, command.params, **command.extras)
            for term, command in zip(self._task_terms, task_commands, strict=True)
        ]
        constraint_sets = [
            term.constraints(state, params)
            for term, params in zip(self._constraint_terms, constraint_params, strict=True)
        ]
        problem = ws.assembler.assemble(objectives, constraint_sets)
        problem.relaxable_rows = self._relaxable_rows
        return problem

    def _tick(self, context, discrete_state) -> EventStatus:
        start = time.perf_counter()
        ws = self._ws(context)
        robot_state = self.robot_state_input.Eval(context)
        t_model = time.perf_counter()
        task_commands, constraint_params = self.commands(context)
        t_commands = time.perf_counter()
        problem = ws.problem = self.assemble(ws, robot_state, task_commands, constraint_params)
        t_assembled = time.perf_counter()
        ws.relaxed = False
        if self.qp_enabled_input.HasValue(context) and self.qp_enabled_input.Eval(context)[0] < 0.5:
            solution = _DISABLED
        else:
            solution = self._solve(context, ws, problem)
        t_solved = time.perf_counter()
        ws.last_split = {
            "model": t_model - start,
            "commands": t_commands - t_model,
            "assembly": t_assembled - t_commands,
            "update": t_solved - t_assembled - solution.solve_time,
            "solve": solution.solve_time,
        }
        ws.last_status = solution.status

        info = context.get_discrete_state(self._info_index).get_value().copy()
        lo, hi = self.torque_lower, self.torque_upper
        layout = self.layout
        for name, value in solution.state.items():
            discrete_state.get_mutable_vector(self._strategy_state[name]).SetFromVector(value)
        if solution.success:
            x = ws.formulation.recover(solution.z)
            tau = np.clip(x[layout[TAU]], lo, hi)
            mode = ControlMode.RELAXED if ws.relaxed else ControlMode.QP
            info[_I_CONSEC] = 0
            info[_I_HOLD] = 0
            discrete_state.get_mutable_vector(self._x_index).SetFromVector(x)
            discrete_state.get_mutable_vector(self._dv_index).SetFromVector(x[layout[DV]])
            forces = [x[layout[b]] for b in layout.force_blocks()]
            if forces:
                discrete_state.get_mutable_vector(self._f_index).SetFromVector(
                    np.concatenate(forces)
                )
            discrete_state.get_mutable_vector(self._good_tau_index).SetFromVector(tau)
            discrete_state.get_mutable_vector(self._good_q_index).SetFromVector(
                robot_state.actuated_q
            )
        else:
            had_success = info[_I_TICKS] > info[_I_TOTAL]
            info[_I_CONSEC] += 1
            info[_I_TOTAL] += 1
            info[_I_TIMEOUTS] += 1.0 if solution.timed_out else 0.0
            if had_success and info[_I_HOLD] < self.fallback.hold_ticks:
                info[_I_HOLD] += 1
                mode = ControlMode.HOLD
                tau = context.get_discrete_state(self._good_tau_index).get_value().copy()
            else:
                mode = ControlMode.BALANCE
                q_good = context.get_discrete_state(self._good_q_index).get_value()
                if not had_success:
                    q_good = robot_state.actuated_q  # nothing better known: hold here
                tau = np.clip(
                    self.balance_torques(robot_state, problem, ws.formulation.z_slices, q_good),
                    lo,
                    hi,
                )
            # The next tick warm-starts from the last good solution (kept in
            # _x_index), not from a failed iterate, and not cold (a cold restart
            # of a hard problem fails again for ticks in a row).
            # No QP solution this tick: accelerations and forces read NaN.
            for index in (self._dv_index, self._f_index):
                vector = discrete_state.get_mutable_vector(index)
                vector.SetFromVector(np.full(vector.size(), np.nan))
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(tau)
        if self.command_delay_periods:  # drop the oldest, add this tick's (NaN: failed)
            history = context.get_discrete_state(self._in_flight_index).get_value()
            dv = x[layout[DV]] if solution.success else np.full(self.model.nv, np.nan)
            discrete_state.get_mutable_vector(self._in_flight_index).SetFromVector(
                np.concatenate([history[self.model.nv :], dv])
            )
        info[_I_MODE] = mode
        info[_I_SUCCESS] = 1.0 if solution.success else 0.0
        info[_I_RESULT] = solution.status_code
        info[_I_TICKS] += 1
        info[_I_RELAXED] += 1.0 if mode == ControlMode.RELAXED else 0.0
        ws.solve_time = solution.solve_time
        ws.tick_time = time.perf_counter() - start
        discrete_state.get_mutable_vector(self._info_index).SetFromVector(info)
        return EventStatus.Succeeded()

    def _strategy_values(self, context) -> dict[str, np.ndarray]:
        return {
            name: context.get_discrete_state(index).get_value()
            for name, index in self._strategy_state.items()
        }

    def _solve(self, context, ws: _Workspace, problem: TickProblem) -> StrategySolution:
        """This tick's solve by the strategy, in the solver's variables z."""
        x_prev = context.get_discrete_state(self._x_index).get_value()
        guess = ws.formulation.guess(x_prev) if np.all(np.isfinite(x_prev)) else None
        state = self._strategy_values(context)
        params = self.parameters.values(context)
        solution = ws.strategy.solve(problem, guess, state, params)
        if solution.infeasible and problem.relaxable_rows is not None:
            # The joint limits are acceleration bounds computed joint by joint (each
            # joint's braking from the torque limits): after a push they can ask
            # together for more than the torques allow, and the QP is infeasible. The
            # fallback would ignore every limit and every task; solving again without
            # the joint-limit rows keeps the tasks, the contacts, the torque limits
            # and the equation of motion (mode RELAXED; the status counts these
            # ticks). Only a proof of infeasibility does this: any other failure
            # (an iteration limit, a time-out, a numerical error) goes to the
            # fallback and counts as a failure.
            rows = problem.relaxable_rows
            problem.qp.lower[rows] = -np.inf
            problem.qp.upper[rows] = np.inf
            cold = {name: np.zeros_like(value) for name, value in state.items()}
            retry = ws.strategy.solve(problem, guess, {**state, **cold}, params)
            if retry.success:
                ws.relaxed = True
                retry.solve_time += solution.solve_time
                retry.update_time += solution.update_time
                return retry
        return solution

    def balance_torques(self, robot_state, problem: TickProblem, z_slices, q_good) -> np.ndarray:
        """The BALANCE fallback command (before clipping), N·m: the smallest torques
        holding the robot at rest on its active contacts with forces inside their
        friction cones (:meth:`balance_forces`), plus the PD toward ``q_good``
        (see :mod:`ocra_drake.controllers.fallback`).

        Args:
            robot_state: This tick's robot state.
            problem: This tick's problem (an inactive contact's forces have zero bounds).
            z_slices: Where each force block sits in the QP's variables.
            q_good: The PD's target, actuated joints, rad.
        """
        tau, _ = self.balance_forces(robot_state, problem, z_slices)
        return (
            tau
            + self._stiffness * (q_good - robot_state.actuated_q)
            - self._damping * robot_state.actuated_v
        )

    def balance_forces(self, robot_state, problem: TickProblem, z_slices) -> tuple:
        """The static balance of the BALANCE command: (τ (na,), N·m, {contact: its
        forces (world axes, on the robot), N}), the forces within the QP's rows on
        them (:func:`~ocra_drake.controllers.fallback.cone_balance`); an inactive
        contact's forces are zero. Arguments as in :meth:`balance_torques`."""
        qp = problem.qp
        blocks = self.layout.force_blocks()
        # An inactive contact's forces have zero bounds: no force.
        free = (qp.var_lower != 0.0) | (qp.var_upper != 0.0)
        active = [b for b in blocks if free[z_slices[b]].any()]
        jacobian_T = np.hstack(
            [self._contact_terms[b].jacobian(robot_state).J.T for b in active]
            or [np.zeros((self.model.nv, 0))]
        )
        rows = contact_force_rows(qp, [z_slices[b] for b in active], [z_slices[b] for b in blocks])
        balance = cone_balance(
            robot_state.gravity_force,
            jacobian_T,
            self._actuated,
            self._unactuated,
            rows,
            self.fallback.force_regularization,
        )
        forces = {b.contact: np.zeros(self.layout.sizes[b]) for b in blocks}
        start = 0
        for block in active:
            size = self.layout.sizes[block]
            forces[block.contact] = balance.forces[start : start + size]
            start += size
        return balance.tau, forces

    # ----- outputs ---------------------------------------------------------------------------
    def _info(self, context) -> np.ndarray:
        return context.get_discrete_state(self._info_index).get_value()

    def _ws(self, context) -> _Workspace:
        return self._workspace.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()

    def _calc_status(self, context, output) -> None:
        info = self._info(context)
        ws = self._ws(context)
        output.set_value(
            ControllerStatus(
                mode=ControlMode(int(info[_I_MODE])),
                success=bool(info[_I_SUCCESS]),
                consecutive_failures=int(info[_I_CONSEC]),
                total_failures=int(info[_I_TOTAL]),
                solve_time=ws.solve_time,
                tick_time=ws.tick_time,
                ticks=int(info[_I_TICKS]),
                solver_result=SolutionResult(int(info[_I_RESULT])).name
                if info[_I_TICKS] > 0
                else "kSolutionResultNotSet",
                limit_relaxations=int(info[_I_RELAXED]),
                timeouts=int(info[_I_TIMEOUTS]),
                strategy=ws.strategy.status(self._strategy_values(context)),
            )
        )

    def _calc_solve_time(self, context, output) -> None:
        output.SetAtIndex(0, self._ws(context).solve_time)

    def last_timing_split(self, context) -> dict[str, float]:
        """Wall times (s) of the last tick's phases (:data:`TIMING_KEYS`): model (the
        robot state and its dynamics terms: the pydrake calls), commands (each
        system's reference and parameters), assembly (every term's rows: the
        kernel, or the Python terms), update (the strategy's work and the solvers'
        coefficient updates) and solve."""
        return dict(self._ws(context).last_split)

    def term_assembly(self, context) -> dict[str, str]:
        """Where each term type's rows are written: type name → "compiled" (the
        kernel) or "python" (its Python term; every type under ``kernel="python"``)."""
        ws = self._ws(context)
        if ws.compiled is not None:
            return dict(ws.compiled.where)
        terms = (*self._task_terms, *self._constraint_terms)
        return {type(term).__name__: "python" for term in terms}

    def last_solver_status(self, context) -> str:
        return self._ws(context).last_status

    def last_problem(self, context) -> TickProblem | None:
        """The problem of the last tick in ``context`` (its arrays are overwritten by
        the next), for inspection and tests."""
        return self._ws(context).problem

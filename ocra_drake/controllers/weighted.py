"""The weighted whole-body controller (OCRA's WOCRA), as a Drake system.

One QP per tick: the weighted sum of every active task's squared error plus
a small regularization, subject to every constraint (equation of motion,
contacts, limits). See :mod:`ocra_drake.controllers.qp` for the assembly and
:mod:`ocra_drake.controllers.solvers` for the solve.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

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
from ocra_drake.controllers.qp import QpAssembler, Regularization, VariableLayout
from ocra_drake.controllers.solvers import DEFAULT_SOLVER, QpSolution, make_backend
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.model import Requirements, RobotModel
from ocra_drake.terms import DV, TAU


@dataclass(frozen=True)
class ControllerStatus:
    """The controller's diagnostics at its last tick.

    Attributes:
        mode: The :class:`ControlMode` of the command being sent.
        success: Whether the last QP solved.
        consecutive_failures: Failed solves in a row.
        total_failures: Failed solves since the start.
        solve_time: Wall time of the last solve call, s (kept outside the
            Context's state, so that identical Contexts stay identical).
        tick_time: Wall time of the whole last tick (terms, assembly, solve), s
            (also outside the state).
        ticks: Number of ticks done.
        solver_result: The solver's result at the last tick (Drake's
            ``SolutionResult`` name, e.g. "kSolutionFound", "kIterationLimit").
        level_residuals: Hierarchical controllers: each priority level's
            weighted task residual ‖W^½(A x − b)‖ at the command, highest
            level first (NaN for a level not solved); empty for the weighted one.
        failed_level: Hierarchical controllers: the first priority level whose
            QP failed at the last tick (the command then serves the levels
            above it), or None.
        level_failures: Ticks at which a lower level failed (the higher ones solved).
        task_residuals: GHC: each task's weighted residual at the command, in
            the controller's task order (NaN for an inactive task).
        limit_relaxations: Ticks whose QP the solver proved infeasible with the
            joint position and velocity limits and that was solved without them
            (mode :attr:`ControlMode.RELAXED`: the command keeps every other
            constraint; see :meth:`WeightedController._solve`).
        timeouts: Failed solves that ran out of the wall-clock budget
            (``solver_time_limit``; always 0 without one). Each is also a failure.
    """

    mode: ControlMode
    success: bool
    consecutive_failures: int
    total_failures: int
    solve_time: float
    tick_time: float
    ticks: int
    solver_result: str = "kSolutionResultNotSet"
    level_residuals: tuple[float, ...] = ()
    failed_level: int | None = None
    level_failures: int = 0
    task_residuals: tuple[float, ...] = ()
    limit_relaxations: int = 0
    timeouts: int = 0

    @property
    def limits_relaxed(self) -> bool:
        """Whether the command of the last tick comes from the QP without the joint limits."""
        return self.mode == ControlMode.RELAXED


#: What a tick with its QP disabled (``qp_enabled`` input at 0) reports.
_DISABLED = QpSolution(
    x=np.zeros(0),
    success=False,
    status="QP disabled (qp_enabled input)",
    solve_time=0.0,
    status_code=int(SolutionResult.kSolverSpecificError),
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
) = range(9)
_INFO_SIZE = 9
_TIMING_KEYS = ("model", "tasks", "qp_update", "solve")


class _Workspace:
    """Per-Context solver state: the assembler, the backend and the last tick's
    timings (a cache entry; a copy starts a fresh solver, whose result depends
    only on the Context's state)."""

    def __init__(self, *args):
        self.args = args
        (
            layout,
            shapes,
            regularization,
            solver,
            options,
            time_limit,
            cones,
            formulation,
            model,
            extend,
        ) = args
        self.formulation = Formulation(formulation, layout, model)
        self.assembler = QpAssembler(layout, shapes, regularization, self.formulation)
        self.backend = make_backend(solver, options, cones=cones, time_limit=time_limit)
        self.last_split = dict.fromkeys(_TIMING_KEYS, 0.0)
        self.last_status = ""
        #: Whether this tick's command comes from the QP without the joint limits.
        self.relaxed = False
        self.solve_time = 0.0
        self.tick_time = 0.0
        extend(self)  # a subclass's solver objects (e.g. one backend per hierarchy level)

    def __deepcopy__(self, memo):
        return _Workspace(*self.args)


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


class WeightedController(LeafSystem):
    """Weighted QP whole-body controller (WOCRA), periodic, output held between ticks.

    .. pydrake_system::

        name: WeightedController
        input_ports:
        - robot_state
        - objective_<task> (one per task)
        - constraints_<constraint> (one per constraint system)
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
    - ``contact_forces`` (each contact's force variables: 3 for a point contact,
      3 per corner for a planar one; N, world axes, force on the robot),
      in the order of :attr:`contact_names` (NaN after a failed QP);
    - ``status``: abstract :class:`ControllerStatus`;
    - ``solve_time`` (1, s): wall time of the last solve;
    - ``accelerations_in_flight`` (D·nv, rad/s²): the ν̇ of the last D
      commands, oldest first (NaN for a failed QP's), D =
      ``command_delay_periods``: what acts before the next command does.

    All outputs come from the controller's discrete state: they change only
    at ticks (every ``period`` seconds, from t = 0).

    Args:
        model: Shared robot model.
        task_names: Names of the tasks whose objectives it reads.
        constraints: The constraint systems (their names, the variable
            blocks they introduce, e.g. contact forces, and their declared rows).
        period: Control period, s (default 1 ms = 1 kHz).
        solver: "osqp" (default, warm-started) or "clarabel".
        solver_options: Extra solver options.
        regularization: Diagonal regularization of ν̇, τ, f.
        fallback: The safe command used when the QP fails.
        torque_limit_scale: Fraction of the effort limits the command may
            use (the output clip and the fallback use the same limits).
        formulation: The solver's variables: "full" (x = [ν̇; τ; f]),
            "acc-force" (τ eliminated) or "reduced" (ν̇ eliminated); see
            :mod:`ocra_drake.controllers.formulations`.
        solver_time_limit: Wall-clock budget of each solve, s, for a real-time
            deployment that wants one (a solve that runs out of it fails: the
            fallback takes over and ``status.timeouts`` counts it). None (the
            default): solvers stop on their iteration limits only, so that a
            Context's result never depends on the machine's load.
        command_delay_periods: D, how many control periods pass between the
            state a command is computed from and the state it starts to act on,
            ≥ 0. 0 (the default) in a Drake Diagram that connects the
            controller to a discrete MultibodyPlant (measured: the plant's step
            from the state the controller read uses the command computed from
            it); a robot whose torques go out at the next tick has 1; each
            ``DiscreteTimeDelay`` of N ticks in the torque path adds N + 1.
            The joint limits take their bounds at the state the D commands in
            flight lead to (see
            :func:`~ocra_drake.constraints.joint_position_limits.predicted_joint_state`).
    """

    #: What the controller itself reads from the robot state (the fallback's gravity).
    requirements = Requirements(dynamics=True)

    def __init__(
        self,
        *,
        model: RobotModel,
        task_names,
        constraints,
        period: float = 1e-3,
        solver: str = DEFAULT_SOLVER,
        solver_options: dict | None = None,
        regularization: Regularization = Regularization(),
        fallback: FallbackPolicy = FallbackPolicy(),
        torque_limit_scale: float = 1.0,
        formulation: str = DEFAULT_FORMULATION,
        solver_time_limit: float | None = None,
        command_delay_periods: int = 0,
    ):
        super().__init__()
        single_threaded_blas()
        check_command_delay(command_delay_periods)
        if formulation not in FORMULATIONS:
            raise InvalidInputError(
                f"formulation={formulation!r}: valid choices are {FORMULATIONS}"
            )
        if not (np.isfinite(period) and period > 0):
            raise InvalidInputError(f"period={period!r}: expected a positive number of seconds")
        if not (np.isfinite(torque_limit_scale) and 0 < torque_limit_scale <= 1):
            raise InvalidInputError(
                f"torque_limit_scale={torque_limit_scale!r}: expected a fraction in (0, 1]"
            )
        shapes = [tuple(c.shape) for c in constraints]
        cones = any(r.cone for shape in shapes for r in shape)
        # Builds one backend now so that a bad solver, option or budget fails here,
        # not when the first Context allocates its workspace.
        probe_backend = make_backend(
            solver, solver_options, cones=cones, time_limit=solver_time_limit
        )
        #: The wall-clock budget per solve, s, or None (deterministic: iteration limits only).
        self.solver_time_limit = probe_backend.time_limit
        self._shapes = shapes
        self._regularization = regularization
        self._solver_options = solver_options
        self.set_name("WeightedController")
        self.model = model
        self.period = float(period)
        self.solver = solver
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
        # Refuses an unusable formulation now, and learns the number of QP rows.
        probe = QpAssembler(
            self.layout, shapes, regularization, Formulation(formulation, self.layout, model)
        )
        num_rows = probe.qp.A.shape[0] + probe.qp.H.shape[0]  # rows and variable bounds
        self.contact_names = [b.contact for b in self.layout.force_blocks()]
        self.task_names = list(task_names)
        self.constraint_names = [c.get_name() for c in constraints]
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
        self.objective_inputs = {
            name: self.DeclareAbstractInputPort(f"objective_{name}", AbstractValue.Make(object()))
            for name in self.task_names
        }
        self.constraint_inputs = {
            name: self.DeclareAbstractInputPort(f"constraints_{name}", AbstractValue.Make(object()))
            for name in self.constraint_names
        }
        #: Optional: 0 makes every tick skip the QP and send the fallback
        #: (a solver outage on purpose, or a supervisor's stop); 1 or unconnected: normal.
        self.qp_enabled_input = self.DeclareVectorInputPort("qp_enabled", 1)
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
        # The previous solution's active set (a flag per QP row): the warm start of
        # active-set backends, kept in the state so that a Context's result depends
        # on the Context alone.
        self._active_index = self.DeclareDiscreteState(np.zeros(num_rows))
        self._info_index = self.DeclareDiscreteState(_INFO_SIZE)
        #: D, the command delay of the loop, in control periods.
        self.command_delay_periods = int(command_delay_periods)
        self._in_flight_index = self.DeclareDiscreteState(
            np.full(self.command_delay_periods * model.nv, np.nan)
        )
        self._workspace = self.DeclareCacheEntry(
            "qp_workspace",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    _Workspace(
                        self.layout,
                        shapes,
                        regularization,
                        solver,
                        solver_options,
                        self.solver_time_limit,
                        cones,
                        formulation,
                        model,
                        self._extend_workspace,
                    )
                ),
                calc=lambda context, value: None,
            ),
            {self.nothing_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._tick)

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
            prerequisites_of_calc=timing_tickets,
        )
        self.solve_time_output = self.DeclareVectorOutputPort(
            "solve_time",
            1,
            self._calc_solve_time,
            prerequisites_of_calc=timing_tickets,
        )

    # ----- the tick --------------------------------------------------------------------------
    def _tick(self, context, discrete_state) -> EventStatus:
        start = time.perf_counter()
        ws = self._workspace.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()
        robot_state = self.robot_state_input.Eval(context)
        t_model = time.perf_counter()
        objectives = [port.Eval(context) for port in self.objective_inputs.values()]
        constraint_sets = [port.Eval(context) for port in self.constraint_inputs.values()]
        t_inputs = time.perf_counter()
        ws.relaxed = False
        if self.qp_enabled_input.HasValue(context) and self.qp_enabled_input.Eval(context)[0] < 0.5:
            ws.assembler.assemble([], constraint_sets)  # the fallback reads this tick's rows
            solution = _DISABLED
        else:
            solution = self._solve(context, ws, objectives, constraint_sets)
        t_solved = time.perf_counter()
        qp = ws.assembler.qp
        ws.last_split = {
            "model": t_model - start,
            "tasks": t_inputs - t_model,
            "qp_update": t_solved - t_inputs - solution.solve_time,
            "solve": solution.solve_time,
        }
        ws.last_status = solution.status

        info = context.get_discrete_state(self._info_index).get_value().copy()
        lo, hi = self.torque_lower, self.torque_upper
        layout = self.layout
        if solution.success:
            x = ws.formulation.recover(solution.x)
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
            self._store_warm_start(context, discrete_state, ws, solution)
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
                dynamics = ws.assembler.dynamics_constraint(constraint_sets)
                tau = np.clip(
                    self.balance_torques(
                        robot_state, dynamics, qp, ws.formulation.z_slices, q_good
                    ),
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

    def _solve(self, context, ws, objectives, constraint_sets) -> QpSolution:
        """This tick's solve: the weighted QP (subclasses solve a hierarchy instead).

        Returns the solution in the solver's variables z (the tick maps it to
        x with the formulation).
        """
        qp = ws.assembler.assemble(objectives, constraint_sets)
        x_prev = context.get_discrete_state(self._x_index).get_value()
        guess = ws.formulation.guess(x_prev) if np.all(np.isfinite(x_prev)) else None
        active = context.get_discrete_state(self._active_index).get_value()
        solution = ws.backend.solve(qp, guess, active if guess is not None else None)
        if solution.infeasible and self._relaxable_rows is not None:
            # The joint limits are acceleration bounds computed joint by joint (each
            # joint's braking from the torque limits): after a push they can ask
            # together for more than the torques allow, and the QP is infeasible. The
            # fallback would ignore every limit and every task; solving again without
            # the joint-limit rows keeps the tasks, the contacts, the torque limits
            # and the equation of motion (mode RELAXED; the status counts these
            # ticks). Only a proof of infeasibility does this: any other failure
            # (an iteration limit, a time-out, a numerical error) goes to the
            # fallback and counts as a failure.
            rows = self._relaxable_rows
            qp.lower[rows] = -np.inf
            qp.upper[rows] = np.inf
            retry = ws.backend.solve(qp, guess, None)
            if retry.success:
                ws.relaxed = True
                return dataclasses.replace(
                    retry,
                    solve_time=retry.solve_time + solution.solve_time,
                    update_time=retry.update_time + solution.update_time,
                )
        return solution

    def _extend_workspace(self, ws: _Workspace) -> None:
        """Adds a subclass's per-Context solver objects to a new workspace."""

    def _store_warm_start(self, context, discrete_state, ws, solution: QpSolution) -> None:
        """Keeps what the next tick's solve starts from (after a successful solve)."""
        if solution.active is not None:
            discrete_state.get_mutable_vector(self._active_index).SetFromVector(solution.active)

    def balance_torques(self, robot_state, dynamics, qp, z_slices, q_good) -> np.ndarray:
        """The BALANCE fallback command (before clipping), N·m: the smallest torques
        holding the robot at rest on its active contacts with forces inside their
        friction cones (:meth:`balance_forces`), plus the PD toward ``q_good``
        (see :mod:`ocra_drake.controllers.fallback`).

        Args:
            robot_state: This tick's robot state.
            dynamics: This tick's equation of motion (its force columns are −Jᵀ),
                or None.
            qp: This tick's QP (an inactive contact's forces have zero bounds).
            z_slices: Where each force block sits in the QP's variables.
            q_good: The PD's target, actuated joints, rad.
        """
        tau, _ = self.balance_forces(robot_state, dynamics, qp, z_slices)
        return (
            tau
            + self._stiffness * (q_good - robot_state.actuated_q)
            - self._damping * robot_state.actuated_v
        )

    def balance_forces(self, robot_state, dynamics, qp, z_slices) -> tuple[np.ndarray, dict]:
        """The static balance of the BALANCE command: (τ (na,), N·m, {contact: its
        forces (world axes, on the robot), N}), the forces within the QP's rows on
        them (:func:`~ocra_drake.controllers.fallback.cone_balance`); an inactive
        contact's forces are zero. Arguments as in :meth:`balance_torques`."""
        blocks = self.layout.force_blocks()
        active = []
        if dynamics is not None:
            # An inactive contact's forces have zero bounds: no force.
            free = (qp.var_lower != 0.0) | (qp.var_upper != 0.0)
            active = [b for b in blocks if free[z_slices[b]].any()]
        jacobian_T = np.hstack([-dynamics.A[b] for b in active] or [np.zeros((self.model.nv, 0))])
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
                **self._status_extras(context),
            )
        )

    def _status_extras(self, context) -> dict:
        """Subclasses' extra :class:`ControllerStatus` fields."""
        return {}

    def _calc_solve_time(self, context, output) -> None:
        output.SetAtIndex(0, self._ws(context).solve_time)

    def last_timing_split(self, context) -> dict[str, float]:
        """Wall times (s) of the last tick's phases: model (robot state and its
        dynamics terms), tasks (task and constraint outputs), qp_update
        (assembly and coefficient update) and solve."""
        return dict(self._ws(context).last_split)

    def last_solver_status(self, context) -> str:
        return self._ws(context).last_status

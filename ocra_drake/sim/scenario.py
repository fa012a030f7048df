"""What one simulation run is: :class:`SimScenario`, also the schema of ``diagrams/*.yaml``."""

# No "from __future__ import annotations": Drake's yaml_load_typed reads the
# field types, which must stay real types rather than strings.

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from ocra_drake.clients.push_recovery import PushRecoveryConfig
from ocra_drake.clients.stepping import SteppingConfig
from ocra_drake.constraints.friction_cone import FRICTION_CONES
from ocra_drake.controllers.controller import check_command_delay
from ocra_drake.controllers.formulations import DEFAULT_FORMULATION, FORMULATIONS
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError
from ocra_drake.registry import strategy_names
from ocra_drake.sim.disturbances import check_state_noise
from ocra_drake.taskset import TASKSETS_DIR
from ocra_drake.taskset.spec import CONTROL_RATE_RANGE_HZ, MAX_DURATION_S

#: The largest push force accepted, N (ten times an adult's weight).
MAX_PUSH_FORCE = 1e4


@dataclass
class Push:
    """A push on a body of the simulated robot (a constant force for a while).

    Attributes:
        force: (3,) force in world axes, N, applied at the body's origin.
        start: When it starts, s.
        duration: How long it lasts, s.
        body: The body; "" for the robot's floating base.
    """

    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: float = 1.0
    duration: float = 0.1
    body: str = ""


@dataclass
class SimScenario:
    """One simulation run (also the schema of ``diagrams/*.yaml``).

    Attributes:
        taskset: Task-set XML file(s); relative paths are relative to the
            scenario file (or the working directory on the command line).
        duration: Simulated time, s, in (0, 86400] (a day at most).
        control_rate_hz: Controller rate, Hz, in [10, 10000]
            (:data:`~ocra_drake.taskset.spec.CONTROL_RATE_RANGE_HZ`, the task-set
            validator's range) and at most the plant's step rate.
        solver: The QP solver (:data:`~ocra_drake.controllers.solvers.SOLVERS`);
            "" for the strategy's default ("osqp" weighted, "daqp" hierarchical).
        controller: How the tasks are combined: "wocra" (weighted), "hocra"
            (strict hierarchy by level) or "ghc" (generalized hierarchy); ""
            for the task set's ``<controller strategy="..."/>``, else "wocra".
        robot: A URDF or SDF file of the robot; "" for iCub (``models/icub``).
        fixed_base: Weld the robot's root body to the world (``robot`` only;
            iCub floats).
        initial_positions: The robot's start q (``robot`` only; [] for the
            model's default positions). iCub starts standing
            (:func:`~ocra_drake.robots.icub.icub_standing_positions`).
        plant_config: The simulated plant (Drake's ``MultibodyPlantConfig``:
            ``time_step`` s, ``contact_model``, ``discrete_contact_approximation``, ...).
        simulator_config: Drake's ``SimulatorConfig`` (e.g.
            ``target_realtime_rate``; the plant is discrete, so the integrator
            settings do not matter).
        visualization: Drake's ``VisualizationConfig``, used when the run is
            shown in Meshcat (``--meshcat``, ``--html``).
        stepping: A stepping client driving the CoM task, the feet's pose
            tasks and contacts (:class:`~ocra_drake.clients.stepping.SteppingConfig`),
            or none.
        push_recovery: Push recovery
            (:class:`~ocra_drake.clients.push_recovery.PushRecoveryConfig`): the
            stepping client then also steps where the capture point goes (with
            ``stepping`` for its feet, tasks and planned steps; without it, iCub's
            stepping names and no planned step); none: no recovery.
        settle_time: Task errors after this time are reported separately
            (``max_error_after_settle``) and held against their tolerances (the
            verdict's "task errors" rule; a task's ``<tolerance settleTime>``
            overrides it), s, in [0, 86400]; after a push the rule waits until
            :data:`~ocra_drake.sim.report.PUSH_RECOVERY_TIME` after it ends.
        torque_limit_scale: Fraction of the effort limits the controller may
            use, in (0, 1].
        friction_cone: "linear" or "exact" for every contact; "" keeps each
            contact's own setting.
        joint_limit_constraints: False leaves out the controller's default
            joint position and velocity limit constraints.
        plant_joint_limits: False removes the simulated plant's own joint
            position limits (which otherwise stop a joint physically and
            hide what the controller does).
        formulation: The QP's variables: "full", "acc-force" or "reduced".
        pushes: Pushes on the robot (:class:`Push`).
        solver_outage: [start, duration] in s of a deliberate solver outage
            (the controller's fallback runs instead of its QP), or [] for none.
            Its QP failures are not held against the run (see
            :class:`~ocra_drake.sim.report.SimReport`).
        mass_scale: Every link's mass and inertia in the simulated robot, times
            this factor, in [0.1, 10]; the controller's model keeps the
            nominal values (a model error).
        state_noise: [σ_q rad, σ_v rad/s, seed]: Gaussian noise on the joint
            positions and velocities the controller measures, drawn once per
            control tick, the same for the same seed
            (:class:`~ocra_drake.sim.disturbances.StateNoise`); [] for none.
        actuator_delay_ticks: The torques reach the plant this many control
            periods later than they would (0, 1 or 2), through Drake's
            ``DiscreteTimeDelay``; unknown to the controller unless
            ``command_delay_periods`` says it (a ``DiscreteTimeDelay`` of N ticks
            makes the loop's command delay N + 1 periods: measured, see
            ``WholeBodyController(command_delay_periods=...)``).
        command_delay_periods: The controller's model of the loop's command
            delay, control periods (0, the default, is right for this discrete
            plant without ``actuator_delay_ticks``): its joint limits predict the
            state the commands in flight lead to.
        joint_friction: Coulomb friction, N·m in [0, 100], on every joint of the
            simulated robot, unknown to the controller; smooth,
            −F tanh(v / 0.01 rad/s) (:class:`~ocra_drake.sim.disturbances.JointFriction`).
        velocity_filter_hz: Cut-off, Hz, of a first-order low-pass filter on
            the measured velocities before the controller
            (:class:`~ocra_drake.filters.VelocityFilter`); 0 for none.
        position_filter_hz: Cut-off, Hz, of the same filter on the measured
            joint angles (floating base excluded); 0 for none. Needs
            ``velocity_filter_hz`` > 0.
        solver_time_limit: 0 (the default): no wall-clock budget, the solvers
            stop on their iteration limits only, so the run's result does not
            depend on the machine's load; > 0: every solve gets this
            wall-clock budget, s, as a real-time controller would (a solve out
            of time fails, the fallback takes over and ``timeouts`` counts
            it; the result then depends on the machine).
    """

    taskset: list[str] = field(default_factory=lambda: [str(TASKSETS_DIR / "standing.xml")])
    duration: float = 5.0
    control_rate_hz: float = 1000.0
    solver: str = ""
    controller: str = ""
    robot: str = ""
    fixed_base: bool = False
    initial_positions: list[float] = field(default_factory=list)
    plant_config: MultibodyPlantConfig = field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=1e-3, contact_model="point", discrete_contact_approximation="lagged"
        )
    )
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    visualization: VisualizationConfig = field(default_factory=VisualizationConfig)
    stepping: Optional[SteppingConfig] = None  # noqa: UP045 (Drake's YAML reads Optional)
    push_recovery: Optional[PushRecoveryConfig] = None  # noqa: UP045
    settle_time: float = 3.0
    torque_limit_scale: float = 1.0
    friction_cone: str = ""
    joint_limit_constraints: bool = True
    plant_joint_limits: bool = True
    formulation: str = DEFAULT_FORMULATION
    pushes: list[Push] = field(default_factory=list)
    solver_outage: list[float] = field(default_factory=list)
    mass_scale: float = 1.0
    state_noise: list[float] = field(default_factory=list)
    actuator_delay_ticks: int = 0
    command_delay_periods: int = 0
    joint_friction: float = 0.0
    velocity_filter_hz: float = 0.0
    position_filter_hz: float = 0.0
    solver_time_limit: float = 0.0

    def validate(self) -> None:
        """Raises InvalidInputError naming a bad field."""
        if not (np.isfinite(self.duration) and 0 < self.duration <= MAX_DURATION_S):
            raise InvalidInputError(
                f"duration={self.duration!r}: expected a simulated time in (0, "
                f"{MAX_DURATION_S:g}] s (at most a day)"
            )
        low, high = CONTROL_RATE_RANGE_HZ
        if not (np.isfinite(self.control_rate_hz) and low <= self.control_rate_hz <= high):
            raise InvalidInputError(
                f"control_rate_hz={self.control_rate_hz!r}: expected a control rate in "
                f"[{low:g}, {high:g}] Hz (the task-set validator's range), and at most the "
                "simulation's step rate"
            )
        if self.solver not in ("", *SOLVERS):
            raise InvalidInputError(
                f"solver={self.solver!r}: valid choices are {SOLVERS} (or '' for the default)"
            )
        if self.controller not in ("", *strategy_names()):
            raise InvalidInputError(
                f"controller={self.controller!r}: valid choices are {strategy_names()} (or '' for "
                "the task set's choice)"
            )
        time_step = self.plant_config.time_step
        if not (np.isfinite(time_step) and time_step > 0):
            raise InvalidInputError(
                f"plant_config.time_step={time_step!r}: expected a positive number of s "
                "(a discrete plant)"
            )
        if self.fixed_base and not self.robot:
            raise InvalidInputError("fixed_base: only for a robot file (robot: ...); iCub floats")
        if self.initial_positions and not self.robot:
            raise InvalidInputError(
                "initial_positions: only for a robot file (robot: ...); iCub starts standing"
            )
        if self.stepping is not None:
            self.stepping.validate()
        if self.push_recovery is not None:
            self.push_recovery.validate()
        if not self.taskset:
            raise InvalidInputError("taskset: at least one task-set file is required")
        if self.control_rate_hz * time_step > 1.0 + 1e-9:
            raise InvalidInputError(
                f"control_rate_hz={self.control_rate_hz!r}: faster than the simulation step "
                f"({1.0 / time_step:g} Hz for plant_config.time_step={time_step!r}); the "
                f"controller would solve the same state several times"
            )
        if not (np.isfinite(self.settle_time) and 0 <= self.settle_time <= MAX_DURATION_S):
            raise InvalidInputError(
                f"settle_time={self.settle_time!r}: expected a time in [0, {MAX_DURATION_S:g}] s"
            )
        if not (np.isfinite(self.torque_limit_scale) and 0 < self.torque_limit_scale <= 1):
            raise InvalidInputError(
                f"torque_limit_scale={self.torque_limit_scale!r}: expected a fraction in (0, 1]"
            )
        if self.formulation not in FORMULATIONS:
            raise InvalidInputError(
                f"formulation={self.formulation!r}: valid choices are {FORMULATIONS}"
            )
        for i, push in enumerate(self.pushes):
            if (
                len(push.force) != 3
                or not np.all(np.abs(push.force) <= MAX_PUSH_FORCE)
                or np.linalg.norm(push.force) > MAX_PUSH_FORCE
            ):
                raise InvalidInputError(
                    f"pushes[{i}].force={push.force!r}: expected 3 numbers, N, of norm at most "
                    f"{MAX_PUSH_FORCE:g} N"
                )
            if not (0 <= push.start <= MAX_DURATION_S and 0 < push.duration <= MAX_DURATION_S):
                raise InvalidInputError(
                    f"pushes[{i}]: start={push.start!r}, duration={push.duration!r}: expected "
                    f"start in [0, {MAX_DURATION_S:g}] and duration in (0, {MAX_DURATION_S:g}] s"
                )
        if self.solver_outage and (
            len(self.solver_outage) != 2
            or not (
                0 <= self.solver_outage[0] <= MAX_DURATION_S
                and 0 < self.solver_outage[1] <= MAX_DURATION_S
            )
        ):
            raise InvalidInputError(
                f"solver_outage={self.solver_outage!r}: expected [start in [0, "
                f"{MAX_DURATION_S:g}], duration in (0, {MAX_DURATION_S:g}]] s"
            )
        if not (np.isfinite(self.mass_scale) and 0.1 <= self.mass_scale <= 10.0):
            raise InvalidInputError(
                f"mass_scale={self.mass_scale!r}: expected a factor in [0.1, 10]"
            )
        if self.state_noise:
            check_state_noise(self.state_noise)
        delay = self.actuator_delay_ticks
        if isinstance(delay, bool) or not float(delay).is_integer() or not 0 <= delay <= 2:
            raise InvalidInputError(
                f"actuator_delay_ticks={delay!r}: expected 0, 1 or 2 control periods"
            )
        check_command_delay(self.command_delay_periods)
        if not (np.isfinite(self.joint_friction) and 0.0 <= self.joint_friction <= 100.0):
            raise InvalidInputError(
                f"joint_friction={self.joint_friction!r}: expected a level in [0, 100] N·m"
            )
        nyquist = 0.5 * self.control_rate_hz
        if not (np.isfinite(self.velocity_filter_hz) and 0 <= self.velocity_filter_hz < nyquist):
            raise InvalidInputError(
                f"velocity_filter_hz={self.velocity_filter_hz!r}: expected 0 (off) or a "
                f"cut-off in (0, {nyquist:g}) Hz (below half the control rate)"
            )
        if not (np.isfinite(self.position_filter_hz) and 0 <= self.position_filter_hz < nyquist):
            raise InvalidInputError(
                f"position_filter_hz={self.position_filter_hz!r}: expected 0 (off) or a "
                f"cut-off in (0, {nyquist:g}) Hz (below half the control rate)"
            )
        if self.position_filter_hz > 0 and not self.velocity_filter_hz > 0:
            raise InvalidInputError(
                f"position_filter_hz={self.position_filter_hz!r} needs velocity_filter_hz > 0 "
                "(one filter does both)"
            )
        if not (np.isfinite(self.solver_time_limit) and 0 <= self.solver_time_limit <= 60):
            raise InvalidInputError(
                f"solver_time_limit={self.solver_time_limit!r}: expected 0 (no wall-clock "
                "budget) or a budget in (0, 60] s"
            )
        if self.friction_cone not in ("", *FRICTION_CONES):
            raise InvalidInputError(
                f"friction_cone={self.friction_cone!r}: valid choices are {FRICTION_CONES} "
                "or '' (each contact's own)"
            )


def load_scenario(path: str | Path) -> SimScenario:
    """Reads a scenario YAML file into a :class:`SimScenario` (paths made absolute).

    A ``sweep:`` section (a study of many runs, read by
    ``python -m ocra_drake.sweep``: see :mod:`ocra_drake.sweep`) is not part of
    the scenario: this reads the scenario without it.

    Raises:
        FileNotFoundError: for a missing file.
        InvalidInputError: naming the file, the bad field and the valid fields.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario file not found: {path}")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise InvalidInputError(f"{path}: {e}") from None
    if isinstance(raw, dict):
        raw.pop("sweep", None)
    return scenario_from_dict(raw, base_dir=path.parent, source=str(path))


def scenario_from_dict(raw, *, base_dir: str | Path = ".", source: str = "<scenario>"):
    """A :class:`SimScenario` from the mapping a scenario file holds (paths made absolute).

    Args:
        raw: The fields, as ``yaml.safe_load`` reads them.
        base_dir: The folder relative ``taskset`` and ``robot`` paths start from.
        source: The file's name, for messages.

    Raises:
        InvalidInputError: naming the source, the bad field and the valid fields.
    """
    base_dir = Path(base_dir)
    fields = [f.name for f in dataclasses.fields(SimScenario)]
    try:
        if not isinstance(raw, dict):
            raise InvalidInputError(f"expected a mapping of fields, got {raw!r}")
        raw = dict(raw)
        # One task set may be written as a plain string (the schema's loader
        # would otherwise read it one character at a time).
        if isinstance(raw.get("taskset"), str):
            raw["taskset"] = [raw["taskset"]]
        scenario = yaml_load_typed(schema=SimScenario, data=yaml.safe_dump(raw))
    except (RuntimeError, ValueError, TypeError, KeyError, yaml.YAMLError) as e:
        raise InvalidInputError(f"{source}: {e} (fields: {fields})") from None
    scenario.taskset = [
        str((base_dir / p).resolve()) if not Path(p).is_absolute() else p for p in scenario.taskset
    ]
    if scenario.robot and not Path(scenario.robot).is_absolute():
        scenario.robot = str((base_dir / scenario.robot).resolve())
    return scenario

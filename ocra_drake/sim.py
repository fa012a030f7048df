"""Simulate iCub standing on flat ground under a task set, and report how it went.

Usage::

    python -m ocra_drake.sim tasksets/standing.xml [--duration 5] [--rate 1000]
        [--solver osqp|clarabel] [--meshcat] [--html FILE] [--json FILE] [--plot FILE]
    python -m ocra_drake.sim diagrams/standing.yaml      # a scenario file

The simulation plant is a discrete (1 ms) MultibodyPlant of iCub with ground
contact; the controller (:class:`~ocra_drake.server.WholeBodyController`)
runs on a separate control plant without geometry, at ``--rate`` Hz. At the
end it prints a summary table; ``--json`` writes the same figures
(see :class:`SimReport`). The exit status is 0 when the run completed and the
robot did not fall, 1 when it fell or the run stopped early, 2 on bad input
(the message names the file, option or field).
"""

import argparse
import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from ocra_drake.cli import check_output_path
from ocra_drake.controllers.solvers import SOLVERS
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.robots.icub import (
    ICUB_SOLE_FRAMES,
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

#: A fall: the base lower than this fraction of its start height.
FALL_HEIGHT_FRACTION = 0.7
#: The robot starts with its sole spheres exactly touching the ground, so the
#: contact forces build up during the first steps: the minimum foot normal
#: force is taken after this time, s.
CONTACT_SETTLE_TIME = 0.05


@dataclass
class SimScenario:
    """One simulation run (also the schema of ``diagrams/*.yaml``).

    Attributes:
        taskset: Task-set XML file(s); relative paths are relative to the
            scenario file (or the working directory on the command line).
        duration: Simulated time, s.
        control_rate_hz: Controller rate, Hz.
        solver: "osqp" or "clarabel".
        time_step: Simulation plant step, s.
        settle_time: Task errors after this time are reported separately
            (``max_error_after_settle``), s.
    """

    taskset: list[str] = field(default_factory=lambda: [str(TASKSETS_DIR / "standing.xml")])
    duration: float = 5.0
    control_rate_hz: float = 1000.0
    solver: str = "osqp"
    time_step: float = 1e-3
    settle_time: float = 3.0

    def validate(self) -> None:
        """Raises InvalidInputError naming a bad field."""
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise InvalidInputError(f"duration={self.duration!r}: expected a positive number of s")
        if not (np.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise InvalidInputError(f"control_rate_hz={self.control_rate_hz!r}: expected > 0")
        if self.solver not in SOLVERS:
            raise InvalidInputError(f"solver={self.solver!r}: valid choices are {SOLVERS}")
        if not (np.isfinite(self.time_step) and self.time_step > 0):
            raise InvalidInputError(
                f"time_step={self.time_step!r}: expected a positive number of s"
            )
        if not self.taskset:
            raise InvalidInputError("taskset: at least one task-set file is required")
        if self.control_rate_hz * self.time_step > 1.0 + 1e-9:
            raise InvalidInputError(
                f"control_rate_hz={self.control_rate_hz!r}: faster than the simulation step "
                f"({1.0 / self.time_step:g} Hz for time_step={self.time_step!r}); the "
                f"controller would solve the same state several times"
            )
        if not (np.isfinite(self.settle_time) and self.settle_time >= 0):
            raise InvalidInputError(f"settle_time={self.settle_time!r}: expected >= 0 s")


def load_scenario(path: str | Path) -> SimScenario:
    """Reads a scenario YAML file into a :class:`SimScenario` (paths made absolute)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario file not found: {path}")
    fields = [f.name for f in dataclasses.fields(SimScenario)]
    try:
        raw = yaml.safe_load(path.read_text()) or {}
        if not isinstance(raw, dict):
            raise InvalidInputError(f"expected a mapping of fields, got {raw!r}")
        # One task set may be written as a plain string (the schema's loader
        # would otherwise read it one character at a time).
        if isinstance(raw.get("taskset"), str):
            raw["taskset"] = [raw["taskset"]]
        scenario = yaml_load_typed(schema=SimScenario, data=yaml.safe_dump(raw))
    except (RuntimeError, ValueError, TypeError, KeyError, yaml.YAMLError) as e:
        raise InvalidInputError(f"{path}: {e} (fields: {fields})") from None
    scenario.taskset = [
        str((path.parent / p).resolve()) if not Path(p).is_absolute() else p
        for p in scenario.taskset
    ]
    return scenario


@dataclass
class TaskReport:
    """Error statistics of one task (m or rad; norms of the error vector)."""

    rms_error: float
    max_error: float
    final_error: float
    #: None when the run ended before the settle time.
    max_error_after_settle: float | None


@dataclass
class SimReport:
    """What ``python -m ocra_drake.sim`` measured (the ``--json`` content).

    Errors are in m or rad, forces in N, times in s unless the name says ms.
    ``min_normal_force_n`` is the smallest total normal force under a foot in
    contact, after :data:`CONTACT_SETTLE_TIME`; ``max_foot_slip_m`` the
    largest horizontal displacement of a sole frame from its start.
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
    base_height_start_m: float
    base_height_min_m: float
    controller_time_ms: dict
    real_time_factor: float
    wall_time_s: float
    settle_time_s: float
    tasks: dict = field(default_factory=dict)
    error: str | None = None
    #: Task-set warnings and start-up diagnostics, one message each.
    warnings: list = field(default_factory=list)
    #: The sampled time series (not part of the JSON).
    series: "SimSeries | None" = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.completed and not self.fell

    def to_json(self) -> str:
        fields = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "series"
        }
        return json.dumps(fields, indent=2, allow_nan=False, default=float)


class _Monitor:
    """Collects the run's figures after every simulator step."""

    def __init__(self, diagram, plant, controller, model_instance, settle_time):
        self.diagram, self.plant, self.controller = diagram, plant, controller
        self.settle_time = settle_time
        self.model_instance = model_instance
        self.foot_bodies = {plant.GetFrameByName(f).body().index() for f in ICUB_SOLE_FRAMES}
        self.sole_frames = [plant.GetFrameByName(f) for f in ICUB_SOLE_FRAMES]
        self.base = plant.GetBodyByName("root_link")
        self.world = plant.world_body().index()
        self.limits = controller.model.torque_max
        self.errors = {name: [] for name in controller.tasks}
        self.times: list[float] = []
        self.torque_ratios: list[float] = []
        self.base_heights: list[float] = []
        self.tick_times: list[float] = []
        self.last_tick = 0
        self.max_torque_ratio = 0.0
        self.min_normal_force = np.inf
        self.max_slip = 0.0
        self.base_start = None
        self.base_min = np.inf
        self.sole_start = None
        self.fell = False
        self.fall_reason = None
        self.qp_failures = 0

    def __call__(self, root_context):
        diagram, plant = self.diagram, self.plant
        t = root_context.get_time()
        plant_context = diagram.GetSubsystemContext(plant, root_context)
        ctrl_context = diagram.GetSubsystemContext(self.controller, root_context)
        status = self.controller.GetOutputPort("status").Eval(ctrl_context)
        if status.ticks > self.last_tick:
            self.last_tick = status.ticks
            self.tick_times.append(status.tick_time)
        self.qp_failures = status.total_failures
        tau = self.controller.GetOutputPort("torques").Eval(ctrl_context)
        torque_ratio = float(np.max(np.abs(tau) / self.limits))
        self.max_torque_ratio = max(self.max_torque_ratio, torque_ratio)

        z = self.base.EvalPoseInWorld(plant_context).translation()[2]
        p_soles = np.array(
            [f.CalcPoseInWorld(plant_context).translation() for f in self.sole_frames]
        )
        if self.base_start is None:
            self.base_start, self.sole_start = z, p_soles
        self.base_min = min(self.base_min, z)
        self.max_slip = max(
            self.max_slip, float(np.max(np.linalg.norm((p_soles - self.sole_start)[:, :2], axis=1)))
        )
        if z < FALL_HEIGHT_FRACTION * self.base_start and not self.fell:
            self.fell, self.fall_reason = True, f"base height {z:.3f} m at t={t:.3f} s"

        contacts = plant.get_contact_results_output_port().Eval(plant_context)
        normal = {}
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            robot_body, sign = (b, 1.0) if a == self.world else (a, -1.0)
            if robot_body not in self.foot_bodies and not self.fell:
                name = plant.get_body(robot_body).name()
                self.fell, self.fall_reason = True, f"{name} touched the ground at t={t:.3f} s"
            # contact_force() is the force on body B.
            normal[robot_body] = normal.get(robot_body, 0.0) + sign * info.contact_force()[2]
        for body in self.foot_bodies:
            if body in normal and t >= CONTACT_SETTLE_TIME:
                self.min_normal_force = min(self.min_normal_force, normal[body])

        self.times.append(t)
        self.torque_ratios.append(torque_ratio)
        self.base_heights.append(float(z))
        for name, task in self.controller.tasks.items():
            task_context = diagram.GetSubsystemContext(task, root_context)
            self.errors[name].append(float(np.linalg.norm(task.calc_task_error(task_context))))
        return EventStatus.Succeeded()

    def task_reports(self) -> dict:
        t = np.array(self.times)
        out = {}
        for name, values in self.errors.items():
            e = np.array(values)
            if e.size == 0:
                continue
            after = e[t >= self.settle_time]
            out[name] = TaskReport(
                rms_error=float(np.sqrt(np.mean(e**2))),
                max_error=float(e.max()),
                final_error=float(e[-1]),
                max_error_after_settle=float(after.max()) if after.size else None,
            )
        return out


#: A contact point higher than this above the ground at the start is reported.
CONTACT_HEIGHT_WARNING = 0.01


def _floating_contact_warnings(controller, plant, plant_context) -> list[str]:
    """Warns about contacts of the task set that do not touch the ground at the start.

    The controller treats every active contact as a support; one that is in
    the air (e.g. OCRA's thigh contacts of a sitting demo, on a standing
    robot) makes it push on nothing.
    """
    messages = []
    for name, contact in controller.contacts.items():
        X_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(plant_context)
        height = X_WF.multiply(contact.p_FC)[2]
        if height > CONTACT_HEIGHT_WARNING:
            spec = controller.taskset.by_name(name)
            messages.append(
                f"{spec.source}: warning: task {name!r}: this contact point is {height:.3f} m "
                f"above the ground at the start, but the controller treats it as a support"
            )
    return messages


def build_simulation(scenario: SimScenario, *, meshcat=None):
    """Builds the simulation Diagram: iCub plant + ground, and the controller.

    Returns:
        (diagram, plant, controller, model_instance).
    """
    control_plant = make_icub_control_plant()
    frames, joints = robot_names(control_plant)
    taskset = read_taskset(*scenario.taskset, frames=frames, joints=joints)
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=scenario.time_step)
    controller = builder.AddSystem(
        WholeBodyController(
            plant=control_plant,
            taskset=taskset,
            period=1.0 / scenario.control_rate_hz,
            solver=scenario.solver,
        )
    )
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("torques"), plant.get_actuation_input_port(instance))
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, sim.scene_graph, meshcat)
    diagram = builder.Build()
    return diagram, plant, controller, instance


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


def plot_series(series: SimSeries, path: str | Path, *, title: str = "") -> None:
    """Writes a PNG with the task errors, the torque ratio and the base height over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8), height_ratios=[2, 1, 1])
    for name, errors in series.task_errors.items():
        axes[0].semilogy(series.time, np.maximum(errors, 1e-9), label=name)
    axes[0].set_ylabel("task error (m or rad)")
    axes[0].legend(fontsize="small")
    axes[0].set_title(title)
    axes[1].plot(series.time, series.torque_ratio)
    axes[1].axhline(1.0, color="r", linewidth=0.8)
    axes[1].set_ylabel("max |τ|/limit")
    axes[2].plot(series.time, series.base_height)
    axes[2].set_ylabel("base height (m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def run_simulation(
    scenario: SimScenario,
    *,
    meshcat=None,
    progress: bool = True,
    realtime_rate: float = 0.0,
    warn=None,
) -> SimReport:
    """Runs one scenario and returns its report (the robot starts standing at rest).

    ``warn``, when given, is called with each warning (task-set warnings, a
    contact in the air) before the simulation starts; the report lists them
    too.

    Raises:
        TaskSetError: for a bad task set (file, line, task, valid choices).
        InvalidInputError: for a bad scenario field.
    """
    scenario.validate()
    diagram, plant, controller, instance = build_simulation(scenario, meshcat=meshcat)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = diagram.GetMutableSubsystemContext(plant, root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    # A ContactSet's expanded contacts share their warnings: report each once.
    warnings = list(dict.fromkeys(w for spec in controller.taskset for w in spec.warnings))
    warnings += _floating_contact_warnings(controller, plant, plant_context)
    for message in warnings if warn is not None else ():
        warn(message)
    monitor = _Monitor(diagram, plant, controller, instance, scenario.settle_time)
    simulator.set_monitor(monitor)
    simulator.set_target_realtime_rate(realtime_rate)
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        visualizer = next(s for s in diagram.GetSystems() if isinstance(s, MeshcatVisualizer))
        visualizer.StartRecording()
    error, completed = None, False
    start = time.perf_counter()
    bar = _progress_bar(scenario.duration, progress)
    try:
        simulator.Initialize()
        chunk = 0.05
        while root.get_time() < scenario.duration - 1e-12:
            t_next = min(scenario.duration, root.get_time() + chunk)
            simulator.AdvanceTo(t_next)
            bar.update(round(t_next * 1000) - bar.n)
            if monitor.fell:
                break
        completed = not monitor.fell
    except (RuntimeError, OcraDrakeError) as e:
        error = f"{type(e).__name__}: {e}"
    finally:
        bar.close()
    wall = time.perf_counter() - start
    if visualizer is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
    ticks_ms = np.array(monitor.tick_times) * 1e3
    simulated = root.get_time()
    return SimReport(
        taskset=list(scenario.taskset),
        duration_s=scenario.duration,
        simulated_s=simulated,
        control_rate_hz=scenario.control_rate_hz,
        solver=scenario.solver,
        completed=completed,
        fell=monitor.fell,
        fall_reason=monitor.fall_reason,
        qp_failures=monitor.qp_failures,
        max_torque_ratio=monitor.max_torque_ratio,
        min_normal_force_n=float(monitor.min_normal_force)
        if np.isfinite(monitor.min_normal_force)
        else 0.0,
        max_foot_slip_m=monitor.max_slip,
        base_height_start_m=float(monitor.base_start or 0.0),
        base_height_min_m=float(monitor.base_min),
        controller_time_ms={
            "median": float(np.median(ticks_ms)) if ticks_ms.size else 0.0,
            "p99": float(np.percentile(ticks_ms, 99)) if ticks_ms.size else 0.0,
            "max": float(ticks_ms.max()) if ticks_ms.size else 0.0,
        },
        real_time_factor=simulated / wall if wall > 0 else 0.0,
        wall_time_s=wall,
        settle_time_s=scenario.settle_time,
        tasks={k: dataclasses.asdict(v) for k, v in monitor.task_reports().items()},
        error=error,
        warnings=warnings,
        series=SimSeries(
            time=np.array(monitor.times),
            task_errors={k: np.array(v) for k, v in monitor.errors.items()},
            torque_ratio=np.array(monitor.torque_ratios),
            base_height=np.array(monitor.base_heights),
        ),
    )


def _progress_bar(duration: float, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=round(duration * 1000),
        unit="ms",
        desc="simulating",
        disable=not enabled,
        leave=False,
        dynamic_ncols=True,
        file=sys.stderr,
    )


def format_summary(report: SimReport) -> str:
    """The human-readable summary table printed at the end of a run."""
    verdict = (
        "OK"
        if report.ok
        else ("FELL: " + str(report.fall_reason) if report.fell else "FAILED: " + str(report.error))
    )
    ct = report.controller_time_ms
    ticks = max(1, round(report.simulated_s * report.control_rate_hz))
    lines = [
        f"ocra_drake.sim  {' '.join(report.taskset)}",
        f"  result            {verdict}",
        f"  simulated         {report.simulated_s:.3f} / {report.duration_s:.3f} s "
        f"(real-time factor {report.real_time_factor:.2f}, wall {report.wall_time_s:.1f} s)",
        f"  controller        {report.control_rate_hz:g} Hz, {report.solver}, "
        f"tick median {ct['median']:.3f} ms, p99 {ct['p99']:.3f} ms, max {ct['max']:.3f} ms",
        f"  QP failures       {report.qp_failures}"
        + (f" ({report.qp_failures / ticks:.0%} of {ticks} ticks)" if report.qp_failures else ""),
        f"  max |τ|/limit     {report.max_torque_ratio:.3f}",
        f"  min foot normal   {report.min_normal_force_n:.1f} N",
        f"  max foot slip     {report.max_foot_slip_m * 1e3:.3f} mm",
        f"  base height       start {report.base_height_start_m:.3f} m, "
        f"min {report.base_height_min_m:.3f} m",
        "",
        f"  {'task':<28} {'rms':>10} {'max':>10} {'final':>10} "
        f"{'max t>' + format(report.settle_time_s, 'g') + 's':>10}   (m or rad)",
    ]
    for name, r in report.tasks.items():
        lines.append(
            f"  {name:<28} {r['rms_error']:>10.5f} {r['max_error']:>10.5f} "
            f"{r['final_error']:>10.5f} {_fmt(r['max_error_after_settle']):>10}"
        )
    return "\n".join(lines)


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.5f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.sim",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "file", nargs="+", help="task-set XML file(s), or one scenario YAML file (diagrams/)"
    )
    parser.add_argument("--duration", type=float, help="simulated time, s (default 5)")
    parser.add_argument("--rate", type=float, help="control rate, Hz (default 1000)")
    parser.add_argument("--solver", choices=SOLVERS, help="QP solver (default osqp)")
    parser.add_argument("--meshcat", action="store_true", help="live view in Meshcat")
    parser.add_argument("--html", metavar="FILE", help="write a self-contained replay (HTML)")
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON")
    parser.add_argument(
        "--plot", metavar="FILE", help="write a PNG of task errors, torque ratio, base height"
    )
    parser.add_argument(
        "--realtime",
        type=float,
        default=0.0,
        metavar="RATE",
        help="target real-time rate (default 0: as fast as possible)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        scenarios = [f for f in args.file if f.endswith((".yaml", ".yml"))]
        if scenarios and len(args.file) > 1:
            raise InvalidInputError(
                f"give either one scenario file or task-set files, not both: {args.file}"
            )
        if scenarios:
            scenario = load_scenario(scenarios[0])
        else:
            scenario = SimScenario(taskset=list(args.file))
        if args.duration is not None:
            scenario.duration = args.duration
        if args.rate is not None:
            scenario.control_rate_hz = args.rate
        if args.solver is not None:
            scenario.solver = args.solver
        for f in scenario.taskset:
            if not Path(f).is_file():
                raise FileNotFoundError(f"task-set file not found: {f}")
        for option, out, suffix in (
            ("--json", args.json, None),
            ("--html", args.html, None),
            ("--plot", args.plot, ".png"),
        ):
            if out is not None:
                check_output_path(option, out, suffix=suffix)
        meshcat = None
        if args.meshcat or args.html:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
        report = run_simulation(
            scenario,
            meshcat=meshcat,
            progress=not args.no_progress,
            realtime_rate=args.realtime,
            warn=lambda message: print(message, file=sys.stderr),
        )
    except (OcraDrakeError, ValueError, OSError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_summary(report))
    try:
        if args.json:
            Path(args.json).write_text(report.to_json() + "\n")
        if args.html and meshcat is not None:
            Path(args.html).write_text(meshcat.StaticHtml())
            print(f"  replay            {args.html}")
        if args.plot and report.series is not None:
            plot_series(
                report.series, args.plot, title=" ".join(Path(f).name for f in report.taskset)
            )
            print(f"  plot              {args.plot}")
    except OSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())

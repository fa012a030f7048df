"""Builds and runs one simulation: iCub on flat ground under a task set (the library function)."""

from __future__ import annotations

import copy
import dataclasses
import sys
import time
import warnings

import numpy as np
from pydrake.multibody.meshcat import ContactVisualizer
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import DiscreteTimeDelay
from pydrake.visualization import ApplyVisualizationConfig

from ocra_drake.clients.push_recovery import add_push_recovery
from ocra_drake.clients.stepping import SteppingConfig, add_stepping
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError
from ocra_drake.filters import VelocityFilter
from ocra_drake.robots.generic import add_robot_simulation, make_control_plant
from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.sensors import ContactWrenchSensor
from ocra_drake.server import WholeBodyController
from ocra_drake.sim.disturbances import JointFriction, PushSource, QpOutage, StateNoise
from ocra_drake.sim.intent import IntentMarkers, contact_force_params
from ocra_drake.sim.monitor import CHATTER_WINDOW, RunMonitor
from ocra_drake.sim.report import (
    PUSH_RECOVERY_TIME,
    SimReport,
    SimSeries,
    falling_reason,
    judge,
    task_reports,
    task_tolerances,
)
from ocra_drake.sim.scenario import SimScenario
from ocra_drake.support import com_target_warnings
from ocra_drake.tasks.base import GainStabilityWarning
from ocra_drake.tasks.contact_wrench import ContactWrenchTask
from ocra_drake.taskset import add_taskset_trajectories, read_taskset, robot_names
from ocra_drake.taskset.__main__ import check_first_tick, check_gains, check_reach

#: A contact point higher than this above the ground at the start is reported.
CONTACT_HEIGHT_WARNING = 0.01


def build_simulation(scenario: SimScenario, *, meshcat=None):
    """Builds the simulation Diagram: the robot's plant (iCub, or ``scenario.robot``)
    on a ground, the controller, and the scenario's clients and disturbances.

    Each :class:`~ocra_drake.tasks.contact_wrench.ContactWrenchTask` gets a
    :class:`~ocra_drake.sensors.ContactWrenchSensor` of the simulated plant on
    its ``measured_<task>`` input (its frame's summed contact forces).

    Returns:
        (diagram, plant, controller, model_instance).
    """
    builder = DiagramBuilder()
    if scenario.robot:
        control_plant = make_control_plant(scenario.robot, fixed_base=scenario.fixed_base)
        sim = add_robot_simulation(
            builder,
            scenario.robot,
            fixed_base=scenario.fixed_base,
            joint_limits=scenario.plant_joint_limits,
            plant_config=scenario.plant_config,
        )
        if scenario.mass_scale != 1.0:
            raise InvalidInputError(
                f"mass_scale={scenario.mass_scale!r}: only for iCub (robot: '')"
            )
    else:
        control_plant = make_icub_control_plant()
        sim = add_icub_simulation(
            builder,
            joint_limits=scenario.plant_joint_limits,
            mass_scale=scenario.mass_scale,
            plant_config=scenario.plant_config,
        )
    frames, joints = robot_names(control_plant)
    # The robot the files name first (their frames are another robot's otherwise).
    check_robot(
        read_taskset(*scenario.taskset, check_values=False), scenario.robot, scenario.fixed_base
    )
    taskset = read_taskset(*scenario.taskset, frames=frames, joints=joints)
    period = 1.0 / scenario.control_rate_hz
    # What the task-set validator refuses, the simulation refuses: gains unstable at
    # this period, offsets and targets beyond the robot's reach.
    check_gains(taskset, period)
    check_reach(taskset, control_plant)
    controller = builder.AddSystem(
        WholeBodyController(
            plant=control_plant, taskset=taskset, period=period, **controller_options(scenario)
        )
    )
    plant, instance = sim.plant, sim.model_instance
    if scenario.pushes:
        base = [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()]
        pushes = [(p.body or base[0], p.force, p.start, p.duration) for p in scenario.pushes]
        source = builder.AddNamedSystem("pushes", PushSource(plant=plant, pushes=pushes))
        builder.Connect(source.spatial_forces_output, plant.get_applied_spatial_force_input_port())
    if scenario.solver_outage:
        start, duration = scenario.solver_outage
        outage = builder.AddNamedSystem("solver_outage", QpOutage(start=start, duration=duration))
        builder.Connect(outage.qp_enabled_output, controller.GetInputPort("qp_enabled"))
    _connect_sensing_and_actuation(builder, scenario, plant, instance, controller, period)
    # The task set's <trajectory> elements (after the state input is wired: they read it).
    add_taskset_trajectories(builder, controller)
    # Each contact-wrench task measures its frame's contact wrench on the simulated plant.
    for name, task in controller.tasks.items():
        if isinstance(task, ContactWrenchTask):
            sensor = builder.AddNamedSystem(
                f"wrench_sensor_{name}",
                ContactWrenchSensor(
                    plant=plant,
                    frame=task.config.frame,
                    moment=task.config.moment,
                    model_instance=instance,
                ),
            )
            sensor.connect(builder, plant)
            builder.Connect(sensor.wrench_output, controller.GetInputPort(f"measured_{name}"))
    if scenario.push_recovery is not None:
        add_push_recovery(
            builder,
            controller=controller,
            plant=plant,
            model_instance=instance,
            control_plant=control_plant,
            config=scenario.stepping or SteppingConfig(steps=0),
            recovery=scenario.push_recovery,
            period=period,
        )
    elif scenario.stepping is not None:
        add_stepping(
            builder,
            controller=controller,
            plant=plant,
            model_instance=instance,
            control_plant=control_plant,
            config=scenario.stepping,
            period=period,
        )
    if meshcat is not None:
        # Drake's contact arrows, scaled to fit the robot (its default draws a standing
        # iCub's forces metres long): ours, at CONTACT_FORCE_N_PER_CM.
        config = copy.copy(scenario.visualization)
        config.publish_contacts = False
        ApplyVisualizationConfig(config, builder, meshcat=meshcat)
        if scenario.visualization.publish_contacts:
            ContactVisualizer.AddToBuilder(builder, plant, meshcat, contact_force_params())
    diagram = builder.Build()
    return diagram, plant, controller, instance


def check_robot(taskset, robot: str, fixed_base: bool) -> None:
    """Refuses a task set that names another robot (``<robot model=...>``) than the
    scenario's (the validator checks the file against the robot it names). The base may
    differ (a floating arm is a scenario of its own; the simulation warns about it).

    Args:
        taskset: The task set read.
        robot: The scenario's robot model file ("" for iCub).
        fixed_base: The scenario's ``fixed_base``.

    Raises:
        InvalidInputError: naming both robots.
    """
    from pathlib import Path

    if taskset.robot is None:
        return
    model, fixed = taskset.robot
    if not robot or Path(model).name != Path(robot).name:
        scenario_robot = f"{robot!r} (fixed_base: {fixed_base})" if robot else "iCub"
        raise InvalidInputError(
            f"the task set {', '.join(taskset.files)} names the robot {model!r} (fixed base: "
            f"{fixed}), the scenario {scenario_robot}: give that model as the scenario's "
            f"robot (--robot MODEL{' --fixed-base' if fixed else ''})"
        )


def controller_options(scenario: SimScenario) -> dict:
    """The :class:`~ocra_drake.server.WholeBodyController` arguments a scenario sets
    (besides the plant, the task set and the period)."""
    return dict(
        solver=scenario.solver or None,
        strategy=scenario.controller or None,
        solver_time_limit=scenario.solver_time_limit or None,
        command_delay_periods=int(scenario.command_delay_periods),
        torque_limit_scale=scenario.torque_limit_scale,
        friction_cone=scenario.friction_cone or None,
        joint_limits=scenario.joint_limit_constraints,
        formulation=scenario.formulation,
    )


def _connect_sensing_and_actuation(builder, scenario, plant, instance, controller, period):
    """plant state → [noise] → [velocity filter] → controller → [delay] → plant, and
    the joint friction on the plant."""
    state = plant.get_state_output_port(instance)
    if scenario.state_noise:
        sigma_q, sigma_v, seed = scenario.state_noise
        noise = builder.AddNamedSystem(
            "state_noise",
            StateNoise(
                plant=plant,
                model_instance=instance,
                sigma_q=sigma_q,
                sigma_v=sigma_v,
                seed=int(seed),
                period=period,
            ),
        )
        builder.Connect(state, noise.state_input)
        state = noise.noisy_state_output
    if scenario.velocity_filter_hz > 0:
        velocity_filter = builder.AddNamedSystem(
            "velocity_filter",
            VelocityFilter(
                num_positions=plant.num_positions(instance),
                num_velocities=plant.num_velocities(instance),
                cutoff_hz=scenario.velocity_filter_hz,
                period=period,
                position_cutoff_hz=scenario.position_filter_hz,
                position_indices=_joint_positions(plant, instance),
            ),
        )
        builder.Connect(state, velocity_filter.state_input)
        state = velocity_filter.filtered_state_output
    builder.Connect(state, controller.GetInputPort("estimated_state"))
    torques = controller.GetOutputPort("actuation")
    if scenario.actuator_delay_ticks:
        delay = builder.AddNamedSystem(
            "actuator_delay",
            DiscreteTimeDelay(
                update_sec=period,
                delay_time_steps=int(scenario.actuator_delay_ticks),
                vector_size=plant.num_actuated_dofs(instance),
            ),
        )
        builder.Connect(torques, delay.get_input_port())
        torques = delay.get_output_port()
    builder.Connect(torques, plant.get_actuation_input_port(instance))
    if scenario.joint_friction > 0:
        friction = builder.AddNamedSystem(
            "joint_friction", JointFriction(plant=plant, friction=scenario.joint_friction)
        )
        builder.Connect(plant.get_state_output_port(), friction.state_input)
        builder.Connect(
            friction.generalized_force_output, plant.get_applied_generalized_force_input_port()
        )


def _joint_positions(plant, instance) -> list[int]:
    """Indices, in the instance's q, of its one-degree-of-freedom joints' angles."""
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    start = min((j.position_start() for j in joints), default=0)
    return [j.position_start() - start for j in joints if j.num_positions() == 1]


def floating_contact_warnings(controller, plant, plant_context) -> list[str]:
    """Warns about contacts of the task set that do not touch the ground at the start.

    The controller treats every active contact as a support; one that is in
    the air (e.g. OCRA's thigh contacts of a sitting demo, on a standing
    robot) makes it push on nothing.
    """
    messages = []
    for name, contact in controller.contacts.items():
        X_WF = plant.GetFrameByName(contact.frame_name).CalcPoseInWorld(plant_context)
        height = float(np.min(X_WF.multiply(contact.term.support_points().T)[2]))
        if height > CONTACT_HEIGHT_WARNING:
            spec = controller.taskset.by_name(name)
            messages.append(
                f"{spec.source}: warning: task {name!r}: this contact point is {height:.3f} m "
                f"above the ground at the start, but the controller treats it as a support"
            )
    return messages


def run_simulation(
    scenario: SimScenario,
    *,
    meshcat=None,
    progress: bool = True,
    realtime_rate: float = 0.0,
    warn=None,
) -> SimReport:
    """Runs one scenario and returns its report (the robot starts standing at rest).

    ``warn``, when given, is called with each warning (task-set warnings,
    gains near or past the stability edge at the control period, a contact
    in the air) before the simulation starts, and with each message of
    the verdict (broken rules, warnings; see :class:`SimReport`) after it; the
    report lists them all in ``warnings``.

    Raises:
        TaskSetError: for a bad task set (file, line, task, valid choices).
        InvalidInputError: for a bad scenario field.
    """
    scenario.validate()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GainStabilityWarning)
        diagram, plant, controller, instance = build_simulation(scenario, meshcat=meshcat)
    gain_warnings = []
    for w in caught:
        if issubclass(w.category, GainStabilityWarning):
            gain_warnings.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = diagram.GetMutableSubsystemContext(plant, root)
    if not scenario.robot:
        plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    elif scenario.initial_positions:
        q0 = np.asarray(scenario.initial_positions, dtype=float)
        if q0.shape != (plant.num_positions(instance),):
            raise InvalidInputError(
                f"initial_positions: {q0.size} values for the robot's "
                f"{plant.num_positions(instance)} positions"
            )
        plant.SetPositions(plant_context, instance, q0)
    # The first QP must solve at the start state, as the task-set validator asks.
    x0 = plant.GetPositionsAndVelocities(plant_context, instance)
    check_first_tick(
        controller.taskset,
        controller.model.plant,
        controller.controller.period,
        state=x0,
        controller=controller,
        **controller_options(scenario),
    )
    # A ContactSet's expanded contacts share their warnings: report each once.
    messages = list(dict.fromkeys(w for spec in controller.taskset for w in spec.warnings))
    messages += gain_warnings
    messages += floating_contact_warnings(controller, plant, plant_context)
    messages += com_target_warnings(controller, plant, plant_context, [instance])
    if controller.model.is_floating and not controller.contacts:
        messages.append(
            f"warning: {', '.join(controller.taskset.files) or 'the task set'}: the robot has a "
            "floating base but the task set declares no contact: nothing holds it up (for a "
            "fixed-base task set, weld the robot: --fixed-base)"
        )
    for message in messages if warn is not None else ():
        warn(message)
    tolerances = task_tolerances(controller.taskset)
    recovered = recovery_time(scenario)
    settle = {
        name: max(scenario.settle_time if own is None else own, recovered)
        for name, (_, own, _) in tolerances.items()
    }
    monitor = RunMonitor(
        diagram,
        plant,
        controller,
        instance,
        scenario.settle_time,
        outage=scenario.solver_outage or None,
        end_time=scenario.duration,
        tolerances={name: (tol, settle[name]) for name, (tol, _, _) in tolerances.items()},
    )
    simulator.set_monitor(monitor)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    if realtime_rate:
        simulator.set_target_realtime_rate(realtime_rate)
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        visualizer = next(s for s in diagram.GetSystems() if isinstance(s, MeshcatVisualizer))
        visualizer.StartRecording()
        markers = IntentMarkers(
            meshcat=meshcat, diagram=diagram, plant=plant, instance=instance, controller=controller
        )
    error, completed = None, False
    start = time.perf_counter()
    bar = _progress_bar(scenario.duration, progress)
    try:
        simulator.Initialize()
        if visualizer is not None:
            markers.frame_camera(root)
            markers.draw_support(root)
            markers.update(root)
        chunk = 0.05
        while root.get_time() < scenario.duration - 1e-12:
            t_next = min(scenario.duration, root.get_time() + chunk)
            simulator.AdvanceTo(t_next)
            if visualizer is not None:
                markers.update(root)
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
    report = _report(scenario, monitor, root.get_time(), wall, error, completed, messages)
    report.strict_contact = bool(getattr(controller.taskset, "strict_contact", False))
    _judge(report, {name: unit for name, (_, _, unit) in tolerances.items()})
    for message in report.warnings[len(messages) :] if warn is not None else ():
        warn(f"warning: {message}")
    return report


def _report(scenario, monitor: RunMonitor, simulated, wall, error, completed, warnings):
    cop = monitor.min_cop_margin
    ticks = monitor.tick_times
    chatter = monitor.chatter_windows
    series = monitor.series
    report = SimReport(
        taskset=list(scenario.taskset),
        duration_s=scenario.duration,
        simulated_s=simulated,
        control_rate_hz=scenario.control_rate_hz,
        solver=monitor.controller.controller.solver,
        controller=monitor.controller.strategy,
        completed=completed,
        fell=monitor.fell,
        fall_reason=monitor.fall_reason,
        qp_failures=monitor.qp_failures,
        max_torque_ratio=monitor.max_torque_ratio,
        min_normal_force_n=float(monitor.min_normal_force)
        if np.isfinite(monitor.min_normal_force)
        else 0.0,
        max_foot_slip_m=monitor.max_slip,
        max_joint_limit_violation_rad=float(monitor.max_joint_limit_violation),
        max_joint_velocity_ratio=float(monitor.max_velocity_ratio),
        min_cop_margin_m=float(cop) if np.isfinite(cop) else None,
        worst_joints={
            "position": monitor.worst_limit_joint,
            "velocity": monitor.worst_velocity_joint,
        },
        floating_base=not (scenario.robot and scenario.fixed_base),
        base_height_start_m=float(monitor.base_start or 0.0),
        base_height_min_m=float(monitor.base_min) if np.isfinite(monitor.base_min) else 0.0,
        controller_time_ms={
            "median": ticks.percentile(50) * 1e3,
            "p99": ticks.percentile(99) * 1e3,
            "max": ticks.max * 1e3,
        },
        real_time_factor=simulated / wall if wall > 0 else 0.0,
        wall_time_s=wall,
        settle_time_s=scenario.settle_time,
        tasks={k: dataclasses.asdict(v) for k, v in task_reports(monitor.error_stats).items()},
        error=error,
        warnings=list(warnings),
        ticks=monitor.ticks,
        qp_failures_unplanned=monitor.qp_failures - monitor.planned_failures,
        timeouts=monitor.timeouts,
        outage_ticks=monitor.outage_ticks,
        fallback_ticks=monitor.fallback_ticks,
        nan_ticks=monitor.nan_ticks,
        tick_p999_ms=ticks.percentile(99.9) * 1e3,
        max_solve_ms=monitor.max_solve_time * 1e3,
        lost_support=[dict(loss) for loss in monitor.lost_support],
        ground_touches=[{"body": body, "time_s": t} for body, t in monitor.ground_touches.items()],
        torque_change_rms_nm=monitor.torque_change_rms,
        chatter={
            "window_s": CHATTER_WINDOW,
            "windows": chatter.count,
            "median_rms_nm": chatter.percentile(50) if chatter.count else None,
            "max_rms_nm": chatter.max if chatter.count else None,
        },
        falling=monitor.falling(),
        max_base_tilt_deg=float(np.degrees(monitor.max_tilt)),
        events_left_out=monitor.events_left_out,
        com_offset_xy_max_m=monitor.com_offset_xy_max,
        com_offset_xy_final_m=monitor.com_offset_xy_final,
        com_sag_m=monitor.com_sag,
        solver_results=dict(monitor.solver_results),
        limit_relaxations=monitor.limit_relaxations,
        contact_events=list(monitor.contact_events),
        feet=monitor.feet(),
        series=SimSeries(
            time=series.time,
            task_errors={name: series.channel(f"error:{name}") for name in monitor.error_stats},
            torque_ratio=series.channel("torque_ratio"),
            base_height=series.channel("base_height"),
        ),
    )
    return report


def _judge(report: SimReport, units: dict) -> None:
    """Fills the per-task figures' units, then applies the verdict's rules (``judge``):
    its problems and warnings, and ``fell`` when the robot is falling at the end."""
    for name, task in report.tasks.items():
        task["unit"] = units.get(name, "")
    problems, judged = judge(report)
    report.problems = problems
    report.warnings += problems + judged
    if not report.fell:
        reason = falling_reason(report.falling)
        if reason is not None:
            report.fell, report.fall_reason = True, reason


def recovery_time(scenario: SimScenario) -> float:
    """When the tasks may be expected to have settled again after the scenario's
    transient disturbances, s: :data:`~ocra_drake.sim.report.PUSH_RECOVERY_TIME` after
    the end of the last push or solver outage (0 without either)."""
    ends = [p.start + p.duration for p in scenario.pushes]
    if scenario.solver_outage:
        ends.append(scenario.solver_outage[0] + scenario.solver_outage[1])
    return max(ends) + PUSH_RECOVERY_TIME if ends else 0.0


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

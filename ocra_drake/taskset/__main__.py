"""Checks task-set files and prints what they say, one line per task.

Usage::

    python -m ocra_drake.taskset FILE... [--robot icub|none|MODEL [--fixed-base]] [--rate HZ]

Each FILE is checked on its own, against the robot it names (``<robot>``) unless
``--robot`` is given; every error of a file is reported in one run.
What is checked (the format and every value, the PD gains against the control
period, names and reach against the robot, and the first tick's solve) is
described in ``docs/taskset_format.md`` ("Checking a file"). Exit status 0
when every file is accepted, 1 otherwise, 2 for a bad ``--rate``.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings

import numpy as np

from ocra_drake import registry
from ocra_drake.exceptions import InvalidInputError, OcraDrakeError, TaskSetError
from ocra_drake.taskset.reader import read_taskset, robot_names
from ocra_drake.taskset.spec import CONTROL_RATE_RANGE_HZ, TaskSet, TaskSpec

ROBOTS = ("icub", "none")


def check_rate(rate: float, what: str = "rate") -> None:
    """Refuses a control rate outside :data:`~ocra_drake.taskset.spec.CONTROL_RATE_RANGE_HZ`
    (the validator and ``ocra_drake.sim`` accept the same range).

    Raises:
        InvalidInputError: naming ``what`` and the range.
    """
    low, high = CONTROL_RATE_RANGE_HZ
    if not (math.isfinite(rate) and low <= rate <= high):
        raise InvalidInputError(
            f"{what}={rate!r}: expected a control rate in [{low:g}, {high:g}] Hz"
        )


def icub_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Frame and joint names of ocra_drake's iCub model (joints in actuator order)."""
    from ocra_drake.robots.icub import make_icub_control_plant

    return robot_names(make_icub_control_plant())


def _g(x: float) -> str:
    if math.isnan(x):
        return "_"
    return f"{x + 0.0:g}"


def _vec(values) -> str:
    return "(" + ",".join(_g(float(v)) for v in values) + ")"


def describe(spec: TaskSpec) -> list[str]:
    """The ``key=value`` fields that describe one entry."""
    fields = []
    params = dict(spec.params)
    if "kp" in params:
        fields.append(f"kp={_g(params.pop('kp'))}")
        if "kd" in params:
            fields.append(f"kd={_g(params.pop('kd'))}")
        elif "kd" in registry.get(spec.type).xml.params:
            fields.append(f"kd={2 * math.sqrt(spec.kp):.4g}(default 2√kp)")
    if params.get("hierarchy_level") == 0:
        params.pop("hierarchy_level")
    for key, value in params.items():
        if key == "hierarchy_level":
            key = "hierarchyLevel"
        text = _g(value) if isinstance(value, float) else str(value)
        fields.append(f"{key}={text}")
    if spec.segment is not None:
        fields.append(f"segment={spec.segment}")
    for tag, text in spec.elements.items():
        fields.append(f"{tag}={text}")
    if spec.offset is not None:
        fields.append(f"offset={_vec(spec.offset.position)}")
        if spec.offset.quaternion is not None:
            fields.append(f"quat(wxyz)={_vec(spec.offset.quaternion)}")
    if spec.desired is not None:
        sign = "+=" if spec.desired.relative else "="
        fields.append(f"desired{sign}{_vec(spec.desired.values)}")
    if spec.joints:
        parts = []
        for joint in spec.joints:
            text = joint.name if joint.name is not None else f"#{joint.index}"
            extra = []
            if joint.desired is not None:
                extra.append(f"des={_g(joint.desired)}")
            if joint.weight is not None:
                extra.append(f"w={_g(joint.weight)}")
            parts.append(text + (f"({','.join(extra)})" if extra else ""))
        fields.append(f"joints={','.join(parts)}")
    if spec.joint_weights is not None:
        fields.append(f"weights={_vec(spec.joint_weights)}")
    if spec.legacy_type is not None:
        fields.append(f"[legacy {spec.legacy_type}]")
    return fields


def format_taskset(taskset: TaskSet) -> list[str]:
    """One aligned line per task: name, type, then what the file says."""
    name_width = max(len(t.name) for t in taskset.tasks)
    type_width = max(len(t.type) for t in taskset.tasks)
    return [
        f"{t.name:<{name_width}}  {t.type:<{type_width}} {' '.join(describe(t))}".rstrip()
        for t in taskset.tasks
    ]


def check_gains(taskset: TaskSet, period: float) -> list[str]:
    """Checks every servo task's gains at the control ``period``; returns the warnings.

    Raises:
        ConfigError: for gains unstable at that period (with the file and line).
    """
    from ocra_drake.tasks.base import ServoTaskConfig, check_gain_stability

    messages = []
    for config in taskset.configs:
        if isinstance(config, ServoTaskConfig):
            messages += check_gain_stability(config, period)
    return messages


def robot_reach(plant, q=None) -> float:
    """The robot's reach, m: the largest distance between two of its frames' origins at
    the positions ``q`` (default: the rest posture of :func:`_rest_state`).

    A point of the robot (a contact, a task's offset point) lies within this distance of
    any of its frames; a target it can reach without walking within this distance of
    its base.
    """
    context = plant.CreateDefaultContext()
    if q is None:
        q = _rest_state(plant)[: plant.num_positions()]
    plant.SetPositions(context, q)
    from pydrake.multibody.tree import ModelInstanceIndex

    origins = []
    for i in range(plant.num_model_instances()):
        for index in plant.GetFrameIndices(ModelInstanceIndex(i)):
            frame = plant.get_frame(index)
            if frame.body().index() != plant.world_body().index():
                origins.append(frame.CalcPoseInWorld(context).translation())
    if len(origins) < 2:
        return 0.0
    points = np.array(origins)
    # The diameter of a point set is at most twice its largest distance to any one
    # point and at least that distance: the exact value of a small set is cheap.
    diameter = 0.0
    for p in points:
        diameter = max(diameter, float(np.max(np.linalg.norm(points - p, axis=1))))
    return diameter


def check_reach(taskset: TaskSet, plant) -> None:
    """Refuses an offset farther than the robot's reach (:func:`robot_reach`) from its
    frame, and a position target farther than it from the robot's base at rest.

    Raises:
        TaskSetError: at the offset's or the target's line, with the robot's reach.
    """
    from ocra_drake.registry import POSE, POSITION

    reach = robot_reach(plant)
    if reach <= 0.0:
        return
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, _rest_state(plant))
    floating = list(plant.GetFloatingBaseBodies())
    base = (
        plant.get_body(floating[0]).EvalPoseInWorld(context).translation()
        if floating
        else np.zeros(3)
    )
    for spec in taskset.tasks:
        where = dict(file=spec.source.file, task=spec.name)
        if spec.offset is not None:
            distance = float(np.linalg.norm(spec.offset.position))
            if distance > reach:
                line = next(
                    (spec.lines[k] for k in ("p_FP", "p_FC") if k in spec.lines),
                    spec.source.line,
                )
                raise TaskSetError(
                    f"the offset {_vec(spec.offset.position)} m is {distance:.3g} m from its "
                    f"frame {spec.segment!r}, beyond the robot's reach of {reach:.3g} m (the "
                    "largest distance between two of its frames): expected a point of the robot",
                    line=line,
                    **where,
                )
        desired = spec.desired
        form = registry.get(spec.type).xml.desired
        if desired is None or form not in (POSITION, POSE):
            continue
        target = np.nan_to_num(np.asarray(desired.values[:3], dtype=float), nan=0.0)
        distance = float(np.linalg.norm(target if desired.relative else target - base))
        if distance > reach:
            what = (
                "the relative target moves"
                if desired.relative
                else "the target is, from the robot's base at rest,"
            )
            raise TaskSetError(
                f"<desired> {_vec(desired.values[:3])}: {what} {distance:.3g} m, beyond the "
                f"robot's reach of {reach:.3g} m",
                line=spec.lines.get("desired", spec.source.line),
                **where,
            )


def tick_once(controller, state: np.ndarray):
    """The controller's first tick at ``state`` ([q; ν]) in a fresh Context of its own
    (:meth:`~ocra_drake.server.WholeBodyController.tick`); returns its ``status`` (a
    ``ControllerStatus``) and torques."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("estimated_state").FixValue(context, state)
    result = controller.tick(context)
    return result.status, result.actuation


def _solved(status) -> bool:
    from ocra_drake.controllers.fallback import ControlMode

    return bool(status.success) and status.mode == ControlMode.QP


def infeasibility_culprit(taskset: TaskSet, plant, period: float, state, options) -> str:
    """What makes the first QP of ``taskset`` fail, found by building the controller
    again with every contact's friction-cone margin at 0, then without one constraint
    at a time (see :func:`check_first_tick`).

    Rebuilding is the test that needs no access to the controller's internals: a
    change that makes the first tick solve names a cause. The margins are lowered all
    at once because they act together (each asks its contact for a normal force, and
    only their sum is bounded by what the robot's weight and torques can give). Every
    change that makes it solve is reported.

    Returns:
        A sentence naming the culprits and where they are set, or saying none was found.
    """
    import dataclasses

    from ocra_drake.server import WholeBodyController

    def solves(configs) -> bool:
        variant = dataclasses.replace(taskset, configs=tuple(configs))
        controller = WholeBodyController(plant=plant, taskset=variant, period=period, **options)
        return _solved(tick_once(controller, state)[0])

    configs = list(taskset.configs)
    found = []
    margins = [
        (spec, config)
        for spec, config in zip(taskset.tasks, configs, strict=True)
        if registry.type_of_config(config).kind is registry.Kind.CONTACT
        and float(np.max(getattr(config, "margin", 0.0))) > 0.0
    ]
    if margins:
        chosen = {id(c) for _, c in margins}
        lowered = [dataclasses.replace(c, margin=0.0) if id(c) in chosen else c for c in configs]
        if solves(lowered):
            total = sum(float(np.max(c.margin)) for _, c in margins)
            listed = ", ".join(
                f"{spec.name!r} {float(np.max(c.margin)):g} N at line "
                f"{c.lines.get('margin', spec.source.line)}"
                for spec, c in margins[:4]
            )
            more = f" and {len(margins) - 4} more" if len(margins) > 4 else ""
            found.append(
                f"with every contact's friction-cone margin at 0 (the margins, {total:g} N "
                f"in all for a robot of {robot_weight(plant):.1f} N, each ask their contact for "
                f"that much normal force, inside its cone: {listed}{more}; valid range "
                "[0, 1000] N each)"
            )
    configured = {registry.type_of_config(c).name: i for i, c in enumerate(configs)}
    for info in registry.types():
        if info.kind is not registry.Kind.CONSTRAINT or info.required:
            continue
        index = configured.get(info.name)
        if index is None and not info.default:
            continue
        if index is not None and not configs[index].enabled:
            continue
        if index is None:
            variant = [*configs, info.config(name=info.name, enabled=False)]
            where = "a default constraint"
        else:
            variant = list(configs)
            variant[index] = dataclasses.replace(configs[index], enabled=False)
            source = configs[index].source
            where = f"at {source}" if source is not None else "configured in Python"
        if solves(variant):
            found.append(
                f'without the {info.name} constraint ({where}; <constraint type="{info.name}">'
                '<params enabled="false"/></constraint> disables it)'
            )
    if not found:
        return (
            "no single change explains it (it fails with the contacts' margins at 0 and "
            "without each constraint in turn)"
        )
    return "it solves " + "; it also solves ".join(found)


def robot_weight(plant) -> float:
    """The robot's weight, N: the total mass of the plant's bodies times 9.81 m/s²."""
    from pydrake.multibody.tree import BodyIndex

    world = plant.world_body().index()
    bodies = (plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()))
    return 9.81 * float(sum(b.default_mass() for b in bodies if b.index() != world))


def check_first_tick(
    taskset: TaskSet, plant, period: float, *, state=None, controller=None, **options
) -> list[str]:
    """Builds the controller of ``taskset`` (or takes ``controller``, built from it) and
    solves its first tick at ``state`` (default: at rest, :func:`_rest_state`).

    Refuses a task set whose first QP does not solve with every constraint (an
    infeasible QP, one the weighted controller could only solve without the joint
    limits, or any other solver failure), naming the constraint that makes it so
    (:func:`infeasibility_culprit`).

    Args:
        taskset: The task set.
        plant: The control plant.
        period: Control period, s.
        state: [q; ν]; None for the robot at rest.
        controller: The controller built from ``taskset`` (not rebuilt).
        options: The other ``WholeBodyController`` arguments (solver, strategy, ...).

    Returns:
        Warnings (none so far; for the caller to extend).

    Raises:
        TaskSetError: located at the file(s).
    """
    from ocra_drake.server import WholeBodyController
    from ocra_drake.tasks.base import GainStabilityWarning

    files = ", ".join(taskset.files) or None
    state = _rest_state(plant) if state is None else np.asarray(state, dtype=float)
    try:
        if controller is None:
            with warnings.catch_warnings():
                # The gains were checked (and reported) already.
                warnings.simplefilter("ignore", GainStabilityWarning)
                controller = WholeBodyController(
                    plant=plant, taskset=taskset, period=period, **options
                )
        status, torques = tick_once(controller, state)
    except TaskSetError:
        raise
    except (OcraDrakeError, ValueError, RuntimeError) as e:
        raise TaskSetError(f"the controller cannot be built: {e}", file=files) from None
    if not np.all(np.isfinite(torques)):
        raise TaskSetError(
            f"the controller's first tick at rest sent non-finite torques {torques!r}", file=files
        )
    if not _solved(status):
        how = (
            "is infeasible with the joint position and velocity limits (the controller could "
            "solve it only without them)"
            if status.success
            else f"failed ({status.solver_result})"
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GainStabilityWarning)
            culprit = infeasibility_culprit(taskset, plant, period, state, options)
        raise TaskSetError(
            f"the controller's first QP, at the start state, {how}: {culprit}", file=files
        )
    return []


def check_controller(taskset: TaskSet, plant, period: float, **options) -> list[str]:
    """Checks the task set against the robot and solves its first tick at rest.

    The offsets and position targets must lie within the robot's reach
    (:func:`check_reach`); the controller is built and its first QP solved
    (:func:`check_first_tick`, refusing an infeasible one with its culprit).

    Returns the warnings about the support at rest (a CoM target outside the
    support polygon: :func:`ocra_drake.support.com_target_warnings`).

    The state is the plant's default positions, or iCub's standing posture
    for an iCub plant, with zero velocities.

    Raises:
        TaskSetError: for anything building or ticking the controller refuses,
            located at the task's file and line when it is known, else at the
            file(s).
    """
    from ocra_drake.server import WholeBodyController
    from ocra_drake.support import com_target_warnings
    from ocra_drake.tasks.base import GainStabilityWarning

    files = ", ".join(taskset.files) or None
    check_reach(taskset, plant)
    try:
        with warnings.catch_warnings():
            # The gains were checked (and reported) already.
            warnings.simplefilter("ignore", GainStabilityWarning)
            controller = WholeBodyController(plant=plant, taskset=taskset, period=period, **options)
    except TaskSetError:
        raise
    except (OcraDrakeError, ValueError, RuntimeError) as e:
        raise TaskSetError(f"the controller cannot be built: {e}", file=files) from None
    messages = check_first_tick(taskset, plant, period, controller=controller, **options)
    plant_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant_context, _rest_state(plant))
    return messages + com_target_warnings(controller, plant, plant_context)


def _rest_state(plant) -> np.ndarray:
    from ocra_drake.robots.icub import icub_standing_positions

    try:
        q = icub_standing_positions(plant)
    except (OcraDrakeError, RuntimeError, ValueError):
        q = plant.GetPositions(plant.CreateDefaultContext())
    return np.concatenate([q, np.zeros(plant.num_velocities())])


def robot_plant(robot: str, *, fixed_base: bool = False):
    """The control plant the validator checks against: iCub's for "icub", None for
    "none", else the model file ``robot`` (URDF, SDF; a relative path that does not
    exist is looked up in the shipped models, e.g. ``arm/arm.urdf``).

    Raises:
        InvalidInputError: for ``fixed_base`` without a model file, or a file that
            does not exist.
        ModelError: for a model that cannot be parsed.
    """
    import os

    if robot in ROBOTS:
        if fixed_base:
            raise InvalidInputError(
                f"fixed_base=True is for a robot model file (robot={robot!r}); iCub has a "
                "floating base"
            )
        if robot == "none":
            return None
        from ocra_drake.robots.icub import make_icub_control_plant

        return make_icub_control_plant()
    from ocra_drake.data import models_dir
    from ocra_drake.robots.generic import make_control_plant

    path = robot
    if not os.path.exists(path):
        shipped = models_dir() / path
        shipped_tail = models_dir() / path.removeprefix("models/")
        path = next((str(p) for p in (shipped, shipped_tail) if p.exists()), None)
        if path is None:
            raise InvalidInputError(
                f"robot={robot!r}: no such model file (nor in the shipped models); valid: "
                f"{', '.join(ROBOTS)} or a URDF/SDF file"
            )
    return make_control_plant(path, fixed_base=fixed_base)


def check_files(paths, *, robot: str = "icub", rate: float = 1000.0, plant=None):
    """Everything ``python -m ocra_drake.taskset`` checks of one task set, as a library
    function (the command calls it once per file).

    Args:
        paths: Task-set files, read together as one task set.
        robot: "icub" (names, then the controller built and ticked once), "none" (the
            files alone), or a robot model file (as "icub", on that robot).
        rate: Control rate, Hz, for the gain check.
        plant: The control plant to use for "icub" or a model file (made when None;
            pass one to check many files quickly).

    Returns:
        (taskset, warnings).

    Raises:
        TaskSetError: for a refused file (with FILE:LINE when known; every error of the
            reading as a :class:`~ocra_drake.exceptions.TaskSetErrors`).
        InvalidInputError: for a bad robot or rate.
        OSError: for a file that cannot be read.
    """
    check_rate(rate, "rate")
    frames = joints = None
    if robot != "none":
        if plant is None:
            plant = robot_plant(robot)
        frames, joints = robot_names(plant)
    taskset = read_taskset(*paths, frames=frames, joints=joints)
    messages = list(dict.fromkeys(w for spec in taskset.tasks for w in spec.warnings))
    messages += check_gains(taskset, 1.0 / rate)
    if robot != "none":
        messages += check_controller(taskset, plant, 1.0 / rate)
    return taskset, messages


def main(argv: list[str] | None = None) -> int:
    """Runs the command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.taskset",
        description="Check OCRA task-set XML files, each on its own, and print what they "
        "say, one line per task.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE", help="task-set XML file(s)")
    parser.add_argument(
        "--robot",
        default=None,
        metavar="icub|none|MODEL",
        help="robot to check the names and build the controller against: icub, none (the "
        "files alone), or a URDF/SDF model file (e.g. models/arm/arm.urdf); default: the "
        "robot each file names (<robot model=... fixedBase=.../>), else icub",
    )
    parser.add_argument(
        "--fixed-base",
        action="store_true",
        help="the --robot model's root body is welded to the world (e.g. the arm)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=1000.0,
        metavar="HZ",
        help="control rate the gains must be stable at (default: 1000)",
    )
    args = parser.parse_args(argv)
    try:
        check_rate(args.rate, "--rate")
    except InvalidInputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    plants = {}

    def plant_of(robot: str, fixed_base: bool):
        if (robot, fixed_base) not in plants:
            plants[robot, fixed_base] = robot_plant(robot, fixed_base=fixed_base)
        return plants[robot, fixed_base]

    if args.robot is not None:
        try:
            plant_of(args.robot, args.fixed_base)
        except InvalidInputError as e:
            print(f"error: --robot: {e}", file=sys.stderr)
            return 2
        except Exception as e:  # A broken model install must not look like a bad file.
            print(f"error: cannot load the robot model {args.robot!r}: {e}", file=sys.stderr)
            return 1
    elif args.fixed_base:
        print("error: --fixed-base needs --robot MODEL", file=sys.stderr)
        return 2
    status = 0
    for file in args.files:  # each file is a task set of its own
        try:
            robot, fixed_base = args.robot, args.fixed_base
            if robot is None:  # the robot the file names
                robot, fixed_base = read_taskset(file, check_values=False).robot or ("icub", False)
            try:
                plant = plant_of(robot, fixed_base)
            except (InvalidInputError, OcraDrakeError, RuntimeError) as e:
                raise TaskSetError(f"<robot model={robot!r}>: {e}", file=file) from None
            taskset, messages = check_files([file], robot=robot, rate=args.rate, plant=plant)
        except TaskSetError as e:
            print(e, file=sys.stderr)
            status = 1
            continue
        except OSError as e:
            reason = e.strerror or str(e)
            print(f"{e.filename or file}: error: cannot read the file: {reason}", file=sys.stderr)
            status = 1
            continue
        for message in messages:
            print(message, file=sys.stderr)
        if len(args.files) > 1:
            print(f"{file}:")
        for line in format_taskset(taskset):
            print(line)
    return status


if __name__ == "__main__":
    sys.exit(main())

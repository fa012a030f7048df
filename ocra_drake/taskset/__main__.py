"""Checks task-set files and prints what they say, one line per task.

Usage::

    python -m ocra_drake.taskset FILE... [--robot icub|none] [--rate HZ]

What is checked, each refusal naming ``FILE:LINE``, the task and the valid
range:

- the format and every value, as the reader does (ASCII decimal numbers
  only, finite; weights in [0, 1e6]; μ in (0, 10]; margins in [0, 1000] N;
  quaternions finite and normalizable, normalized with a warning; required
  gains present; names, axes, joints);
- the PD gains against the control period ``1/--rate`` (default 1000 Hz)
  with the one period of delay of a sampled controller
  (:func:`ocra_drake.tasks.base.check_gain_stability`): unstable gains are
  refused, gains within a factor 2 of the edge are warned about;
- with ``--robot icub`` (the default): segment and joint names against the
  iCub model, then everything building the controller checks: a
  :class:`~ocra_drake.server.WholeBodyController` is built on
  :func:`~ocra_drake.robots.icub.make_icub_control_plant` from the task set
  and ticks once at the standing posture. ``--robot none`` checks the files
  alone.

Warnings go to stderr as ``FILE:LINE: warning: ...``. Exit status 0 when
every file is accepted, 1 otherwise (the reason on stderr as ``FILE:LINE:
task 'NAME': ...``).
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
from ocra_drake.taskset.spec import TaskSet, TaskSpec

ROBOTS = ("icub", "none")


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


def check_controller(taskset: TaskSet, plant, period: float) -> list[str]:
    """Builds the controller of ``taskset`` on ``plant`` and ticks it once at rest.

    Returns the warnings about the support at rest (a CoM target outside the
    support polygon: :func:`ocra_drake.support.com_target_warnings`).

    The state is the plant's default positions, or iCub's standing posture
    for an iCub plant, with zero velocities.

    Raises:
        TaskSetError: for anything building or ticking the controller refuses,
            located at the task's file and line when it is known, else at the
            file(s).
    """
    from pydrake.systems.analysis import Simulator

    from ocra_drake.server import WholeBodyController
    from ocra_drake.support import com_target_warnings
    from ocra_drake.tasks.base import GainStabilityWarning

    files = ", ".join(taskset.files) or None
    try:
        with warnings.catch_warnings():
            # The gains were checked (and reported) already.
            warnings.simplefilter("ignore", GainStabilityWarning)
            controller = WholeBodyController(plant=plant, taskset=taskset, period=period)
        context = controller.CreateDefaultContext()
        controller.GetInputPort("state").FixValue(context, _rest_state(plant))
        simulator = Simulator(controller, context)
        simulator.AdvanceTo(0.5 * period)
        torques = controller.GetOutputPort("torques").Eval(context)
    except TaskSetError:
        raise
    except (OcraDrakeError, ValueError, RuntimeError) as e:
        raise TaskSetError(f"the controller cannot be built: {e}", file=files) from None
    if not np.all(np.isfinite(torques)):
        raise TaskSetError(
            f"the controller's first tick at rest sent non-finite torques {torques!r}", file=files
        )
    plant_context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant_context, _rest_state(plant))
    return com_target_warnings(controller, plant, plant_context)


def _rest_state(plant) -> np.ndarray:
    from ocra_drake.robots.icub import icub_standing_positions

    try:
        q = icub_standing_positions(plant)
    except (OcraDrakeError, RuntimeError, ValueError):
        q = plant.GetPositions(plant.CreateDefaultContext())
    return np.concatenate([q, np.zeros(plant.num_velocities())])


def check_files(paths, *, robot: str = "icub", rate: float = 1000.0, plant=None):
    """Everything ``python -m ocra_drake.taskset`` checks, as a library function.

    Args:
        paths: Task-set files.
        robot: "icub" (names, then the controller built and ticked once) or
            "none" (the files alone).
        rate: Control rate, Hz, for the gain check.
        plant: The iCub control plant to use (one is made when None; pass one
            to check many files quickly).

    Returns:
        (taskset, warnings).

    Raises:
        TaskSetError: for a refused file (with FILE:LINE when known).
        InvalidInputError: for a bad robot or rate.
        OSError: for a file that cannot be read.
    """
    if robot not in ROBOTS:
        raise InvalidInputError(f"robot={robot!r}: valid choices are {ROBOTS}")
    if not (math.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"rate={rate!r}: expected a control rate > 0 Hz")
    frames = joints = None
    if robot == "icub":
        if plant is None:
            from ocra_drake.robots.icub import make_icub_control_plant

            plant = make_icub_control_plant()
        frames, joints = robot_names(plant)
    taskset = read_taskset(*paths, frames=frames, joints=joints)
    messages = list(dict.fromkeys(w for spec in taskset.tasks for w in spec.warnings))
    messages += check_gains(taskset, 1.0 / rate)
    if robot == "icub":
        messages += check_controller(taskset, plant, 1.0 / rate)
    return taskset, messages


def main(argv: list[str] | None = None) -> int:
    """Runs the command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.taskset",
        description="Check OCRA task-set XML files and print what they say, one line per task.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE", help="task-set XML file(s)")
    parser.add_argument(
        "--robot",
        choices=ROBOTS,
        default="icub",
        help="robot to check the names and build the controller against (default: icub)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=1000.0,
        metavar="HZ",
        help="control rate the gains must be stable at (default: 1000)",
    )
    args = parser.parse_args(argv)
    if not (math.isfinite(args.rate) and args.rate > 0):
        print(f"error: --rate {args.rate!r}: expected a control rate > 0 Hz", file=sys.stderr)
        return 2

    plant = None
    if args.robot == "icub":
        try:
            from ocra_drake.robots.icub import make_icub_control_plant

            plant = make_icub_control_plant()
        except Exception as e:  # A broken model install must not look like a bad file.
            print(f"error: cannot load the iCub model: {e}", file=sys.stderr)
            return 1
    try:
        taskset, messages = check_files(args.files, robot=args.robot, rate=args.rate, plant=plant)
    except TaskSetError as e:
        print(e, file=sys.stderr)
        return 1
    except OSError as e:
        reason = e.strerror or str(e)
        print(f"{e.filename or args.files}: error: cannot read the file: {reason}", file=sys.stderr)
        return 1

    for message in messages:
        print(message, file=sys.stderr)
    for line in format_taskset(taskset):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())

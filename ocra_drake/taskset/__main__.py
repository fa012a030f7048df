"""Checks task-set files and prints what they say, one line per task.

Usage::

    python -m ocra_drake.taskset FILE... [--robot icub|none]

With ``--robot icub`` (the default) segment and joint names are checked
against the iCub model; ``--robot none`` checks the files alone. Warnings go
to stderr as ``FILE:LINE: warning: ...``. Exit status 0 when every file is
accepted, 1 otherwise (the reason on stderr as ``FILE:LINE: task 'NAME':
...``).
"""

from __future__ import annotations

import argparse
import math
import sys

from ocra_drake import registry
from ocra_drake.exceptions import TaskSetError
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
        help="robot whose frame and joint names to check against (default: icub)",
    )
    args = parser.parse_args(argv)

    frames = joints = None
    if args.robot == "icub":
        try:
            frames, joints = icub_names()
        except Exception as e:  # A broken model install must not look like a bad file.
            print(f"error: cannot load the iCub model: {e}", file=sys.stderr)
            return 1
    try:
        taskset = read_taskset(*args.files, frames=frames, joints=joints)
    except TaskSetError as e:
        print(e, file=sys.stderr)
        return 1
    except OSError as e:
        reason = e.strerror or str(e)
        print(f"{e.filename or args.files}: error: cannot read the file: {reason}", file=sys.stderr)
        return 1

    printed = set()
    for spec in taskset.tasks:
        for warning in spec.warnings:
            if warning not in printed:
                printed.add(warning)
                print(warning, file=sys.stderr)
    for line in format_taskset(taskset):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())

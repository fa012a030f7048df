"""Trajectories in task sets: the ``<trajectory>`` element of a ``<task>``, read into a
TrajectorySpec, built and wired by add_taskset_trajectories, and followed by iCub."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from utils import TASKSETS

from ocra_drake.connections import TaskConnection
from ocra_drake.exceptions import InvalidInputError, TaskSetError
from ocra_drake.robots.icub import (
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)
from ocra_drake.rotations import quaternion_to_matrix
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import (
    add_taskset_trajectories,
    parse_taskset_string,
    read_taskset,
    robot_names,
)
from ocra_drake.trajectories import (
    GaussianProcessTrajectory,
    LinearTrajectory,
    MinimumJerkTrajectory,
    Termination,
    TimeOptimalTrajectory,
)
from ocra_drake.trajectories.spaces import OrientationSpace, quat_exp, quat_multiply

HAND = TASKSETS / "hand_trajectory.xml"
HAND_TASK = "LeftHandTrajectory"
#: hand_trajectory.xml's waypoints, offsets from the start (m).
HAND_OFFSETS = ([0.04, 0.0, 0.03], [0.03, -0.03, 0.05], [0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def icub_names(icub_plant):
    return robot_names(icub_plant)


def line_of(text: str, needle: str) -> int:
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    assert hits, f"{needle!r} not in the text"
    return hits[0]


# ----- reading -----------------------------------------------------------------------------------
def test_the_shipped_hand_trajectory_is_read_into_a_trajectory_spec(icub_names):
    frames, joints = icub_names
    taskset = read_taskset(HAND, frames=frames, joints=joints)
    spec = taskset.by_name(HAND_TASK)
    trajectory = spec.trajectory
    assert trajectory.type == "minimumJerk" and trajectory.kind == "vector"
    assert trajectory.termination is Termination.STOP
    assert trajectory.source.file == str(HAND)
    assert trajectory.source.line == line_of(HAND.read_text(), '<trajectory type="minimumJerk"')
    assert len(trajectory.waypoints) == 3
    assert all(w.relative for w in trajectory.waypoints)
    assert trajectory.durations == (1.0, 1.0, 1.0)
    values = np.array([w.values for w in trajectory.waypoints])
    expected = np.array([[0.04, np.nan, 0.03], [0.03, -0.03, 0.05], [np.nan] * 3])
    np.testing.assert_array_equal(values, expected)
    # The configuration knows nothing of it; the other tasks have none.
    assert not hasattr(taskset.config(HAND_TASK), "trajectory")
    assert [t.name for t in taskset if t.trajectory is not None] == [HAND_TASK]
    assert spec.desired is None and not spec.warnings


KINDS_TEXT = """<taskSet>
<task name="Torso" type="Orientation"><segment>torso</segment><params kp="10"/>
  <trajectory type="TimeOptimal" termination="reverse_and_stop" maxVelocity="0.5"
              maxAcceleration="1 1 2" relative="true">
    <waypoint qw="1" qz="0.1"/>
  </trajectory>
</task>
<task name="Neck" type="PartialPosture"><params kp="10"/>
  <joints><joint name="neck_pitch"/><joint name="neck_yaw"/></joints>
  <trajectory type="gaussianProcess" duration="0.5" lengthScale="0.2" termination="cycle">
    <waypoint>0.1 0.2</waypoint>
    <!-- a comment -->
    <waypoint relative="true" duration="0.25"/>
  </trajectory>
</task>
<task name="Hand" type="Pose"><segment>r_hand</segment><params kp="10"/>
  <trajectory type="linear" maxVelocity="0.1 0.1 0.1 1 1 1" startTime="0.5"
              termination="wait_and_deactivate">
    <waypoint x="0.3" qw="0" qx="1"/>
    <waypoint>0.2 0.1 0.5 1 0 0 0</waypoint>
  </trajectory>
</task>
<task name="Com" type="CoM"><params kp="10"/>
  <trajectory type="minimumJerk" maxAcceleration="0.5" throughVelocities="true">
    <waypoint z="0.5"/><waypoint y="0.01" z="0.5"/>
  </trajectory>
</task>
</taskSet>"""


def test_each_kind_and_value_form_is_read():
    taskset = parse_taskset_string(KINDS_TEXT, file="kinds.xml")
    torso = taskset.by_name("Torso").trajectory
    assert (torso.type, torso.kind) == ("timeOptimal", "orientation")
    assert torso.termination is Termination.REVERSE_AND_STOP
    assert torso.durations is None
    assert float(torso.max_velocity) == 0.5
    np.testing.assert_array_equal(torso.max_acceleration, [1.0, 1.0, 2.0])
    q = torso.waypoints[0].values  # normalized, with a warning
    np.testing.assert_allclose(q, np.array([1.0, 0.0, 0.0, 0.1]) / np.hypot(1.0, 0.1))
    assert torso.relative == (True,)
    assert any("norm" in w for w in taskset.by_name("Torso").warnings)

    neck = taskset.by_name("Neck").trajectory
    assert (neck.type, neck.kind, neck.termination) == ("gaussianProcess", "vector", "cycle")
    assert neck.options == {"length_scale": 0.2}
    np.testing.assert_array_equal(neck.waypoints[0].values, [0.1, 0.2])
    assert neck.waypoints[1].values.size == 0  # nothing given: the start value
    assert neck.relative == (False, True)
    # One per waypoint (the trajectory's duration where a waypoint gives none), then the
    # cycle's closing segment.
    assert neck.durations == (0.5, 0.25, 0.5)

    hand = taskset.by_name("Hand").trajectory
    assert (hand.kind, hand.start_time) == ("pose", 0.5)
    assert hand.termination.deactivates
    np.testing.assert_array_equal(hand.waypoints[0].values, [0.3, np.nan, np.nan, 0, 1, 0, 0])
    np.testing.assert_array_equal(hand.waypoints[1].values, [0.2, 0.1, 0.5, 1, 0, 0, 0])
    assert hand.max_velocity.shape == (6,)

    com = taskset.by_name("Com").trajectory
    assert com.options == {"through_velocities": True}
    assert com.max_velocity is None and float(com.max_acceleration) == 0.5


def test_files_without_trajectories_read_as_before():
    text = (TASKSETS / "shift_and_reach.xml").read_text()
    assert all(t.trajectory is None for t in parse_taskset_string(text))


def test_unknown_trajectory_attributes_are_refused_and_elements_warned_about():
    text = """<task name="Com" type="CoM"><params kp="10"/>
  <trajectory type="linear" duration="1"{extra}>
    <waypoint z="0.5"{waypoint}/>
    <point z="1"/>
  </trajectory>
</task>"""
    warnings = (
        parse_taskset_string(text.format(extra="", waypoint=""), file="w.xml")
        .by_name("Com")
        .warnings
    )
    assert len(warnings) == 1 and warnings[0].startswith("w.xml:4:") and "<point>" in warnings[0]
    with pytest.raises(TaskSetError, match=r'w\.xml:2: .*path="spline"; valid: type, termination'):
        parse_taskset_string(text.format(extra=' path="spline"', waypoint=""), file="w.xml")
    with pytest.raises(TaskSetError, match=r"w\.xml:3: .*durtion=\"1\" \(did you mean 'duration'"):
        parse_taskset_string(text.format(extra="", waypoint=' durtion="1"'), file="w.xml")


def _cartesian(trajectory: str, extra: str = "") -> str:
    return (
        '<taskSet>\n<task name="Hand" type="Cartesian">\n  <segment>l_hand</segment>\n'
        f'  <params kp="10"/>{extra}\n{trajectory}\n</task>\n</taskSet>'
    )


MJ = '<trajectory type="minimumJerk">'
BAD_CASES = {
    "no type": (
        _cartesian('<trajectory><waypoint x="1" duration="1"/></trajectory>'),
        "<trajectory",
        ["without a type", "minimumJerk, linear, timeOptimal, gaussianProcess"],
    ),
    "unknown type": (
        _cartesian('<trajectory type="spline"><waypoint x="1" duration="1"/></trajectory>'),
        "<trajectory",
        ["unknown trajectory type 'spline'", "minimumJerk, linear, timeOptimal, gaussianProcess"],
    ),
    "unknown termination": (
        _cartesian(
            '<trajectory type="linear" termination="halt"><waypoint x="1" duration="1"/>'
            "</trajectory>"
        ),
        "<trajectory",
        ["termination='halt'", "stop, stop_and_deactivate, wait", "back_and_forth, cycle"],
    ),
    "no waypoint": (
        _cartesian(f"{MJ}\n</trajectory>"),
        "<trajectory",
        ["no <waypoint>", "at least one"],
    ),
    "desired and trajectory": (
        _cartesian(f'{MJ}<waypoint x="1" duration="1"/></trajectory>', '<desired x="1"/>'),
        "<trajectory",
        ["takes no <desired> (line 4)", "last <waypoint> is the goal"],
    ),
    "wrong count": (
        _cartesian(f'{MJ}\n<waypoint duration="1">1 2</waypoint></trajectory>'),
        "<waypoint",
        ["<waypoint> has 2 numbers", "expects 3 (x y z)", "attributes x y z"],
    ),
    "text and attributes": (
        _cartesian(f'{MJ}\n<waypoint x="1" duration="1">1 2 3</waypoint></trajectory>'),
        "<waypoint",
        ["both text and attributes"],
    ),
    "not a number": (
        _cartesian(f'{MJ}\n<waypoint x="1" duration="soon"/></trajectory>'),
        "<waypoint",
        ["<waypoint> duration: 'soon' is not a number"],
    ),
    "zero duration": (
        _cartesian(f'{MJ}\n<waypoint x="1" duration="0"/></trajectory>'),
        "<waypoint",
        ["<waypoint> duration='0' must be > 0"],
    ),
    "not timed": (
        _cartesian(f'{MJ}\n<waypoint x="1"/></trajectory>'),
        "<trajectory",
        ["not timed", "duration= on <trajectory>", "maxVelocity and/or maxAcceleration"],
    ),
    "durations and limits": (
        _cartesian(
            '<trajectory type="minimumJerk" maxVelocity="0.1"><waypoint x="1" duration="1"/>'
            "</trajectory>"
        ),
        "<trajectory",
        ["both durations and limits (maxVelocity)", "by one of them"],
    ),
    "some waypoints without a duration": (
        _cartesian(f'{MJ}\n<waypoint x="1" duration="1"/>\n<waypoint y="1"/></trajectory>'),
        '<waypoint y="1"',
        ["<waypoint> without a duration while others have one", 'duration="..."'],
    ),
    "cycle without a closing duration": (
        _cartesian(
            '<trajectory type="linear" termination="cycle"><waypoint x="1" duration="1"/>'
            "</trajectory>"
        ),
        "<trajectory",
        ['termination="cycle"', "closing segment", '<trajectory duration="...">'],
    ),
    "time optimal with a duration": (
        _cartesian(
            '<trajectory type="timeOptimal" maxVelocity="1" maxAcceleration="1">\n'
            '<waypoint x="1" duration="1"/></trajectory>'
        ),
        "<waypoint",
        ["a timeOptimal trajectory takes no duration", "maxVelocity and maxAcceleration"],
    ),
    "time optimal without an acceleration limit": (
        _cartesian('<trajectory type="timeOptimal" maxVelocity="1"><waypoint x="1"/></trajectory>'),
        "<trajectory",
        ["a timeOptimal trajectory needs maxAcceleration"],
    ),
    "linear with an acceleration limit": (
        _cartesian('<trajectory type="linear" maxAcceleration="1"><waypoint x="1"/></trajectory>'),
        "<trajectory",
        ["a linear trajectory takes no maxAcceleration", "use minimumJerk or timeOptimal"],
    ),
    "limits of the wrong size": (
        _cartesian('<trajectory type="linear" maxVelocity="1 2"><waypoint x="1"/></trajectory>'),
        "<trajectory",
        ["maxVelocity has 2 numbers", "one for all coordinates or 3"],
    ),
    "a negative limit": (
        _cartesian('<trajectory type="linear" maxVelocity="-1"><waypoint x="1"/></trajectory>'),
        "<trajectory",
        ["<trajectory> maxVelocity='-1' must be > 0"],
    ),
    "a bad path": (
        _cartesian(
            '<trajectory type="timeOptimal" maxVelocity="1" maxAcceleration="1" path="curve">'
            '<waypoint x="1"/></trajectory>'
        ),
        "<trajectory",
        ["path='curve'", "valid choices are linear, spline"],
    ),
    "a negative start time": (
        _cartesian(
            '<trajectory type="linear" duration="1" startTime="-1"><waypoint x="1"/></trajectory>'
        ),
        "<trajectory",
        ["startTime='-1' must be ≥ 0"],
    ),
    "text in the trajectory": (
        _cartesian(f'{MJ}\n1 2 3<waypoint x="1" duration="1"/></trajectory>'),
        "<trajectory",
        ["holds <waypoint> elements, not text ('1 2 3')"],
    ),
    "two trajectories": (
        _cartesian(
            f'{MJ}<waypoint x="1" duration="1"/></trajectory>\n'
            '<trajectory type="linear"><waypoint x="1" duration="1"/></trajectory>'
        ),
        '<trajectory type="linear"',
        ["a second <trajectory> (the first is at line 5); give it once"],
    ),
    "inactive task that the trajectory would deactivate": (
        _cartesian(
            '<trajectory type="linear" duration="1" termination="stop_and_deactivate">'
            '<waypoint x="1"/></trajectory>'
        ).replace('<params kp="10"/>', '<params kp="10" active="false"/>'),
        "<trajectory",
        ['active="false"', "stop_and_deactivate", "drives the task's active port"],
    ),
    "spline path for an orientation": (
        '<task name="Torso" type="Orientation"><segment>torso</segment><params kp="1"/>\n'
        '<trajectory type="timeOptimal" maxVelocity="1" maxAcceleration="1" path="spline">'
        '<waypoint qw="1"/></trajectory></task>',
        "<trajectory",
        ['path="spline" needs a position or joint task', 'use path="linear"'],
    ),
    "joint waypoint count": (
        '<task name="Neck" type="PartialPosture"><params kp="1"/>\n'
        '<joints><joint name="neck_pitch"/><joint name="neck_yaw"/></joints>\n'
        '<trajectory type="linear" duration="1">\n<waypoint>0.1 0.2 0.3</waypoint>'
        "</trajectory></task>",
        "<waypoint",
        ["<waypoint> has 3 numbers", "has 2 joints", "one value per joint"],
    ),
    "joint waypoint attributes": (
        '<task name="Neck" type="PartialPosture"><params kp="1"/>\n'
        '<joints><joint name="neck_pitch"/></joints>\n'
        '<trajectory type="linear" duration="1">\n<waypoint x="1"/></trajectory></task>',
        "<waypoint",
        ["gives its values as text (one per joint), not attributes (x)"],
    ),
    "joint des= and trajectory": (
        '<task name="Neck" type="PartialPosture"><params kp="1"/>\n'
        '<joints><joint name="neck_pitch" des="0.1"/></joints>\n'
        '<trajectory type="linear" duration="1">\n<waypoint>0.2</waypoint></trajectory></task>',
        "<trajectory",
        ["takes no joint des= (joint 'neck_pitch')"],
    ),
    "a contact": (
        '<task name="Foot" type="PointContact"><segment>l_sole</segment>\n'
        '<trajectory type="linear" duration="1"><waypoint x="1"/></trajectory></task>',
        "<trajectory",
        ["a PointContact contact has no reference a <trajectory> can feed", "Cartesian, CoM"],
    ),
    "a torque task": (
        '<task name="Torques" type="JointTorque">\n'
        '<trajectory type="linear" duration="1"><waypoint x="1"/></trajectory></task>',
        "<trajectory",
        ["a JointTorque task has no reference", "FullPosture, Orientation, PartialPosture, Pose"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_a_bad_trajectory_is_refused_with_file_line_and_the_valid_choices(case):
    text, needle, fragments = BAD_CASES[case]
    with pytest.raises(TaskSetError) as info:
        parse_taskset_string(text, file="bad.xml")
    error = info.value
    line = line_of(text, needle)
    assert str(error).startswith(f"bad.xml:{line}: task "), str(error)
    assert (error.file, error.line) == ("bad.xml", line)
    for fragment in fragments:
        assert fragment in error.reason, f"{fragment!r} not in {error.reason!r}"


def test_a_posture_waypoint_for_every_joint_is_checked_against_the_robot(icub_names):
    frames, joints = icub_names
    text = (
        '<task name="Posture" type="FullPosture"><params kp="1"/>\n'
        '<trajectory type="linear" maxVelocity="1 2">\n<waypoint>0.1 0.2</waypoint>'
        "</trajectory></task>"
    )
    with pytest.raises(TaskSetError) as info:
        parse_taskset_string(text, file="bad.xml", frames=frames, joints=joints)
    assert str(info.value).startswith("bad.xml:3: task 'Posture': <waypoint> has 2 numbers")
    assert "one per robot joint (32; index: name): 0: r_hip_pitch" in str(info.value)
    fixed = text.replace("<waypoint>0.1 0.2</waypoint>", "<waypoint/>")
    with pytest.raises(TaskSetError, match=r"bad.xml:2: .*maxVelocity has 2 numbers.*\(32"):
        parse_taskset_string(fixed, file="bad.xml", frames=frames, joints=joints)


# ----- the trajectories' start from an input -------------------------------------------------
def test_a_trajectory_can_start_from_its_input_with_partial_and_relative_waypoints():
    def build(**kwargs):
        builder = DiagramBuilder()
        trajectory = builder.AddSystem(
            MinimumJerkTrajectory(start_from_input=True, durations=1.0, **kwargs)
        )
        source = builder.AddSystem(ConstantVectorSource([1.0, 2.0, 3.0]))
        builder.Connect(source.get_output_port(), trajectory.start_input)
        return builder.Build(), trajectory

    diagram, trajectory = build(
        waypoints=[[0.5, np.nan, np.nan], [0.1, 0.0, np.nan]], relative=[False, True]
    )
    simulator = Simulator(diagram)
    context = trajectory.GetMyContextFromRoot(simulator.get_context())
    # Before initialization: the plan from the input as it is; then the same, latched.
    np.testing.assert_allclose(trajectory.reference_output.Eval(context)[:3], [1.0, 2.0, 3.0])
    simulator.AdvanceTo(1.0)
    context = trajectory.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_allclose(trajectory.reference_output.Eval(context)[:3], [0.5, 2.0, 3.0])
    simulator.AdvanceTo(2.5)
    context = trajectory.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_allclose(trajectory.reference_output.Eval(context)[:3], [1.1, 2.0, 3.0])
    assert trajectory.end_time(context) == 2.0
    with pytest.raises(InvalidInputError, match="read end_time"):
        _ = trajectory.duration
    with pytest.raises(InvalidInputError, match="give start_from_input=True"):
        MinimumJerkTrajectory(waypoints=[[0.0], [1.0]], durations=1.0, relative=True)
    with pytest.raises(InvalidInputError, match="one flag per waypoint"):
        build(waypoints=[[0.0, 0.0, 0.0]], relative=[True, False])
    with pytest.raises(InvalidInputError, match="expected one duration for all segments or 2"):
        MinimumJerkTrajectory(
            waypoints=[[0.0]], start_from_input=True, durations=[1.0], termination="cycle"
        )
    unconnected = MinimumJerkTrajectory(waypoints=[[0.0]], start_from_input=True, durations=1.0)
    with pytest.raises(InvalidInputError, match=r"'start' input port .* is not connected"):
        unconnected.reference_output.Eval(unconnected.CreateDefaultContext())


# ----- building ----------------------------------------------------------------------------------
def _controller_on_a_fixed_state(icub_plant, standing_q, text):
    """A Diagram of the controller, fed a constant standing state, with the trajectories."""
    taskset = parse_taskset_string(text, file="t.xml")
    builder = DiagramBuilder()
    wbc = builder.AddSystem(WholeBodyController(plant=icub_plant, taskset=taskset))
    x0 = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    with pytest.raises(InvalidInputError, match="'estimated_state' input is not connected yet"):
        add_taskset_trajectories(builder, wbc)
    source = builder.AddSystem(ConstantVectorSource(x0))
    builder.Connect(source.get_output_port(), wbc.GetInputPort("estimated_state"))
    trajectories = add_taskset_trajectories(builder, wbc)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    return simulator, wbc, trajectories


POSE_TEXT = """<taskSet>
<task name="Posture" type="FullPosture"><params kp="5" weight="0.0001"/></task>
<task name="RightHand" type="Pose"><segment>r_hand</segment><params kp="10"/>
  <trajectory type="minimumJerk" relative="true" duration="0.5"
              termination="reverse_and_deactivate">
    <waypoint x="0.02" qw="0.9998" qz="0.02"/>
    <waypoint relative="false" z="0.6"/>
  </trajectory>
</task>
<task name="Head" type="Orientation"><segment>head</segment><params kp="10"/>
  <trajectory type="gaussianProcess" maxVelocity="0.5"><waypoint qw="1"/></trajectory>
</task>
<task name="Legs" type="PartialPosture"><params kp="1"/>
  <joints><joint name="l_knee"/><joint name="r_knee"/></joints>
  <trajectory type="linear" duration="0.5" relative="true"><waypoint>0 0.1</waypoint></trajectory>
</task>
</taskSet>"""


def test_the_trajectories_start_from_the_tasks_values_and_drive_their_ports(icub_plant, standing_q):
    simulator, wbc, trajectories = _controller_on_a_fixed_state(icub_plant, standing_q, POSE_TEXT)
    assert list(trajectories) == ["RightHand", "Head", "Legs"]
    assert isinstance(trajectories["RightHand"], MinimumJerkTrajectory)
    assert isinstance(trajectories["Head"], GaussianProcessTrajectory)
    assert isinstance(trajectories["Legs"], LinearTrajectory)
    assert trajectories["Legs"].get_name() == "trajectory_Legs"
    root = simulator.get_mutable_context()
    for name, trajectory in trajectories.items():
        connection = TaskConnection(wbc, name)
        start = connection.value(root)
        context = trajectory.GetMyContextFromRoot(root)
        # At the start the reference is the task's value at rest, and the task gets it.
        reference = connection.reference(root)
        np.testing.assert_allclose(reference[: start.size], start, atol=1e-12)
        np.testing.assert_array_equal(reference, trajectory.reference_output.Eval(context))
        assert not np.any(reference[start.size :])
    # The pose's relative waypoint: 2 cm along world x and a rotation of 0.04 rad about
    # world z applied to the start orientation; the second one is absolute in z only.
    hand = trajectories["RightHand"]
    start = TaskConnection(wbc, "RightHand").value(root)
    leg = hand.plan(hand.GetMyContextFromRoot(root)).leg
    first, second = leg.bases[1], leg.bases[2]
    np.testing.assert_allclose(first[:3] - start[:3], [0.02, 0.0, 0.0], atol=1e-15)
    rotation = quat_multiply(np.array([0.9998, 0, 0, 0.02]) / np.hypot(0.9998, 0.02), start[3:])
    np.testing.assert_allclose(
        quaternion_to_matrix(first[3:]), quaternion_to_matrix(rotation), atol=1e-12
    )
    np.testing.assert_allclose(second[:3], [start[0], start[1], 0.6])
    np.testing.assert_allclose(
        quaternion_to_matrix(second[3:]), quaternion_to_matrix(start[3:]), atol=1e-12
    )
    # reverse_and_deactivate drives active_RightHand; the others leave it alone.
    assert hand.end_time(hand.GetMyContextFromRoot(root)) == pytest.approx(2.0)
    assert wbc.GetInputPort("active_RightHand").HasValue(wbc.GetMyContextFromRoot(root))
    assert not wbc.GetInputPort("active_Legs").HasValue(wbc.GetMyContextFromRoot(root))
    # Timed by its limit: a rotation from the head's start to the identity.
    head = trajectories["Head"]
    head_start = TaskConnection(wbc, "Head").value(root)
    rotation = OrientationSpace().difference(head_start, np.array([1.0, 0.0, 0.0, 0.0]))
    assert np.abs(rotation).max() > 0.1
    expected = 1.875 * np.abs(rotation).max() / 0.5
    assert head.end_time(head.GetMyContextFromRoot(root)) == pytest.approx(expected)
    legs = trajectories["Legs"].plan(trajectories["Legs"].GetMyContextFromRoot(root)).leg
    np.testing.assert_allclose(legs.bases[1] - legs.bases[0], [0.0, 0.1])


def test_a_trajectory_that_does_not_fit_the_built_task_is_refused_with_its_line(
    icub_plant, standing_q
):
    # Without the robot's joint names the reader cannot count a FullPosture's joints:
    # building the trajectory does, with the waypoint's line.
    text = (
        '<task name="Posture" type="FullPosture"><params kp="5"/>\n'
        '<trajectory type="linear" duration="1">\n<waypoint>0.1 0.2</waypoint>'
        "</trajectory></task>"
    )
    with pytest.raises(TaskSetError) as info:
        _controller_on_a_fixed_state(icub_plant, standing_q, text)
    assert str(info.value).startswith("t.xml:3: task 'Posture': <waypoint> has 2 numbers")
    assert "the task's value has 32" in str(info.value)
    # A port the trajectory would drive is already connected.
    text = (
        '<task name="Com" type="CoM"><params kp="5"/>\n'
        '<trajectory type="minimumJerk" duration="1"><waypoint z="1"/></trajectory></task>'
    )
    taskset = parse_taskset_string(text, file="t.xml")
    builder = DiagramBuilder()
    wbc = builder.AddSystem(WholeBodyController(plant=icub_plant, taskset=taskset))
    x0 = np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(x0)).get_output_port(),
        wbc.GetInputPort("estimated_state"),
    )
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(np.zeros(9))).get_output_port(),
        wbc.GetInputPort("reference_Com"),
    )
    with pytest.raises(InvalidInputError, match="'reference_Com' input is already connected"):
        add_taskset_trajectories(builder, wbc)


# ----- simulating --------------------------------------------------------------------------------
def simulate(taskset, duration: float, tasks):
    """iCub standing under ``taskset`` with its trajectories; per task and tick: time, the
    trajectory's reference, the task's reference, its value, ‖error‖ and whether it is
    active."""
    builder = DiagramBuilder()
    sim = add_icub_simulation(builder, time_step=1e-3)
    wbc = builder.AddSystem(WholeBodyController(plant=make_icub_control_plant(), taskset=taskset))
    plant, instance = sim.plant, sim.model_instance
    builder.Connect(plant.get_state_output_port(instance), wbc.GetInputPort("estimated_state"))
    builder.Connect(wbc.GetOutputPort("actuation"), plant.get_actuation_input_port(instance))
    trajectories = add_taskset_trajectories(builder, wbc)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(root), instance, icub_standing_positions(plant, instance)
    )
    connections = {name: TaskConnection(wbc, name) for name in tasks}
    log = {name: [] for name in tasks}

    def monitor(context):
        for name, connection in connections.items():
            trajectory = trajectories[name]
            log[name].append(
                (
                    context.get_time(),
                    trajectory.reference_output.Eval(trajectory.GetMyContextFromRoot(context)),
                    connection.reference(context),
                    connection.value(context),
                    float(np.linalg.norm(connection.error(context))),
                    connection.is_active(context),
                )
            )

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    base_z = plant.GetPositions(plant.GetMyContextFromRoot(root), instance)[6]
    return log, trajectories, root, base_z


@pytest.mark.slow
def test_icub_s_hand_follows_the_shipped_minimum_jerk_trajectory(icub_names):
    frames, joints = icub_names
    log, _, _, base_z = simulate(read_taskset(HAND, frames=frames, joints=joints), 3.0, [HAND_TASK])
    rows = log[HAND_TASK]
    times = np.array([r[0] for r in rows])
    trajectory_refs = np.array([r[1] for r in rows])
    task_refs = np.array([r[2] for r in rows])
    errors = np.array([r[4] for r in rows])
    # The task gets the trajectory's reference, from its own start value through the
    # waypoints (each reached at rest after 1 s).
    np.testing.assert_array_equal(task_refs, trajectory_refs)
    start = rows[0][3]
    np.testing.assert_allclose(trajectory_refs[0, :3], start, atol=1e-9)
    for k, offset in enumerate(HAND_OFFSETS):
        i = int(np.argmin(np.abs(times - (k + 1.0))))
        np.testing.assert_allclose(trajectory_refs[i, :3], start + offset, atol=1e-9)
        np.testing.assert_allclose(trajectory_refs[i, 3:], 0.0, atol=1e-9)
    peak = np.max(np.linalg.norm(trajectory_refs[:, :3] - start, axis=1))
    assert peak > 0.05  # it moves
    rms = float(np.sqrt(np.mean(errors**2)))
    print(f"hand tracking RMS {rms * 1000:.3f} mm, max {errors.max() * 1000:.3f} mm")
    assert rms < 0.01
    assert errors.max() < 0.01
    assert base_z > 0.55  # iCub still stands


OTHER_KINDS = """
  <task name="HandLinear" type="Cartesian">
    <segment>l_hand</segment>
    <offset x="0.05" y="0" z="0"/>
    <params kp="60.0" weight="1.0"/>
    <trajectory type="linear" termination="stop_and_deactivate" relative="true">
      <waypoint x="0.02" duration="0.4"/>
    </trajectory>
  </task>
  <task name="TorsoTimeOptimal" type="Orientation">
    <segment>torso</segment>
    <params kp="40.0" weight="0.05"/>
    <trajectory type="timeOptimal" maxVelocity="0.2" maxAcceleration="1.0" relative="true">
      <waypoint qw="0.9996875" qx="0" qy="0" qz="0.0249974"/>
    </trajectory>
  </task>
  <task name="NeckGaussianProcess" type="PartialPosture">
    <params kp="40.0" weight="0.01"/>
    <joints><joint name="neck_pitch"/><joint name="neck_yaw"/></joints>
    <trajectory type="gaussianProcess" relative="true">
      <waypoint duration="0.25">0.05 0.05</waypoint>
      <waypoint duration="0.25">0.1 0.0</waypoint>
    </trajectory>
  </task>
"""


@pytest.fixture(scope="module")
def other_kinds(icub_names):
    """0.7 s of iCub standing while a linear, a time-optimal and a Gaussian-process
    trajectory drive a hand, the torso's orientation and two neck joints."""
    text = (TASKSETS / "standing.xml").read_text()
    torso = (
        '  <task name="TorsoOrientationTask" type="Orientation">\n'
        "    <segment>torso</segment>\n"
        '    <params kp="10.0" weight="0.002"/>\n'
        "  </task>\n"
    )
    assert torso in text
    text = text.replace(torso, "").replace("</taskSet>", OTHER_KINDS + "</taskSet>")
    frames, joints = icub_names
    taskset = parse_taskset_string(text, file="kinds.xml", frames=frames, joints=joints)
    tasks = ["HandLinear", "TorsoTimeOptimal", "NeckGaussianProcess"]
    return simulate(taskset, 0.7, tasks)


def _rows(other_kinds, name):
    log, trajectories, root, base_z = other_kinds
    rows = log[name]
    trajectory = trajectories[name]
    end = trajectory.end_time(trajectory.GetMyContextFromRoot(root))
    return rows, trajectory, end, base_z


def _reaches_the_task(rows):
    """The task's reference is the trajectory's at every tick."""
    for row in rows:
        np.testing.assert_array_equal(row[2], row[1])


def test_a_linear_trajectory_reaches_its_task_and_deactivates_it_at_the_end(other_kinds):
    rows, trajectory, end, base_z = _rows(other_kinds, "HandLinear")
    assert isinstance(trajectory, LinearTrajectory) and end == pytest.approx(0.4)
    _reaches_the_task(rows)
    start = rows[0][3]
    goal = start + np.array([0.02, 0.0, 0.0])
    at_end = next(r for r in rows if r[0] >= end)
    np.testing.assert_allclose(at_end[1][:3], goal, atol=1e-12)
    # Midway: halfway there at the constant rate 5 cm/s.
    mid = next(r for r in rows if r[0] >= 0.2)
    np.testing.assert_allclose(mid[1][:3] - start, [0.01, 0.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(mid[1][3:6], [0.05, 0.0, 0.0])
    assert np.linalg.norm(at_end[3] - goal) < 5e-3
    # stop_and_deactivate: active until the end, off after its 0.1 s fade.
    assert all(r[5] for r in rows if r[0] < end)
    assert not rows[-1][5]
    assert base_z > 0.55


def test_a_time_optimal_trajectory_reaches_its_task_within_its_limits(other_kinds):
    rows, trajectory, end, _ = _rows(other_kinds, "TorsoTimeOptimal")
    assert isinstance(trajectory, TimeOptimalTrajectory)
    # 0.05 rad about world z at 0.2 rad/s, 1 rad/s²: 0.25 + 0.2 s (a trapezoid).
    assert end == pytest.approx(0.45, abs=1e-3)
    _reaches_the_task(rows)
    rates = np.array([r[1][4:7] for r in rows])
    accelerations = np.array([r[1][7:10] for r in rows])
    assert np.abs(rates).max() <= 0.2 * (1 + 1e-9)
    assert np.abs(rates).max() > 0.199
    assert np.abs(accelerations).max() <= 1.0 * (1 + 1e-9)
    start = rows[0][3]
    goal = quat_multiply(quat_exp([0.0, 0.0, 0.05]), start)
    final = rows[-1]
    np.testing.assert_allclose(
        quaternion_to_matrix(final[1][:4]), quaternion_to_matrix(goal), atol=1e-6
    )
    assert final[4] < 5e-3  # the torso got there (rad)


def test_a_gaussian_process_trajectory_reaches_its_task_through_its_waypoints(other_kinds):
    rows, trajectory, end, _ = _rows(other_kinds, "NeckGaussianProcess")
    assert isinstance(trajectory, GaussianProcessTrajectory) and end == pytest.approx(0.5)
    _reaches_the_task(rows)
    start = rows[0][3]
    for t, offset in ((0.25, [0.05, 0.05]), (0.5, [0.1, 0.0])):
        row = next(r for r in rows if r[0] >= t - 1e-9)
        np.testing.assert_allclose(row[1][:2] - start, offset, atol=1e-6)
    # It passes the middle waypoint without stopping, and rests at the end.
    middle = next(r for r in rows if r[0] >= 0.25 - 1e-9)
    assert np.linalg.norm(middle[1][2:4]) > 0.1
    np.testing.assert_allclose(rows[-1][1][2:], 0.0, atol=1e-9)
    assert np.linalg.norm(rows[-1][3] - start - np.array([0.1, 0.0])) < 5e-3


def test_a_task_set_with_a_trajectory_runs_from_the_sim_command(tmp_path):
    """``python -m ocra_drake.sim tasksets/hand_trajectory.xml``: the trajectory system
    is in the simulated Diagram and the hand moves along it (its first waypoint, 5 cm
    away, is reached at 1 s; without the trajectory it would hold still)."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.sim import SimScenario, build_simulation
    from ocra_drake.sim.cli import main

    path = TASKSETS / "hand_trajectory.xml"
    diagram, plant, _, instance = build_simulation(SimScenario(taskset=[str(path)]))
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_context, instance, icub_standing_positions(plant, instance))
    hand = plant.GetFrameByName("l_hand", instance)
    start = hand.CalcPoseInWorld(plant_context).translation()
    simulator.AdvanceTo(1.0)
    moved = hand.CalcPoseInWorld(plant_context).translation() - start
    # (the task's point is 5 cm off the frame's origin: the origin moves a bit less)
    assert np.linalg.norm(moved) > 0.03
    out = tmp_path / "r.json"
    assert main([str(path), "--duration", "0.3", "--no-progress", "--json", str(out)]) == 0


# ----- adding a kind -----------------------------------------------------------------------------
#: A new trajectory kind is one module like this one: its system and its registration (the
#: ``<trajectory type>`` name, its timing rule, its own attributes).
SMOOTH_STEP_MODULE = '''
"""Smooth-step trajectories: each segment eases along σ(s) = 3s² − 2s³ (rest at each waypoint)."""
from ocra_drake.registry import TrajectoryKind, TrajectoryOption, register_trajectory_kind
from ocra_drake.trajectories.base import SegmentLeg, WaypointTrajectory


class SmoothStepLeg(SegmentLeg):
    def __init__(self, space, values, durations, hold):
        super().__init__(space, values, durations)
        self.hold = hold

    def tangent(self, k, tau):
        T, d = self.durations[k], self.displacements[k]
        s = min(tau / (T * (1.0 - self.hold)), 1.0)
        u = T * (1.0 - self.hold)
        return (3 * s**2 - 2 * s**3) * d, 6 * s * (1 - s) / u * d, (6 - 12 * s) / u**2 * d


class SmoothStepTrajectory(WaypointTrajectory):
    def __init__(self, *, waypoints, options=None, hold=0.0, **shared):
        self.hold = hold
        super().__init__(waypoints=waypoints, options=options, **shared)

    def make_leg(self, values, durations):
        durations = self.segment_durations(values, durations)
        return SmoothStepLeg(self.space, values, durations, self.hold)


KIND = register_trajectory_kind(
    TrajectoryKind(
        name="smoothStep",
        system=SmoothStepTrajectory,
        limits_required=("maxVelocity",),
        durations=False,
        note="this kind is timed by its speed limit",
        options={"hold": TrajectoryOption("hold", "positive")},
    )
)
'''


@pytest.fixture()
def smooth_step(tmp_path, monkeypatch):
    """The kind above, written as a module of its own and imported (registered) for one test."""
    import importlib.util

    from ocra_drake import registry

    path = tmp_path / "smooth_step.py"
    path.write_text(SMOOTH_STEP_MODULE)
    spec = importlib.util.spec_from_file_location("smooth_step", path)
    module = importlib.util.module_from_spec(spec)
    kinds = dict(registry._TRAJECTORY_KINDS)
    spec.loader.exec_module(module)
    yield module
    registry._TRAJECTORY_KINDS.clear()
    registry._TRAJECTORY_KINDS.update(kinds)


def test_a_kind_written_as_one_module_is_read_built_and_wired_by_name(
    smooth_step, icub_plant, standing_q
):
    text = """<taskSet>
<task name="Posture" type="FullPosture"><params kp="5" weight="0.0001"/></task>
<task name="Com" type="CoM"><params kp="10"/>
  <trajectory type="SMOOTHSTEP" maxVelocity="0.01" relative="true" hold="0.5">
    <waypoint y="0.02"/>
  </trajectory>
</task>
</taskSet>"""
    spec = parse_taskset_string(text, file="t.xml").by_name("Com").trajectory
    assert (spec.type, spec.options) == ("smoothStep", {"hold": 0.5})
    simulator, wbc, trajectories = _controller_on_a_fixed_state(icub_plant, standing_q, text)
    trajectory = trajectories["Com"]
    assert type(trajectory) is smooth_step.SmoothStepTrajectory
    assert trajectory.hold == 0.5 and trajectory.options.start_from_input
    root = simulator.get_mutable_context()
    start = TaskConnection(wbc, "Com").value(root)
    # Timed by the base rule from its limit (1.875 × 2 cm / 1 cm/s), eased over its first half.
    context = trajectory.GetMyContextFromRoot(root)
    assert trajectory.end_time(context) == pytest.approx(3.75)
    root.SetTime(3.75 / 4)
    reference = TaskConnection(wbc, "Com").reference(root)
    np.testing.assert_allclose(reference[:3] - start, [0.0, 0.01, 0.0], atol=1e-12)
    # The kind's timing rule and options are the reader's.
    for attributes, message in (
        ('duration="1"', "a smoothStep trajectory takes no duration (this kind is timed"),
        ("", "a smoothStep trajectory needs maxVelocity on <trajectory>"),
        ('maxVelocity="1" hold="-1"', "<trajectory> hold='-1' must be > 0"),
    ):
        bad = text.replace('maxVelocity="0.01" relative="true" hold="0.5"', attributes)
        with pytest.raises(TaskSetError, match=re.escape(message)):
            parse_taskset_string(bad, file="t.xml")

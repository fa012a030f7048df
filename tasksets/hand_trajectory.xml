<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands on both feet and moves its left hand
     through three waypoints along a minimum-jerk trajectory, then holds
     the last one (standing.xml's tasks and contacts, plus the hand task).

     <trajectory> is an ocra_drake extension (OCRA's files stay valid: it is
     an optional child of <task>). It feeds the task's reference from the
     task's value at the start of the run through its <waypoint>s; a program
     builds it with ocra_drake.trajectories.add_taskset_trajectories(builder,
     controller). Attributes of <trajectory>:
       type         minimumJerk, linear, timeOptimal or gaussianProcess
       termination  stop (default), stop_and_deactivate, wait,
                    wait_and_deactivate, reverse, reverse_and_stop,
                    reverse_and_deactivate, back_and_forth or cycle
       relative     true: every waypoint is an offset from the task's value
                    at the start (world axes), as <desired relative="true">;
                    a <waypoint relative="..."> overrides it
       duration     s, each segment's time unless its waypoint gives one
       maxVelocity, maxAcceleration
                    limits that time the segments instead of durations (one
                    number, or one per coordinate of the task's rate);
                    timeOptimal needs both, linear takes no maxAcceleration
       startTime    s, when it starts (default: at the start of the run)
       throughVelocities (minimumJerk), path="linear|spline" (timeOptimal),
       lengthScale (gaussianProcess, s): the kind's own options
     A <waypoint> holds a value as the task's <desired> does (x y z for a
     position, qw qx qy qz for an orientation, both for a pose, text with one
     number per joint for a posture) and optionally duration (s, from the
     previous waypoint) and relative. An attribute it does not give keeps the
     start value (absolute) or adds nothing (relative). A task with a
     <trajectory> takes no <desired>: its last waypoint is the goal. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.0001"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="60" weight="1.0" axes="XYZ"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="0.002"/>
  </task>

  <!-- The point 5 cm along l_hand's x axis: 4 cm forward and 3 cm up, then
       3 cm to the right and 5 cm up (from where it starts), then back to
       the start, 1 s per segment. -->
  <task name="LeftHandTrajectory" type="Cartesian">
    <segment>l_hand</segment>
    <offset x="0.05" y="0" z="0"/>
    <params kp="60.0" weight="1.0" axes="XYZ"/>
    <trajectory type="minimumJerk" termination="stop" relative="true">
      <waypoint x="0.04" z="0.03" duration="1.0"/>
      <waypoint x="0.03" y="-0.03" z="0.05" duration="1.0"/>
      <waypoint duration="1.0"/>
    </trajectory>
  </task>

  <!-- Left sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="LeftSole_Heel_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Heel_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <!-- Right sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="RightSole_Heel_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Heel_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

<?xml version="1.0"?>
<!-- ocra_drake task set: iCub, standing on both feet, reaches for a point its
     left hand cannot reach: 45 cm in front of where the hand starts (world +x,
     at the same height). The arm stretches until the elbow and the shoulder
     are at their limits, and the rest of the body (hips, knees, torso, neck)
     joins in until those joints are at their limits too; the hand stops about
     17 cm short of the target.

     This is standing.xml (posture, CoM, torso orientation, eight sole contact
     points) plus the LeftHandReach task. Its weight (0.1, ten times below the
     CoM task's) keeps the robot balanced while it pulls: with weight 1 the
     hand drags the CoM forward and the robot falls.

     It exercises the default JointPositionLimits and JointVelocityLimits
     constraints: tests/test_joint_limits.py runs it with the simulated plant's
     own joint limits removed (SimScenario.plant_joint_limits=False, or the
     no-plant-joint-limits option of python -m ocra_drake.sim), so that
     nothing but the controller keeps the joints within their position and
     velocity limits; without the limit constraints as well (the
     no-joint-limit-constraints option) the joints go past their limits.

     relative="true" on <desired>: offsets from the task's value at the start
     of the run, in world axes (see shift_and_reach.xml). -->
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

  <task name="LeftHandReach" type="Cartesian">
    <segment>l_hand</segment>
    <offset x="0.05" y="0" z="0"/>
    <params kp="10.0" weight="0.1" axes="XYZ"/>
    <desired relative="true" x="0.45" y="0" z="0"/>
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

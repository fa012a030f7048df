<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands on both feet and draws a circle of
     5 cm radius with its left hand, in the vertical plane in front of it
     (world y and z), one turn per 2 s, repeated (termination="cycle"):
     one of the hard cases of the QP solver (the hand task moves fast
     beside the balance tasks). standing.xml's tasks and contacts, plus the
     hand task; see hand_trajectory.xml for the <trajectory> element. -->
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

  <!-- The point 5 cm along l_hand's x axis: a circle through the start,
       centred 5 cm to its right (world -y): 7 waypoints passed without
       stopping, and the cycle's closing segment back to the start. -->
  <task name="LeftHandCircle" type="Cartesian">
    <segment>l_hand</segment>
    <offset x="0.05" y="0" z="0"/>
    <params kp="60.0" weight="1.0" axes="XYZ"/>
    <trajectory type="minimumJerk" termination="cycle" relative="true" throughVelocities="true"
                duration="0.25">
      <waypoint y="-0.0146" z="0.0354" duration="0.25"/>
      <waypoint y="-0.0500" z="0.0500" duration="0.25"/>
      <waypoint y="-0.0854" z="0.0354" duration="0.25"/>
      <waypoint y="-0.1000" z="0.0000" duration="0.25"/>
      <waypoint y="-0.0854" z="-0.0354" duration="0.25"/>
      <waypoint y="-0.0500" z="-0.0500" duration="0.25"/>
      <waypoint y="-0.0146" z="-0.0354" duration="0.25"/>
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

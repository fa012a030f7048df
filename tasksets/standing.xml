<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands still on both feet.

     Every task holds the value it has when the run starts (no <desired>).
     Gains: kp in 1/s^2; kd defaults to 2*sqrt(kp) when absent.
     Point contacts: one per sole corner; the contact frame's z axis points
     from the robot into the ground (OCRA's convention), mu is the friction
     coefficient and margin (N) tightens the linearized friction cone.
     kd (1/s) asks each corner's acceleration to be -kd times its velocity
     instead of 0 (TSID's contact Kd): a push that tips iCub onto one edge of a
     sole gives the other sole a velocity, which zero acceleration would keep
     in the controller's model (the sole keeps rising, then the robot falls);
     kd brings it to rest within ~1/kd = 50 ms. -->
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

  <!-- Left sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="LeftSole_Heel_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Heel_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <!-- Right sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="RightSole_Heel_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Heel_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

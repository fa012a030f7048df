<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands on both feet and balances past the ankle.

     standing.xml with its CoM task replaced by a CapturePoint task (the
     capture point xi = c + c'/omega regulated with the centre of pressure
     inside the support polygon, the centroidal angular momentum asked for
     what the centre of pressure cannot do: the hip strategy; see
     docs/balance.md), which also holds the CoM height (heightKp), and the
     sole contacts given position feedback (kp, 1/s^2) besides their velocity
     feedback (kd): a sole that a push lifts or tilts is brought back to the
     pose it had on the ground, then at rest, so that it lands again.

         python -m ocra_drake.sim tasksets/standing_balance.xml (with a push option)

     kp="14" (1/s) is standing.xml's CoM stiffness (60 1/s^2 = omega kp with
     omega = 4.3 1/s for iCub's 0.53 m) away from the feet's edges. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.0001"/>
  </task>

  <task name="Balance" type="CapturePoint">
    <params kp="14" heightKp="60" momentumKp="5" momentumWeight="0.1"
            maxCmpOffset="0.08" copMargin="0.01" weight="1.0"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="0.002"/>
  </task>

  <!-- Left sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="LeftSole_Heel_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Inner" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Heel_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="LeftSole_Toe_Outer" type="PointContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <!-- Right sole: the corners of a 8 x 4 cm rectangle in the sole frame. -->
  <task name="RightSole_Heel_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="-0.02" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Outer" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="0.06" y="-0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Heel_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="-0.02" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
  <task name="RightSole_Toe_Inner" type="PointContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" kd="20" kp="100"/>
    <offset x="0.06" y="0.02" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

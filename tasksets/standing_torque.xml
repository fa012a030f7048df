<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands (standing.xml) with passive wrists.

     A JointTorque task asks zero torque (N*m; <desired> omitted = 0, or one
     value per listed joint, or <joint des="..."/>) on the six wrist joints,
     at weight 1 (as the CoM task): the wrists are back-drivable and the
     hands settle under gravity and the joints' viscous damping, while the
     rest of the robot stands. The FullPosture task gives the wrists weight
     0, so that it does not pull them back through the arms' dynamics.
     The neck is left out on purpose: the head is not balanced on neck_pitch,
     so a passive neck lets it fall onto its joint limit, where the joint
     limit constraint needs a torque again.

     The rest is standing.xml: gains kp in 1/s^2 (kd = 2*sqrt(kp) when
     absent), one point contact per sole corner, contact z axis into the
     ground, mu the friction coefficient, margin (N) tightening the cone. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.0001"/>
    <!-- The posture task leaves the passive wrists alone (weight 0). -->
    <joints>
      <joint name="l_wrist_prosup" weight="0"/>
      <joint name="l_wrist_pitch" weight="0"/>
      <joint name="l_wrist_yaw" weight="0"/>
      <joint name="r_wrist_prosup" weight="0"/>
      <joint name="r_wrist_pitch" weight="0"/>
      <joint name="r_wrist_yaw" weight="0"/>
    </joints>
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
  <!-- Passive wrists: tau = 0 N*m on the listed joints. -->
  <task name="PassiveWrists" type="JointTorque">
    <params weight="1"/>
    <joints>
      <joint name="l_wrist_prosup"/>
      <joint name="l_wrist_pitch"/>
      <joint name="l_wrist_yaw"/>
      <joint name="r_wrist_prosup"/>
      <joint name="r_wrist_pitch"/>
      <joint name="r_wrist_yaw"/>
    </joints>
  </task>
</taskSet>

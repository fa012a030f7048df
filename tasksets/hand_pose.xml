<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands on both feet (standing.xml's tasks and
     contacts), moves its left hand with a Pose task, 3 cm forward and 3 cm
     up while turning it 0.2 rad about the vertical, and turns its head with
     a PartialPosture task (neck yaw 0.3 rad, neck pitch -0.15 rad).

     The Pose target is absolute (world frame): the point 5 cm along l_hand's
     x axis starts at (0.1426, 0.2142, 0.4779) m with orientation (w, x, y, z)
     (0.8295, 0.1566, 0.5245, 0.1109) in iCub's standing posture
     (ocra_drake.robots.icub.icub_standing_positions); the target is that
     point + (0.03, 0, 0.03) m and that orientation turned by 0.2 rad about
     world z. tests/test_simulation.py checks both targets after 3 s. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.0001"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="60" weight="1.0" axes="XYZ"/>
  </task>

  <task name="LeftHandPose" type="Pose">
    <segment>l_hand</segment>
    <offset x="0.05" y="0" z="0" qw="1" qx="0" qy="0" qz="0"/>
    <params kp="40" weight="1.0" axes="XYZ"/>
    <desired x="0.172631" y="0.214191" z="0.507892"
             qw="0.814262" qx="0.103446" qy="0.537550" qz="0.193177"/>
  </task>

  <task name="Neck" type="PartialPosture">
    <params kp="20" weight="0.01"/>
    <joints>
      <joint name="neck_yaw" des="0.3"/>
      <joint name="neck_pitch" des="-0.15"/>
    </joints>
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
</taskSet>

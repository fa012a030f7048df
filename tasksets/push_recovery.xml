<?xml version="1.0"?>
<!-- ocra_drake task set for push recovery (ocra_drake.clients.push_recovery):
     standing_balance.xml's CapturePoint task and soles with position
     feedback, on two PlanarContact soles (stepping.xml's rectangles), with
     one Pose task per sole, off at the start, for the recovery steps; contacts
     and pose tasks switch in 0.03 s (within the recovery step's 0.04 s release). The
     push-recovery client drives the Balance task's CoM reference, switches a
     sole's contact off and its pose task on, swings it where the capture
     point goes, and switches the contact back on at the sensed touch-down.
         python -m ocra_drake.sim diagrams/push_recovery.yaml (with a push option) -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.001"/>
  </task>
  <task name="Balance" type="CapturePoint">
    <params kp="14" heightKp="60" momentumKp="5" momentumWeight="0.1"
            maxCmpOffset="0.08" copMargin="0.01" weight="1.0"/>
  </task>
  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="0.05"/>
  </task>
  <task name="LeftFoot" type="Pose">
    <segment>l_sole</segment>
    <params kp="100" weight="1.0" active="false" transitionTime="0.03"/>
  </task>
  <task name="RightFoot" type="Pose">
    <segment>r_sole</segment>
    <params kp="100" weight="1.0" active="false" transitionTime="0.03"/>
  </task>
  <task name="LeftSole" type="PlanarContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08" kd="20" kp="100"
            transitionTime="0.03"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="RightSole" type="PlanarContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08" kd="20" kp="100"
            transitionTime="0.03"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

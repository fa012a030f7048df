<?xml version="1.0"?>
<!-- ocra_drake task set: reach_far.xml's reach, 45 cm forward and 10 cm up
     (weight 1, kp 20), out of the arm's reach, in a strict hierarchy: balance
     (the CoM, level 0) above everything else (level 1: the hand, the torso's
     orientation and the posture, traded by their weights). Under the weighted
     controller the hand's error outweighs the CoM's and iCub falls; here the
     CoM keeps what it can achieve and the hand gets what is left (its error
     stays about 24 cm: the arm is stretched, the torso held upright by its
     weight):

         python -m ocra_drake.sim tasksets/hierarchy.xml    (HOCRA: the file says so)
         python -m ocra_drake.sim tasksets/hierarchy.xml with the controller
             option set to wocra (it falls) or ghc

     The torso and the posture share the hand's level on purpose: a strict level
     below an unreachable task gets nothing (the task asks for the largest
     acceleration it can have at every tick), so with the torso and the posture
     a level lower the reach contorted the whole body, saturated the torques and
     tipped a sole (measured: posture error 3.4 rad, a CoP 53 mm outside the
     support, a sole sliding 21 mm).

     <controller strategy="hocra"/> (an ocra_drake extension) chooses the
     strategy; the command line and the API may override it.

     hierarchyLevel: 0 is the highest priority (tasks of one level are
     weighted among themselves; the weighted controller sums all levels).
     Under GHC the default priorities follow the levels (a task yields fully
     to every task of a higher level); <priority task="..." under="..."
     alpha="..."/> overrides one pair (alpha in [0, 1]: how much `task` is
     projected into the null space of `under`). -->
<taskSet>
  <controller strategy="hocra"/>
  <!-- The target is out of reach on purpose and the posture, on the hand's level,
       gives way to it (measured after 3 s: the hand 24 cm short, the posture 1.9 rad
       off): the simulation's verdict holds them to these errors instead of their
       types' defaults (3 cm, 0.5 rad). -->
  <tolerance task="LeftHandFarReach" error="0.3"/>
  <tolerance task="FullPosture" error="2.5"/>

  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.01" hierarchyLevel="1"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="60" weight="1.0" axes="XYZ" hierarchyLevel="0"/>
  </task>

  <task name="LeftHandFarReach" type="Cartesian">
    <segment>l_hand</segment>
    <params kp="20" weight="1" hierarchyLevel="1"/>
    <desired relative="true" x="0.45" z="0.10"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="1.0" hierarchyLevel="1"/>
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

<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands (standing.xml) with 60 % of its
     weight on the left sole.

     A ContactWrench task targets the total force (world axes, N, force on
     the robot) of all the contacts fixed in its <segment> (here the four
     left-sole corners): axes="Z" controls the vertical load only, asked to
     be 194.6 N = 0.6 * 33.06 kg * 9.81 m/s^2. The right sole carries the
     rest; the CoM does not move, the centre of pressure of each sole shifts
     inward instead. The law is seed eq. 2, f_des = f_ref + kp*e + ki*int(e),
     e = f_ref - f_measured, with kp dimensionless (< 1: the measurement lags
     the command by a tick) and ki in 1/s; in ocra_drake.sim the measured
     force is the simulated plant's contact force on the left foot (a
     ContactWrenchSensor). Without a measurement (e.g. on a robot without
     foot force sensors) e = 0 and the task is pure feed-forward.

     Weights: standing.xml's times 1000 (weights are relative). The
     controller's force regularization is absolute (1e-5 per N^2 on the
     internal forces, those that change no net wrench, and a load shift
     between the feet is one): at standing.xml's weights it trades against
     the ~100 N of internal force this shift needs, and the QP moves the
     arms and the CoM instead, until the robot falls (about 2 s).

     The rest is standing.xml: gains kp in 1/s^2 (kd = 2*sqrt(kp) when
     absent), one point contact per sole corner, contact z axis into the
     ground, mu the friction coefficient, margin (N) tightening the cone. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.1"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="60" weight="1000" axes="XYZ"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="2"/>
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
  <!-- 60 % of the weight on the left sole: F_z = 194.6 N. -->
  <task name="LeftSoleLoad" type="ContactWrench">
    <segment>l_sole</segment>
    <params kp="0.2" ki="5" weight="1" axes="Z"/>
    <desired fz="194.6"/>
  </task>
</taskSet>

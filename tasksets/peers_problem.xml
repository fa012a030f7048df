<?xml version="1.0"?>
<!-- ocra_drake task set: the peers' benchmark problem (../shared/peers/README.md,
     scenario.py), so that ocra_drake is timed on exactly what TSID, placo and
     pinocchio + proxsuite solve.

     - CoM: kp 50, kd 2 sqrt(50), weight 1, reference c0 + [0, 0.03 sin(pi t), 0]
       (fed to the reference_ComTask port by the benchmark, with feed-forward);
     - posture: all 32 joints toward the start pose, kp 10, kd 2 sqrt(10),
       weight 1e-2;
     - left hand (l_hand frame origin, world axes): kp 30, kd 2 sqrt(30),
       weight 0.1, reference h0 + [0.05 (1 - cos pi t)/2, 0, 0];
     - both soles rigid: one PlanarContact per sole, the rectangle of the four
       corners x in {-0.03, 0.07}, y in {-0.025, 0.025} of the sole frame
       (centre (0.02, 0, 0), 0.10 x 0.05 m; the default contact frame has
       x_C = x_sole), one 4-sided pyramid per corner with |f_x|, |f_y| <=
       0.5 f_z: with 4 facets the inscribed pyramid bounds each axis by
       mu cos(pi/4), so mu = 0.5 / cos(pi/4);
     - the peers have no joint limits: the default joint limit constraints are
       disabled. Their ±60 N.m torque bounds are never active (max |tau| is
       about 13 N.m); iCub's own effort limits, also never active here, stay.
     The benchmark (python -m ocra_drake.bench_peers) also sets the peers'
     regularization, 1e-5 on ||f||^2 only. -->
<taskSet>
  <task name="ComTask" type="CoM">
    <params kp="50" kd="14.142135623730951" weight="1"/>
  </task>
  <task name="FullPosture" type="FullPosture">
    <params kp="10" kd="6.324555320336759" weight="0.01"/>
  </task>
  <task name="LeftHand" type="Cartesian">
    <segment>l_hand</segment>
    <params kp="30" kd="10.954451150103322" weight="0.1"/>
  </task>
  <task name="LeftSole" type="PlanarContact">
    <segment>l_sole</segment>
    <offset x="0.02" y="0" z="0"/>
    <params mu="0.7071067811865476" margin="0" numFacets="4" length="0.10" width="0.05"/>
  </task>
  <task name="RightSole" type="PlanarContact">
    <segment>r_sole</segment>
    <offset x="0.02" y="0" z="0"/>
    <params mu="0.7071067811865476" margin="0" numFacets="4" length="0.10" width="0.05"/>
  </task>
  <constraint type="JointPositionLimits"><params enabled="false"/></constraint>
  <constraint type="JointVelocityLimits"><params enabled="false"/></constraint>
</taskSet>

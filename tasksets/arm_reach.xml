<?xml version="1.0"?>
<!-- ocra_drake task set for the fixed-base arm of models/arm/ (examples/arm_reach.py):
     the tool point moves 3 cm forward (world +x), 2 cm to the left (+y) and
     4 cm down (-z) from where it is at the start (5.4 cm in all), while a
     light full-posture task holds the start posture in the null space of
     the reach (the arm has 6 joints, the reach 3 rows).

     relative="true" on <desired> is an ocra_drake extension: offsets, in world
     axes, from the task's value at the start of the run.

     The base is welded to the world: no contacts. The default constraints
     (equation of motion, torque, joint position and velocity limits) apply. -->
<taskSet>
  <!-- The robot the validator checks this file against (python -m ocra_drake.taskset). -->
  <robot model="arm/arm.urdf" fixedBase="true"/>
  <task name="FullPosture" type="FullPosture">
    <params kp="10.0" weight="0.001"/>
  </task>

  <task name="ToolReach" type="Cartesian">
    <segment>tool</segment>
    <offset x="0" y="0" z="0"/>
    <params kp="40.0" weight="1.0" axes="XYZ"/>
    <desired relative="true" x="0.03" y="0.02" z="-0.04"/>
  </task>
</taskSet>

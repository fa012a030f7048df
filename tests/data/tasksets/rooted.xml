<?xml version="1.0" encoding="ISO-8859-1"?>
<!-- ocra_drake test fixture: one root element around the tasks, Latin-1 text: café. -->
<taskSet>
  <task name="Waist" type="Pose">
    <segment>root_link</segment>
    <params kp="10" kd="1" hierarchyLevel="1"/>
    <offset x="0" y="0" z="0.1" qw="2"/>
    <desired>0 0 0.6 1 0 0 0</desired>
  </task>
  <task name="Arms" type="PartialPosture">
    <params kp="5" weight="0.3"/>
    <jointIndexes> 12 13 14 </jointIndexes>
    <desired relative="true">0.1 -0.1 0</desired>
    <weights>1 0.5 0.25</weights>
  </task>
  <task name="Nudge" type="CoM">
    <params kp="20"/>
    <desired relative="true" y="0.02"/>
  </task>
  <task name="Torso" type="PartialPosture">
    <params kp="2"/>
    <joints>
      <joint index="6" des="0.1"/>
      <joint name="torso_yaw" weight="0.5"/>
    </joints>
  </task>
</taskSet>

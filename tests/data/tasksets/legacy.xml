<?xml version="1.0" ?>
<!-- ocra_drake test fixture: OCRA's type names from before 2016-09. -->
<task name="Stance" type="ContactSetTaskManager">
    <segment>r_sole</segment>
    <params mu="0.9" margin="0.02" usesYarp="false"/>
    <offset x="0.05" y="0.01"/>
    <contactOffset>-0.03 0.01 0</contactOffset>
    <offset x="0.05" y="-0.01" z="0" qw="1" qx="0" qy="0" qz="0"/>
</task>
<task name="OneFoot" type="contacttaskmanager">
    <segment>l_sole</segment>
    <params mu="0.4"/>
    <contactPoint>0.01 0.02 0.0 1 0 0 0</contactPoint>
</task>
<task name="Waist" type="SegPoseTaskManager">
    <segment>root_link</segment>
    <params kp="7" kd="2" axes="XYZR"/>
    <desired x="0.1" qz="1"/>
</task>
<task name="Reach" type="SegCartesianTaskManager">
    <segment>l_hand</segment>
    <params kp="12"/>
</task>
<task name="Gaze" type="SegOrientationTaskManager">
    <segment>head</segment>
    <params kp="5"/>
    <desired qw="0.9" qz="0.2"/>
</task>
<task name="Balance" type="CoMTaskManager">
    <params kp="30" weight="1"/>
</task>
<task name="Rest" type="FullPostureTaskManager">
    <params kp="2" weight="0.001"/>
</task>
<task name="Neck" type="PartialPostureTaskManager">
    <params kp="2"/>
    <jointIndexes>9 10</jointIndexes>
</task>

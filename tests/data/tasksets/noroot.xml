<?xml version="1.0" encoding="UTF-8"?>
<!-- ocra_drake test fixture: several top-level <task> elements and no root,
     the way OCRA's task files are written. -->

<task name="Com" type="CoM">
    <params kp="25" weight="2" axes="yx"/>
</task>

<task name="HandAttr" type="cartesian">
    <segment> r_hand </segment>
    <params kp="16" kd="8" weight="0.5"/>
    <offset x=" 0.03" z="-0.01"/>
    <desired x="0.3" y=" -0.1" z="0.8"/>
</task>

<task name="HandText" type="Cartesian">
    <segment>l_hand</segment>
    <params kp="9" axes="Z"/>
    <offset> 0.01  0.02 0.03 </offset>
    <desired>0.25 0.15 0.75</desired>
</task>

<task name="Head" type="ORIENTATION">
    <segment>head</segment>
    <params kp="4" weight="0.1"/>
    <desired>0.5 0.5 -0.5 0.5</desired>
</task>

<task name="Heel" type="PointContact">
    <segment>l_sole</segment>
    <params mu="0.7" margin="0.01"/>
    <offset x="-0.03" y="0.01" qw="0" qx="1"/>
</task>

<task name="Toe" type="PointContact">
    <segment>l_sole</segment>
    <params mu="0.7"/>
    <offset>0.08 0.0 0.0 0 0 0 1</offset>
</task>

<task name="Posture" type="FullPosture">
    <params kp="3" weight="0.01"/>
    <joints>
        <joint name="l_knee" weight="0.2" des="-0.4"/>
        <joint name="r_knee" weight="0.2"/>
    </joints>
</task>

<?xml version="1.0" ?>
<!-- ocra_drake test fixture: a segment name the robot does not have. -->
<task name="Com" type="CoM">
    <params kp="10"/>
</task>
<task name="LeftHand" type="Cartesian">
    <segment>l_hnd</segment>
    <params kp="10"/>
</task>

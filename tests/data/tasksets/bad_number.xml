<?xml version="1.0" ?>
<!-- ocra_drake test fixture: a gain that is not a number. -->
<task name="Com" type="CoM">
    <params kp="ten"/>
</task>

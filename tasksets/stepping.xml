<?xml version="1.0"?>
<!-- ocra_drake task set for stepping (ocra_drake.clients.stepping): iCub on
     two PlanarContact soles, a CoM task, and one Pose task per sole that is
     off at the start (active="false", an ocra_drake extension). The stepping
     client moves the CoM over one sole, switches the other sole's contact
     off and its pose task on, swings it 5 cm forward and 3 cm up, and
     switches the contact back on when the simulated foot touches the ground.

         python -m ocra_drake.sim diagrams/stepping.yaml

     The soles' support rectangles are standing_planar.xml's (8 x 4 cm,
     centred 2 cm ahead of the sole origin). Contacts and tasks switch with
     their transitionTime (0.1 s by default): the contact's force cap ramps,
     the task's weight fades. The soles' kd="20" (1/s) brings a sole that
     lands with some velocity to rest in the controller's model. The torso
     (weight 0.05) and the posture (0.001) weigh more than in standing.xml:
     in single support the lighter ones let the torso lean 0.35 rad and the
     arms swing at their velocity limits. -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.001"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="40" weight="1.0" axes="XYZ"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="0.05"/>
  </task>

  <task name="LeftFoot" type="Pose">
    <segment>l_sole</segment>
    <params kp="100" weight="1.0" active="false"/>
  </task>
  <task name="RightFoot" type="Pose">
    <segment>r_sole</segment>
    <params kp="100" weight="1.0" active="false"/>
  </task>

  <task name="LeftSole" type="PlanarContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08" kd="20"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="RightSole" type="PlanarContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08" kd="20"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

<?xml version="1.0"?>
<!-- ocra_drake task set: iCub stands on both soles, each one PlanarContact,
     and shifts its CoM forward, toward the toe edge of its support rectangles.

     A PlanarContact is a rectangle of its segment: centred on the contact
     frame C (the <offset>), "length" along x_C and "width" along y_C, in m.
     Its forces are the four corner forces, each in its friction cone (mu,
     margin in N per corner), so the centre of pressure stays inside the
     rectangle. The rectangles are those of standing.xml's point contacts:
     8 x 4 cm, x in [-0.02, 0.06] and y in [-0.02, 0.02] in the sole frame,
     with the same contact frames (z_C into the ground, x_C = y_sole,
     y_C = x_sole): so length (along x_C) is the 4 cm across the sole and
     width (along y_C) the 8 cm along it.

     The CoM starts within 1 mm of the sole origins in x, 2 cm ahead of the
     heel edge; <desired relative="true" x="..."/> (an ocra_drake extension:
     an offset from the start, world axes) moves it 5.5 cm forward, so that
     the centre of pressure of each sole ends about 5 mm behind the toe edge
     (3 mm in simulation). The CoM gain is low (kp 5 1/s^2: critically damped,
     within 1 mm of the target after 3 s) so that the CoP, which first moves
     backward to push the CoM forward, also stays inside the heel edge (8 mm
     from it at worst). -->
<taskSet>
  <task name="FullPosture" type="FullPosture">
    <params kp="5.0" kd="4.5" weight="0.0001"/>
  </task>

  <task name="ComTask" type="CoM">
    <params kp="5" weight="1.0" axes="XYZ"/>
    <desired relative="true" x="0.055"/>
  </task>

  <task name="TorsoOrientationTask" type="Orientation">
    <segment>torso</segment>
    <params kp="10.0" weight="0.002"/>
  </task>

  <task name="LeftSole" type="PlanarContact">
    <segment>l_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="0.707107" qy="0.707107" qz="0"/>
  </task>
  <task name="RightSole" type="PlanarContact">
    <segment>r_sole</segment>
    <params mu="1.0" margin="0.05" length="0.04" width="0.08"/>
    <offset x="0.02" y="0" z="0" qw="0" qx="-0.707107" qy="-0.707107" qz="0"/>
  </task>
</taskSet>

<?xml version="1.0"?>
<!-- One revolute joint about the vertical (gravity does not load it), limits ±0.5 rad,
     20 rad/s, 20 N·m; a 1 kg link 0.2 m from the axis (inertia 0.05 kg·m² about it). -->
<robot name="one_joint">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="20" velocity="20"/>
  </joint>
  <transmission name="hinge_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="hinge"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="hinge_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>

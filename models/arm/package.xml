<?xml version="1.0"?>
<!-- Lets Drake resolve package://ocra_drake_arm/ (PackageMap.AddPackageXml). -->
<package format="2">
  <name>ocra_drake_arm</name>
  <version>0.1.0</version>
  <description>A simple 6-DoF torque-controlled arm for ocra_drake (primitives only).</description>
  <maintainer email="ocra_drake@example.invalid">ocra_drake</maintainer>
  <license>BSD-3-Clause</license>
</package>

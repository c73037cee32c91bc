<?xml version="1.0"?>
<!-- Makes this folder the package "seven_dof", so the arm also loads as
     package://seven_dof/seven_dof.urdf from ROS_PACKAGE_PATH. -->
<package format="2">
  <name>seven_dof</name>
  <version>0.1.0</version>
  <description>A 7-joint arm of primitive shapes, tpdrake's example of a user's robot.</description>
  <maintainer email="tpdrake@example.invalid">tpdrake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>

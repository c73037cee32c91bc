<?xml version="1.0"?>
<!-- Makes models/ the package "tpdrake" for Drake's PackageMap, so the robots
     load as package://tpdrake/wam4.urdf and package://tpdrake/point3.urdf. -->
<package format="2">
  <name>tpdrake</name>
  <version>0.1.0</version>
  <description>Models of tpdrake: a 4-DOF Barrett WAM, a 3D point robot, and the push task's pusher, box and table.</description>
  <maintainer email="tpdrake@example.invalid">tpdrake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>

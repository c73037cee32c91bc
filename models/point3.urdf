<?xml version="1.0"?>
<!--
  A 1 kg point on three prismatic joints (world x, y, z), for the 3D reaching
  task of tpdrake (paper III-A). q = (x, y, z) is the point's position in the
  world: point_base is welded at the world origin by tpdrake.robots.add_robot
  and the joints are stacked with identity origins, so the tip frame
  point_tool is at q.

  The two intermediate carriages get a small nonzero mass and inertia (1 g),
  which Drake needs for a body moved by a joint; the point itself is 1 kg.
  Limits: +-2 m, effort 1000 N, velocity 10 m/s (generous; not enforced in
  simulation).
-->
<robot name="point3">

  <material name="point_red">
    <color rgba="0.8 0.1 0.1 1"/>
  </material>

  <link name="point_base"/>

  <link name="point_x_carriage">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>

  <link name="point_y_carriage">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>

  <!-- The point: 1 kg, drawn and collided as a 0.02 m sphere (solid-sphere
       inertia 2/5 m r^2). -->
  <link name="point_body">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="1.6e-4" ixy="0" ixz="0" iyy="1.6e-4" iyz="0" izz="1.6e-4"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="point_red"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>

  <link name="point_tool"/>

  <joint name="point_x" type="prismatic">
    <parent link="point_base"/>
    <child link="point_x_carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="point_y" type="prismatic">
    <parent link="point_x_carriage"/>
    <child link="point_y_carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="point_z" type="prismatic">
    <parent link="point_y_carriage"/>
    <child link="point_body"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="point_tool_joint" type="fixed">
    <parent link="point_body"/>
    <child link="point_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <transmission name="point_transmission_x">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="point_x"/>
    <actuator name="point_motor_x"/>
  </transmission>
  <transmission name="point_transmission_y">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="point_y"/>
    <actuator name="point_motor_y"/>
  </transmission>
  <transmission name="point_transmission_z">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="point_z"/>
    <actuator name="point_motor_z"/>
  </transmission>
</robot>

<?xml version="1.0"?>
<!--
  The pusher of tpdrake's push task: the point robot of the reaching task
  (point3.urdf: a 1 kg body on three prismatic joints along world x, y, z,
  base welded at the world origin by tpdrake.robots.add_robot, so q = (x, y, z)
  is the tool frame's position in the world) carrying a fork of two spherical
  fingertips, radius 0.015 m, 0.06 m apart along y, centred on the tool frame,
  with Coulomb friction 1.0 (rubber; Drake combines two surfaces' coefficients
  as 2 mu1 mu2 / (mu1 + mu2): 0.67 against the box, so the fork drags it
  sideways without slipping up to 34 degrees off the face's normal).

  Why this robot: the point robot keeps the learner's setting of the reaching
  task (Cartesian positions, n_dof = 3), so the push task differs from
  reaching in what is measured (the box, not the tip). Why two fingertips:
  pushing a box with one sphere is unstable, a point contact lets the box turn
  away from the push line (measured with one 0.015 m sphere: a straight push
  keeps the box straight, a goal 0.03 m to the side turned it by 12-16 degrees
  and put it 13-17 mm further out, a step in the outcome at the straight
  push, and the learner's step 3 ended worse than step 1). Two fingertips on
  the box's face hold it like a short line contact: pushes 0.03 m aside do
  not turn it (0.0 degrees), the shortest, widest one (0.12 m ahead, 0.06 m
  aside) by 9 degrees, and where it ends depends smoothly on the path.

  The two carriages get 1 g of mass and inertia, which Drake needs for a body
  moved by a joint. Limits: +-2 m, effort 1000 N, velocity 10 m/s (generous;
  not enforced in simulation).
-->
<robot name="pusher3">

  <material name="pusher_orange">
    <color rgba="0.9 0.45 0.1 1"/>
  </material>

  <link name="pusher_base"/>

  <link name="pusher_x_carriage">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>

  <link name="pusher_y_carriage">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>

  <!-- The fork: 1 kg (inertia of a 0.02 m solid sphere, 2/5 m r^2), two
       0.015 m spheres at y = +-0.03 m and a thin bar between them (visual only). -->
  <link name="pusher_body">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="1.6e-4" ixy="0" ixz="0" iyy="1.6e-4" iyz="0" izz="1.6e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="pusher_orange"/>
    </visual>
    <collision name="pusher_fingertip_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
      </drake:proximity_properties>
    </collision>
    <visual>
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="pusher_orange"/>
    </visual>
    <collision name="pusher_fingertip_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
      </drake:proximity_properties>
    </collision>
    <visual>
      <geometry><box size="0.006 0.06 0.006"/></geometry>
      <material name="pusher_orange"/>
    </visual>
  </link>

  <link name="pusher_tool"/>

  <joint name="pusher_x" type="prismatic">
    <parent link="pusher_base"/>
    <child link="pusher_x_carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="pusher_y" type="prismatic">
    <parent link="pusher_x_carriage"/>
    <child link="pusher_y_carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="pusher_z" type="prismatic">
    <parent link="pusher_y_carriage"/>
    <child link="pusher_body"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="10.0"/>
  </joint>

  <joint name="pusher_tool_joint" type="fixed">
    <parent link="pusher_body"/>
    <child link="pusher_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <transmission name="pusher_transmission_x">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="pusher_x"/>
    <actuator name="pusher_motor_x"/>
  </transmission>
  <transmission name="pusher_transmission_y">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="pusher_y"/>
    <actuator name="pusher_motor_y"/>
  </transmission>
  <transmission name="pusher_transmission_z">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="pusher_z"/>
    <actuator name="pusher_motor_z"/>
  </transmission>
</robot>

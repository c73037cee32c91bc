<?xml version="1.0"?>
<!--
  Barrett WAM, 4-DOF configuration, for tpdrake.

  Every number comes from the project's reference sheet
  (shared/reference/wam4.md: Barrett WAM User's Manual D1001 tables 4 and 6,
  libbarrett config/wam4.conf "inertial specifications Sept 2008"). Shapes are
  primitives sized like the real arm (no Barrett meshes).

  Kinematics: standard (Spong) DH, theta_i = q_i,

    joint | alpha | a [m]  | d [m]
    1     | -pi/2 |  0     | 0
    2     | +pi/2 |  0     | 0
    3     | -pi/2 |  0.045 | 0.55
    4     | +pi/2 | -0.045 | 0
    tool  |  0    |  0     | 0.35

  with DH frame 0 at the shoulder, 0.346 m above the base plate (wam_base
  frame = world origin once the loader welds it). At q = 0 the arm points
  straight up and wam_tool is at (0, 0, 1.246) m.

  Link frames. A URDF child frame must lie on its joint's axis, and DH frame i
  lies on joint i's axis (z_{i-1}) only when a_i = 0. So link i's frame has
  the axes of DH frame i and sits at DH frame i translated by -a_i along x_i:
    X_{link_i, DH_i} = translation (a_i, 0, 0)
  which is the identity for links 1 and 2 (link frame = DH frame) and a pure
  translation for links 3 and 4 (same axes as the DH frame). Each joint's
  origin is then X_{link_{i-1}, link_i}(q = 0) = (a_{i-1}, 0, d_i),
  rpy = (alpha_i, 0, 0), and its axis is z_{i-1} expressed in link i,
  (0, sin alpha_i, cos alpha_i).

  Inertials: centre of mass from the table (DH frame i, mm -> m) plus
  (a_i, 0, 0); inertia about the centre of mass in DH frame i axes
  (1e-6 kg m^2 -> kg m^2), i.e. inertial rpy = 0 in every link frame.

  Velocity limits: Barrett publishes none per joint (libbarrett limits tool
  speed, 1.5 m/s in its examples, i.e. about 1.7 rad/s at the arm's 0.9 m
  reach). We use a generous 3.0 rad/s on every joint; Drake does not enforce
  it in simulation, planners may use it as a bound.

  Effort limits are libbarrett's joint-position-control torque caps
  (25, 20, 15, 15) N m; Drake clamps PD and feed-forward actuation there.

  Self-collision between the arm's links is filtered out (one collision
  filter group): the primitives overlap at the joints by design, and
  the task only needs arm-versus-obstacle contact.
-->
<robot name="wam4" xmlns:drake="http://drake.mit.edu">

  <material name="wam_white">
    <color rgba="0.85 0.85 0.82 1"/>
  </material>
  <material name="wam_dark">
    <color rgba="0.15 0.15 0.17 1"/>
  </material>

  <!-- Base plate and pedestal; its frame is the world origin. Welded to the
       world by tpdrake.robots.add_robot, so it needs no mass. -->
  <link name="wam_base">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.1"/></geometry>
      <material name="wam_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.1"/></geometry>
    </collision>
  </link>

  <!-- Link 1: the rotating shoulder housing with the joint 1-3 motors, from
       the shoulder down to the pedestal (along +y1 = world -z at q = 0). -->
  <link name="wam_link_1">
    <inertial>
      <origin xyz="-0.00443 0.12189 -0.00066" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.13488033" ixy="-0.00213041" ixz="-0.00012485"
               iyy="0.11328369" iyz="0.00068555" izz="0.09046330"/>
    </inertial>
    <visual>
      <origin xyz="0 0.123 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.09" length="0.246"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision>
      <origin xyz="0 0.123 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.09" length="0.246"/></geometry>
    </collision>
  </link>

  <!-- Link 2: the shoulder pitch housing, a ball around the shoulder. -->
  <link name="wam_link_2">
    <inertial>
      <origin xyz="-0.00237 0.03106 0.01542" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.02140958" ixy="0.00027172" ixz="0.00002461"
               iyy="0.01377875" iyz="-0.00181920" izz="0.01558906"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
      <material name="wam_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </collision>
  </link>

  <!-- Link 3: the upper arm, 0.55 m from the shoulder (y3 = 0.55) to the
       elbow level (y3 = 0); frame origin on the upper arm's axis at elbow
       level, DH frame 3 is 0.045 m ahead along x3 (the elbow axis). -->
  <link name="wam_link_3">
    <inertial>
      <!-- DH-frame com (-0.03826, 0.20751, 0.00003) + (a3 = 0.045, 0, 0). -->
      <origin xyz="0.00674 0.20751 0.00003" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.05911077" ixy="-0.00249612" ixz="0.00000738"
               iyy="0.00324550" iyz="-0.00001767" izz="0.05927043"/>
    </inertial>
    <visual>
      <origin xyz="0 0.3 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.5"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision>
      <origin xyz="0 0.3 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.5"/></geometry>
    </collision>
    <!-- Elbow housing. -->
    <visual>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="wam_dark"/>
    </visual>
    <collision>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>

  <!-- Link 4: the forearm (blank outer link), 0.35 m from the elbow to the
       tool point along z4; frame origin on the elbow axis, DH frame 4 is
       0.045 m behind along x4 (on the forearm's axis). -->
  <link name="wam_link_4">
    <inertial>
      <!-- DH-frame com (0.01095, -0.00003, 0.14054) + (a4 = -0.045, 0, 0). -->
      <origin xyz="-0.03405 -0.00003 0.14054" rpy="0 0 0"/>
      <mass value="1.0651"/>
      <inertia ixx="0.01848577" ixy="0.00000219" ixz="-0.00160868"
               iyy="0.01891658" iyz="0.00000515" izz="0.00197517"/>
    </inertial>
    <visual>
      <origin xyz="-0.045 0 0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.3"/></geometry>
      <material name="wam_white"/>
    </visual>
    <collision>
      <origin xyz="-0.045 0 0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.3"/></geometry>
    </collision>
    <!-- End cap at the tool point. -->
    <visual>
      <origin xyz="-0.045 0 0.33" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="wam_dark"/>
    </visual>
    <collision>
      <origin xyz="-0.045 0 0.33" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>

  <!-- Tool point: DH tool frame (d = 0.35 m along z4 from DH frame 4). -->
  <link name="wam_tool"/>

  <joint name="wam_joint_1" type="revolute">
    <parent link="wam_base"/>
    <child link="wam_link_1"/>
    <origin xyz="0 0 0.346" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="2.6" effort="25" velocity="3.0"/>
  </joint>

  <joint name="wam_joint_2" type="revolute">
    <parent link="wam_link_1"/>
    <child link="wam_link_2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="3.0"/>
  </joint>

  <joint name="wam_joint_3" type="revolute">
    <parent link="wam_link_2"/>
    <child link="wam_link_3"/>
    <origin xyz="0 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="2.8" effort="15" velocity="3.0"/>
  </joint>

  <joint name="wam_joint_4" type="revolute">
    <parent link="wam_link_3"/>
    <child link="wam_link_4"/>
    <origin xyz="0.045 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="3.1" effort="15" velocity="3.0"/>
  </joint>

  <joint name="wam_tool_joint" type="fixed">
    <parent link="wam_link_4"/>
    <child link="wam_tool"/>
    <origin xyz="-0.045 0 0.35" rpy="0 0 0"/>
  </joint>

  <transmission name="wam_transmission_1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wam_joint_1"/>
    <actuator name="wam_motor_1"/>
  </transmission>
  <transmission name="wam_transmission_2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wam_joint_2"/>
    <actuator name="wam_motor_2"/>
  </transmission>
  <transmission name="wam_transmission_3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wam_joint_3"/>
    <actuator name="wam_motor_3"/>
  </transmission>
  <transmission name="wam_transmission_4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wam_joint_4"/>
    <actuator name="wam_motor_4"/>
  </transmission>

  <drake:collision_filter_group name="wam_arm">
    <drake:member link="wam_base"/>
    <drake:member link="wam_link_1"/>
    <drake:member link="wam_link_2"/>
    <drake:member link="wam_link_3"/>
    <drake:member link="wam_link_4"/>
    <drake:ignored_collision_filter_group name="wam_arm"/>
  </drake:collision_filter_group>
</robot>

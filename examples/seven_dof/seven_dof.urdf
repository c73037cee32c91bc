<?xml version="1.0"?>
<!--
  A 7-joint arm for tpdrake's example (examples/seven_dof/README.md): an
  anthropomorphic shoulder-elbow-wrist arm of primitive shapes, sized and
  weighted like a light industrial arm. Written for the example; no real
  robot's numbers.

  Kinematics: every joint origin lies on the arm's axis, which points straight
  up at q = 0. Yaw joints (1, 3, 5, 7) turn about the links' z axis, pitch
  joints (2, 4, 6) about their y axis (positive q leans the arm towards +x):

    joint | axis | origin above the previous joint [m]
    1     | z    | 0.20  (top of the pedestal)
    2     | y    | 0.14  (the shoulder, 0.34 m above the base)
    3     | z    | 0     (upper-arm roll, at the shoulder)
    4     | y    | 0.40  (the elbow)
    5     | z    | 0     (forearm roll, at the elbow)
    6     | y    | 0.39  (the wrist)
    7     | z    | 0     (flange roll, at the wrist)
    tool  | -    | 0.15  (the tip frame, arm_tool)

  so the tool is 1.28 m above the base at q = 0.

  Links: cylinders along the arm's axis, spheres at the shoulder, elbow and
  wrist; each inertia is its solid shape's about its centre of mass. Masses
  4, 3, 3, 2, 2, 1.2, 0.5 kg (15.7 kg in all). The cylinders stop short of
  the joints' spheres, so links that are not neighbours touch only at
  extreme elbow and wrist bends (Drake filters collisions between a joint's
  parent and child links).

  Limits: positions about +-2.9 rad on the roll joints and +-2 rad on the
  pitch joints; velocities 1.7-3.1 rad/s; efforts 150, 150, 80, 80, 40, 20,
  20 N m; accelerations (drake:acceleration) 8, 8, 10, 10, 12, 15, 15
  rad/s^2; joint viscous damping 0.5, 0.5, 0.2, 0.2, 0.05, 0.05, 0.02
  N m s/rad.
-->
<robot name="seven_dof" xmlns:drake="http://drake.mit.edu">

  <material name="arm_grey">
    <color rgba="0.75 0.76 0.78 1"/>
  </material>
  <material name="arm_blue">
    <color rgba="0.2 0.35 0.6 1"/>
  </material>

  <!-- The pedestal; welded to the world by tpdrake (plant.base_position). -->
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.09" length="0.2"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.09" length="0.2"/></geometry>
    </collision>
  </link>

  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="4.0"/>
      <inertia ixx="0.0061" iyy="0.0061" izz="0.0098" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><cylinder radius="0.07" length="0.06"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.03"/>
      <geometry><cylinder radius="0.07" length="0.06"/></geometry>
    </collision>
  </link>

  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00675" iyy="0.00675" izz="0.00675" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.075"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
  </link>

  <link name="link_3">
    <inertial>
      <origin xyz="0 0 0.205"/>
      <mass value="3.0"/>
      <inertia ixx="0.0178937" iyy="0.0178937" izz="0.0045375" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.205"/>
      <geometry><cylinder radius="0.055" length="0.25"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.205"/>
      <geometry><cylinder radius="0.055" length="0.25"/></geometry>
    </collision>
  </link>

  <link name="link_4">
    <inertial>
      <origin xyz="0 0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00338" iyy="0.00338" izz="0.00338" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>

  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0.205"/>
      <mass value="2.0"/>
      <inertia ixx="0.0116667" iyy="0.0116667" izz="0.0025" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.205"/>
      <geometry><cylinder radius="0.05" length="0.25"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.205"/>
      <geometry><cylinder radius="0.05" length="0.25"/></geometry>
    </collision>
  </link>

  <link name="link_6">
    <inertial>
      <origin xyz="0 0 0.0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0012" iyy="0.0012" izz="0.0012" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>

  <link name="link_7">
    <inertial>
      <origin xyz="0 0 0.08"/>
      <mass value="0.5"/>
      <inertia ixx="0.000466667" iyy="0.000466667" izz="0.0004" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.08"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.08"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.7" effort="150" drake:acceleration="8"/>
    <dynamics damping="0.5"/>
  </joint>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.14"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.7" effort="150" drake:acceleration="8"/>
    <dynamics damping="0.5"/>
  </joint>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="80" drake:acceleration="10"/>
    <dynamics damping="0.2"/>
  </joint>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="2.2" effort="80" drake:acceleration="10"/>
    <dynamics damping="0.2"/>
  </joint>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.4" effort="40" drake:acceleration="12"/>
    <dynamics damping="0.05"/>
  </joint>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.39"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="3.1" effort="20" drake:acceleration="15"/>
    <dynamics damping="0.05"/>
  </joint>

  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="3.1" effort="20" drake:acceleration="15"/>
    <dynamics damping="0.02"/>
  </joint>

  <transmission type="SimpleTransmission" name="joint_1_drive">
    <actuator name="joint_1_motor"/>
    <joint name="joint_1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_2_drive">
    <actuator name="joint_2_motor"/>
    <joint name="joint_2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_3_drive">
    <actuator name="joint_3_motor"/>
    <joint name="joint_3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_4_drive">
    <actuator name="joint_4_motor"/>
    <joint name="joint_4"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_5_drive">
    <actuator name="joint_5_motor"/>
    <joint name="joint_5"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_6_drive">
    <actuator name="joint_6_motor"/>
    <joint name="joint_6"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <transmission type="SimpleTransmission" name="joint_7_drive">
    <actuator name="joint_7_motor"/>
    <joint name="joint_7"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <link name="arm_tool"/>
  <joint name="tool" type="fixed">
    <parent link="link_7"/>
    <child link="arm_tool"/>
    <origin xyz="0 0 0.15"/>
  </joint>
</robot>

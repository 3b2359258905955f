<?xml version="1.0"?>
<!-- stanford_arm: written by scenarios/arms/generate.py; do not edit by hand. -->
<!-- Stanford arm (V. Scheinman), 5 revolute joints and 1 prismatic (the boom, joint 3). -->
<!-- Kinematics: standard DH of P. Corke, Robotics Toolbox, mdl_stanford / Stanford.py (Stanford AIM-177, Fig. 2.3). -->
<!-- Masses, centres of mass, inertias: R. Paul, 'Robot manipulators: mathematics, programming and control', -->
<!-- MIT Press 1981, Tables 6.5 and 6.6, as tabulated in the toolbox. Centres of mass the toolbox gives as -->
<!-- 1.054, 6.447, 0.566 and 1.554 (metres there) lie outside an arm of about 1.3 m reach: they are read as -->
<!-- centimetres here (each marked below). Omitted: armature inertia Jm. effort = velocity = 0: not given. -->
<robot name="stanford_arm">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 -0.1105 0.39449999999999996" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="9.29"/>
      <inertia ixx="0.276" ixy="0.0" ixz="0.0" iyy="0.255" iyz="0.0" izz="0.071"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link2">
    <!-- centre of mass y = -1.054 in the toolbox: read as cm (1.054 m lies outside the arm) -->
    <inertial>
      <origin xyz="0.0 0.0 0.14346" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="5.01"/>
      <inertia ixx="0.108" ixy="0.0" ixz="0.0" iyy="0.018" iyz="0.0" izz="0.1"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.412" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link3">
    <!-- the boom; centre of mass z = -6.447 in the toolbox: read as cm; stroke 12 to 50 in -->
    <inertial>
      <origin xyz="0.0203 0.0 -0.06447" rpy="0.0 0.0 0.0"/>
      <mass value="4.25"/>
      <inertia ixx="2.51" ixy="0.0" ixz="0.0" iyy="2.51" iyz="0.0" izz="0.006"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 0.154" rpy="0.7853981633974483 1.5707963267948966 -0.7853981633974483"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.30479999999999996" upper="1.27" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 -0.05399999999999999 -0.092" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="1.08"/>
      <inertia ixx="0.002" ixy="0.0" ixz="0.0" iyy="0.001" iyz="0.0" izz="0.001"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link5">
    <!-- centre of mass y = 0.566 in the toolbox: read as cm; inertia of the toolbox's stanford.m table (0.003 0.003 0.0004), physical, where Stanford.py has 0.003 0.0004 0 -->
    <inertial>
      <origin xyz="0.0 -0.0029999999999999996 0.005659999999999999" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="0.63"/>
      <inertia ixx="0.003" ixy="0.0" ixz="0.0" iyy="0.003" iyz="0.0" izz="0.0004"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link6">
    <!-- centre of mass z = 1.554 in the toolbox: read as cm -->
    <inertial>
      <origin xyz="0.0 0.0 0.27854" rpy="0.0 0.0 0.0"/>
      <mass value="0.51"/>
      <inertia ixx="0.013" ixy="0.0" ixz="0.0" iyy="0.013" iyz="0.0" izz="0.0003"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool0_fixed" type="fixed">
    <parent link="link6"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.263" rpy="0.0 0.0 0.0"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- ur5e: written by scenarios/arms/generate.py; do not edit by hand. -->
<!-- UR5e (Universal Robots), 6 revolute joints. -->
<!-- Kinematics, masses, centres of mass: Universal Robots, 'DH parameters for calculations of kinematics and -->
<!-- dynamics', universal-robots.com, UR5e row (centres of mass in the DH link frames). -->
<!-- Inertia tensors (about the centres of mass, DH axes): Universal Robots ROS 2 description, -->
<!-- config/ur5e/physical_parameters.yaml. Limits: its config/ur5e/joint_limits.yaml (effort 150/150/150/28/28/28 -->
<!-- N m, velocity 180 deg/s, positions +-360 deg, the elbow +-180 deg). -->
<robot name="ur5e">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 -0.0019300000000000016 0.13689" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="3.761"/>
      <inertia ixx="0.0070021" ixy="7.3e-07" ixz="-1.053e-05" iyy="0.00648091" iyz="0.00049994" izz="0.00657286"/>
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
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.2125 0.0 0.11336" rpy="0.0 0.0 0.0"/>
      <mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-5.4e-05" ixz="5.63e-06" iyy="0.33388086" iyz="-1.81e-06" izz="0.33247207"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.1625" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="-0.2422 0.0 0.0265" rpy="0.0 0.0 0.0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-1.365e-05" ixz="0.00137272" iyy="0.07879254" iyz="-6.6e-06" izz="0.0784851"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="-0.425 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.141592653589793"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 -0.01634 0.1315" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00165491" ixy="-2.82e-06" ixz="-4.38e-06" iyy="0.00135962" iyz="0.00010157" izz="0.00126279"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.3922 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 0.01634 0.0979" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00135617" ixy="-2.74e-06" ixz="4.44e-06" iyy="0.00127827" iyz="-5.048e-05" izz="0.00096614"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.1333" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0 0.098441" rpy="0.0 0.0 0.0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="6e-08" ixz="-1.7e-07" iyy="0.00018908" iyz="-9.2e-07" izz="0.00025756"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0997" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool0_fixed" type="fixed">
    <parent link="link6"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0996" rpy="0.0 0.0 0.0"/>
  </joint>
</robot>

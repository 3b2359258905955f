<?xml version="1.0"?>
<!-- puma560: written by scenarios/arms/generate.py; do not edit by hand. -->
<!-- PUMA 560 (Unimation), 6 revolute joints. -->
<!-- Kinematics: standard DH of P. Corke, Robotics Toolbox, mdl_puma560 (a2 = 0.4318, a3 = 0.0203, d3 = 0.15005, d4 = 0.4318 m). -->
<!-- Inertial parameters: B. Armstrong, O. Khatib, J. Burdick, 'The explicit dynamic model and inertial -->
<!-- parameters of the PUMA 560 arm', IEEE ICRA 1986, as tabulated in mdl_puma560 (masses, centres of mass -->
<!-- in the DH link frames, principal inertias about the centres of mass). Joint ranges: qlim of mdl_puma560. -->
<!-- Omitted (URDF has no place for them): motor armature inertia and joint friction. -->
<!-- effort = velocity = 0: not given by the source; armcheck reads a non-positive value as no limit. -->
<robot name="puma560">
  <link name="base_link"/>
  <link name="link1">
    <!-- AKB give only Iyy = 0.35 kg m^2 (about the joint axis) for link 1; its other moments do not enter the dynamics (link 1 only turns about its axis) -->
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.35" iyz="0.0" izz="0.0"/>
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
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0.0 0.0 0.0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0.0" ixz="0.0" iyy="0.524" iyz="0.0" izz="0.539"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.07 0.16415" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0.0" ixz="0.0" iyy="0.086" iyz="0.0" izz="0.0125"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.0 0.45080000000000003" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0018"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0.0 0.15005" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" ixy="0.0" ixz="0.0" iyy="0.0004" iyz="0.0" izz="0.0003"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.4318" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0 0.032" rpy="0.0 0.0 0.0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" ixy="0.0" ixz="0.0" iyy="0.00015" iyz="0.0" izz="4e-05"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="0.0" velocity="0.0"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool0_fixed" type="fixed">
    <parent link="link6"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
</robot>

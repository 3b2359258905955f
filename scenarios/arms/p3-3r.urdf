<?xml version="1.0"?>
<!-- p3_3r: written by scenarios/arms/generate.py; do not edit by hand. -->
<!-- P3's planar 3R arm, as scenarios/p3-3r-circle.toml. -->
<robot name="p3_3r">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="1.04 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="9.013" ixy="0" ixz="0" iyy="9.013" iyz="0" izz="9.013"/>
    </inertial>
    <visual>
      <origin xyz="1.04 0 0"/>
      <geometry><box size="2.08 0.20800000000000002 0.20800000000000002"/></geometry>
    </visual>
  </link>
  <joint name="j1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="1.04 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="9.013" ixy="0" ixz="0" iyy="9.013" iyz="0" izz="9.013"/>
    </inertial>
    <visual>
      <origin xyz="1.04 0 0"/>
      <geometry><box size="2.08 0.20800000000000002 0.20800000000000002"/></geometry>
    </visual>
  </link>
  <joint name="j2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="2.08 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.215 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.077" ixy="0" ixz="0" iyy="0.077" iyz="0" izz="0.077"/>
    </inertial>
    <visual>
      <origin xyz="0.215 0 0"/>
      <geometry><box size="0.43 0.043000000000000003 0.043000000000000003"/></geometry>
    </visual>
  </link>
  <joint name="j3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="2.08 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.43 0 0"/>
  </joint>
</robot>

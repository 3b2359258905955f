<?xml version="1.0"?>
<!-- p1_2r: written by scenarios/arms/generate.py; do not edit by hand. -->
<!-- P1's planar 2R arm (thesis Table 3.1), as scenarios/p1-2r-three-points.toml. -->
<robot name="p1_2r">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="0.225" ixy="0" ixz="0" iyy="0.225" iyz="0" izz="0.225"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0"/>
      <geometry><box size="0.3 0.03 0.03"/></geometry>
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
      <origin xyz="0.16 0 0"/>
      <mass value="19.2"/>
      <inertia ixx="0.16" ixy="0" ixz="0" iyy="0.16" iyz="0" izz="0.16"/>
    </inertial>
    <visual>
      <origin xyz="0.16 0 0"/>
      <geometry><box size="0.32 0.032 0.032"/></geometry>
    </visual>
  </link>
  <joint name="j2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.32 0 0"/>
  </joint>
</robot>

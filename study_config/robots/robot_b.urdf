<?xml version="1.0"?>
<!-- Robot B: a planar 2-link arm (links 0.13 m and 0.07 m) moving in the base's x-y plane.
     The joint limits make the reachable region a crescent rather than a full disc. -->
<robot name="robot_b">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link1_blue"><color rgba="0.20 0.62 0.40 1"/></material>
  <material name="link2_orange"><color rgba="0.85 0.30 0.45 1"/></material>
  <material name="hand_dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.012"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.9" effort="5" velocity="2.0"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0.065 0 0.004" rpy="0 0 0"/>
      <geometry><box size="0.13 0.016 0.008"/></geometry>
      <material name="link1_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.004" rpy="0 0 0"/>
      <geometry><cylinder radius="0.011" length="0.010"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.13 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7" upper="0.3" effort="5" velocity="2.0"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0.035 0 0.012" rpy="0 0 0"/>
      <geometry><box size="0.07 0.012 0.008"/></geometry>
      <material name="link2_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.009" length="0.010"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="hand_joint" type="fixed">
    <parent link="link2"/>
    <child link="hand"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/>
  </joint>
  <link name="hand">
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="hand_dark"/>
    </visual>
  </link>
</robot>

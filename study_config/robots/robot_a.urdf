<?xml version="1.0"?>
<!-- Robot A: a planar 2-link arm (links 0.10 m and 0.10 m) moving in the base's x-y plane.
     The joint limits make the reachable region a crescent rather than a full disc. -->
<robot name="robot_a">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link1_blue"><color rgba="0.16 0.44 0.78 1"/></material>
  <material name="link2_orange"><color rgba="0.95 0.55 0.15 1"/></material>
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
    <limit lower="-0.2" upper="2.4" effort="5" velocity="2.0"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0.05 0 0.004" rpy="0 0 0"/>
      <geometry><box size="0.1 0.016 0.008"/></geometry>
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
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.45" upper="2.6" effort="5" velocity="2.0"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0.05 0 0.012" rpy="0 0 0"/>
      <geometry><box size="0.1 0.012 0.008"/></geometry>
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
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="hand">
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="hand_dark"/>
    </visual>
  </link>
</robot>

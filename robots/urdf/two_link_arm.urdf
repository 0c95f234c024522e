<?xml version="1.0"?>
<!--
  A planar two-link arm for tests: shoulder at z = 2 m, both joints continuous about +y, links
  hanging down at q = 0. Upper arm 0.5 m, 1 kg; forearm 0.5 m, 0.5 kg; capsules of radius 0.03
  (uniform rods: inertia m L² / 12 about the centre).
-->
<robot name="two_link_arm">
  <link name="base"/>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0208333" ixy="0" ixz="0" iyy="0.0208333" iyz="0" izz="0.00045"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.44"/></geometry>
    </collision>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0104167" ixy="0" ixz="0" iyy="0.0104167" iyz="0" izz="0.000225"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.44"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="5" velocity="100"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2" velocity="100"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
</robot>

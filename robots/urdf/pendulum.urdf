<?xml version="1.0"?>
<!--
  A simple pendulum for tests: a 1 kg ball of radius 0.05 m whose centre hangs 1 m below a pivot at
  z = 2 m, turning about +y (continuous joint `hinge`; q = 0 hanging straight down, a positive q
  turns the pole about +y by the right-hand rule, moving the bob towards −x). The ball's own inertia
  (2/5 m r² = 0.001) lengthens the small-angle period by 0.05% over the point-mass 2π√(L/g).
-->
<robot name="pendulum">
  <link name="base"/>
  <link name="pole">
    <inertial>
      <origin xyz="0 0 -1" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -1" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="hinge" type="continuous">
    <parent link="base"/>
    <child link="pole"/>
    <origin xyz="0 0 2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2" velocity="100"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
</robot>

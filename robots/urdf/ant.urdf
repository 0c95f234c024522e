<?xml version="1.0"?>
<!--
  Ant for the Rapier backend: the URDF twin of robots/mujoco/ant.xml, written by
  robots/urdf/generate.py. Load it with a floating base (mac_rapier::robots::ant_options()):
  qpos = [x, y, z, qw, qx, qy, qz, hip_1, ankle_1, ..., hip_4, ankle_4] as in MuJoCo.
  Capsules of radius 0.08, torso sphere of radius 0.25, density 5 (masses from the geometry).
  The leg bodies front_left_leg, front_right_leg, back_leg, right_back_leg are welded to the torso
  (fixed joints `*_weld`), carrying the `aux` capsules. Armature 1 and the gears (given here as
  `effort`) are set by the options.
-->
<robot name="ant">
  <link name="torso">
      <inertial>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <mass value="0.327249"/>
        <inertia ixx="0.00818123" ixy="0" ixz="0" iyy="0.00818123" iyz="0" izz="0.00818123"/>
      </inertial>
      <collision>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="0.25"/></geometry>
      </collision>
  </link>
  <link name="front_left_leg">
      <inertial>
        <origin xyz="0.1 0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="-0.000224762" ixz="-1.94634e-20" iyy="0.000343204" iyz="-1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="0.1 0.1 0" rpy="0 1.5708 0.785398"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="aux_1">
      <inertial>
        <origin xyz="0.1 0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="-0.000224762" ixz="-1.94634e-20" iyy="0.000343204" iyz="-1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="0.1 0.1 0" rpy="0 1.5708 0.785398"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="lower_leg_1">
      <inertial>
        <origin xyz="0.2 0.2 0" rpy="0 0 0"/>
        <mass value="0.0675922"/>
        <inertia ixx="0.00144211" ixy="-0.00123268" ixz="-1.06745e-19" iyy="0.00144211" iyz="-1.06745e-19" izz="0.00267479"/>
      </inertial>
      <collision>
        <origin xyz="0.2 0.2 0" rpy="0 1.5708 0.785398"/>
        <geometry><capsule radius="0.08" length="0.565685"/></geometry>
      </collision>
  </link>
  <link name="front_right_leg">
      <inertial>
        <origin xyz="-0.1 0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="0.000224762" ixz="1.94634e-20" iyy="0.000343204" iyz="-1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="-0.1 0.1 0" rpy="0 1.5708 2.35619"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="aux_2">
      <inertial>
        <origin xyz="-0.1 0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="0.000224762" ixz="1.94634e-20" iyy="0.000343204" iyz="-1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="-0.1 0.1 0" rpy="0 1.5708 2.35619"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="lower_leg_2">
      <inertial>
        <origin xyz="-0.2 0.2 0" rpy="0 0 0"/>
        <mass value="0.0675922"/>
        <inertia ixx="0.00144211" ixy="0.00123268" ixz="1.06745e-19" iyy="0.00144211" iyz="-1.06745e-19" izz="0.00267479"/>
      </inertial>
      <collision>
        <origin xyz="-0.2 0.2 0" rpy="0 1.5708 2.35619"/>
        <geometry><capsule radius="0.08" length="0.565685"/></geometry>
      </collision>
  </link>
  <link name="back_leg">
      <inertial>
        <origin xyz="-0.1 -0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="-0.000224762" ixz="1.94634e-20" iyy="0.000343204" iyz="1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="-0.1 -0.1 0" rpy="0 1.5708 -2.35619"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="aux_3">
      <inertial>
        <origin xyz="-0.1 -0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="-0.000224762" ixz="1.94634e-20" iyy="0.000343204" iyz="1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="-0.1 -0.1 0" rpy="0 1.5708 -2.35619"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="lower_leg_3">
      <inertial>
        <origin xyz="-0.2 -0.2 0" rpy="0 0 0"/>
        <mass value="0.0675922"/>
        <inertia ixx="0.00144211" ixy="-0.00123268" ixz="1.06745e-19" iyy="0.00144211" iyz="1.06745e-19" izz="0.00267479"/>
      </inertial>
      <collision>
        <origin xyz="-0.2 -0.2 0" rpy="0 1.5708 -2.35619"/>
        <geometry><capsule radius="0.08" length="0.565685"/></geometry>
      </collision>
  </link>
  <link name="right_back_leg">
      <inertial>
        <origin xyz="0.1 -0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="0.000224762" ixz="-1.94634e-20" iyy="0.000343204" iyz="1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="0.1 -0.1 0" rpy="0 1.5708 -0.785398"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="aux_4">
      <inertial>
        <origin xyz="0.1 -0.1 0" rpy="0 0 0"/>
        <mass value="0.0391578"/>
        <inertia ixx="0.000343204" ixy="0.000224762" ixz="-1.94634e-20" iyy="0.000343204" iyz="1.94634e-20" izz="0.000567966"/>
      </inertial>
      <collision>
        <origin xyz="0.1 -0.1 0" rpy="0 1.5708 -0.785398"/>
        <geometry><capsule radius="0.08" length="0.282843"/></geometry>
      </collision>
  </link>
  <link name="lower_leg_4">
      <inertial>
        <origin xyz="0.2 -0.2 0" rpy="0 0 0"/>
        <mass value="0.0675922"/>
        <inertia ixx="0.00144211" ixy="0.00123268" ixz="-1.06745e-19" iyy="0.00144211" iyz="1.06745e-19" izz="0.00267479"/>
      </inertial>
      <collision>
        <origin xyz="0.2 -0.2 0" rpy="0 1.5708 -0.785398"/>
        <geometry><capsule radius="0.08" length="0.565685"/></geometry>
      </collision>
  </link>
  <joint name="front_left_leg_weld" type="fixed">
    <parent link="torso"/>
    <child link="front_left_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_1" type="revolute">
    <parent link="front_left_leg"/>
    <child link="aux_1"/>
    <origin xyz="0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="ankle_1" type="revolute">
    <parent link="aux_1"/>
    <child link="lower_leg_1"/>
    <origin xyz="0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="-1 1 0"/>
    <limit lower="0.523599" upper="1.22173" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="front_right_leg_weld" type="fixed">
    <parent link="torso"/>
    <child link="front_right_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_2" type="revolute">
    <parent link="front_right_leg"/>
    <child link="aux_2"/>
    <origin xyz="-0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="ankle_2" type="revolute">
    <parent link="aux_2"/>
    <child link="lower_leg_2"/>
    <origin xyz="-0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="1 1 0"/>
    <limit lower="-1.22173" upper="-0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="back_leg_weld" type="fixed">
    <parent link="torso"/>
    <child link="back_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_3" type="revolute">
    <parent link="back_leg"/>
    <child link="aux_3"/>
    <origin xyz="-0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="ankle_3" type="revolute">
    <parent link="aux_3"/>
    <child link="lower_leg_3"/>
    <origin xyz="-0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="-1 1 0"/>
    <limit lower="-1.22173" upper="-0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="right_back_leg_weld" type="fixed">
    <parent link="torso"/>
    <child link="right_back_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_4" type="revolute">
    <parent link="right_back_leg"/>
    <child link="aux_4"/>
    <origin xyz="0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <joint name="ankle_4" type="revolute">
    <parent link="aux_4"/>
    <child link="lower_leg_4"/>
    <origin xyz="0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="1 1 0"/>
    <limit lower="0.523599" upper="1.22173" effort="150" velocity="100"/>
    <dynamics damping="1" friction="0"/>
  </joint>
</robot>

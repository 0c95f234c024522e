<?xml version="1.0"?>
<!--
  HalfCheetah for the Rapier backend: the URDF twin of robots/mujoco/half_cheetah.xml, written by
  robots/urdf/generate.py. Planar: a fixed `world` link, then the root chain prismatic `rootx`,
  prismatic `rootz` and continuous `rooty` (massless slider links), so that
  qpos = [rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot] as in MuJoCo.
  Capsules of radius 0.046; masses from the capsules at uniform density, 14 kg in total.
  Not expressible in URDF and set by mac_rapier::robots::half_cheetah_options(): joint stiffness,
  armature 0.1, gears (given here as `effort`), friction 0.4.
-->
<robot name="half_cheetah">
  <link name="world"/>
  <link name="rootx_slider"/>
  <link name="rootz_slider"/>
  <link name="torso">
      <inertial>
        <origin xyz="0.15239 0 0.0253983" rpy="0 0 0"/>
        <mass value="6.25021"/>
        <inertia ixx="0.0252623" ixy="0" ixz="-0.0792594" iyy="0.897118" iyz="0" izz="0.878354"/>
      </inertial>
      <collision>
        <origin xyz="0 0 0" rpy="0 1.5708 0"/>
        <geometry><capsule radius="0.046" length="1"/></geometry>
      </collision>
      <collision>
        <origin xyz="0.6 0 0.1" rpy="0 0.87 0"/>
        <geometry><capsule radius="0.046" length="0.3"/></geometry>
      </collision>
  </link>
  <link name="bthigh">
      <inertial>
        <origin xyz="0.1 0 -0.13" rpy="0 0 0"/>
        <mass value="1.54351"/>
        <inertia ixx="0.0111283" ixy="0" ixz="0.00738925" iyy="0.0168443" iyz="0" izz="0.00729202"/>
      </inertial>
      <collision>
        <origin xyz="0.1 0 -0.13" rpy="0 -3.8 0"/>
        <geometry><capsule radius="0.046" length="0.29"/></geometry>
      </collision>
  </link>
  <link name="bshin">
      <inertial>
        <origin xyz="-0.14 0 -0.07" rpy="0 0 0"/>
        <mass value="1.58745"/>
        <inertia ixx="0.00489251" ixy="0" ixz="-0.00661332" iyy="0.0182674" iyz="0" izz="0.0149974"/>
      </inertial>
      <collision>
        <origin xyz="-0.14 0 -0.07" rpy="0 -2.03 0"/>
        <geometry><capsule radius="0.046" length="0.3"/></geometry>
      </collision>
  </link>
  <link name="bfoot">
      <inertial>
        <origin xyz="0.03 0 -0.097" rpy="0 0 0"/>
        <mass value="1.0954"/>
        <inertia ixx="0.00597887" ixy="0" ixz="0.00134974" iyy="0.00635242" iyz="0" izz="0.00147546"/>
      </inertial>
      <collision>
        <origin xyz="0.03 0 -0.097" rpy="0 -0.27 0"/>
        <geometry><capsule radius="0.046" length="0.188"/></geometry>
      </collision>
  </link>
  <link name="fthigh">
      <inertial>
        <origin xyz="-0.07 0 -0.12" rpy="0 0 0"/>
        <mass value="1.43808"/>
        <inertia ixx="0.010709" ixy="0" ixz="-0.00529308" iyy="0.0137396" iyz="0" izz="0.00449508"/>
      </inertial>
      <collision>
        <origin xyz="-0.07 0 -0.12" rpy="0 0.52 0"/>
        <geometry><capsule radius="0.046" length="0.266"/></geometry>
      </collision>
  </link>
  <link name="fshin">
      <inertial>
        <origin xyz="0.065 0 -0.09" rpy="0 0 0"/>
        <mass value="1.20084"/>
        <inertia ixx="0.00598761" ixy="0" ixz="0.00326616" iyy="0.00822211" iyz="0" izz="0.00344797"/>
      </inertial>
      <collision>
        <origin xyz="0.065 0 -0.09" rpy="0 -0.6 0"/>
        <geometry><capsule radius="0.046" length="0.212"/></geometry>
      </collision>
  </link>
  <link name="ffoot">
      <inertial>
        <origin xyz="0.045 0 -0.07" rpy="0 0 0"/>
        <mass value="0.884519"/>
        <inertia ixx="0.00268414" ixy="0" ixz="0.00123509" iyy="0.00352911" iyz="0" izz="0.00172378"/>
      </inertial>
      <collision>
        <origin xyz="0.045 0 -0.07" rpy="0 -0.6 0"/>
        <geometry><capsule radius="0.046" length="0.14"/></geometry>
      </collision>
  </link>
  <joint name="rootx" type="prismatic">
    <parent link="world"/>
    <child link="rootx_slider"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="rootz" type="prismatic">
    <parent link="rootx_slider"/>
    <child link="rootz_slider"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="rooty" type="continuous">
    <parent link="rootz_slider"/>
    <child link="torso"/>
    <origin xyz="0 0 0.7" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="bthigh" type="revolute">
    <parent link="torso"/>
    <child link="bthigh"/>
    <origin xyz="-0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.52" upper="1.05" effort="120" velocity="100"/>
    <dynamics damping="6" friction="0"/>
  </joint>
  <joint name="bshin" type="revolute">
    <parent link="bthigh"/>
    <child link="bshin"/>
    <origin xyz="0.16 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.785" upper="0.785" effort="90" velocity="100"/>
    <dynamics damping="4.5" friction="0"/>
  </joint>
  <joint name="bfoot" type="revolute">
    <parent link="bshin"/>
    <child link="bfoot"/>
    <origin xyz="-0.28 0 -0.14" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.785" effort="60" velocity="100"/>
    <dynamics damping="3" friction="0"/>
  </joint>
  <joint name="fthigh" type="revolute">
    <parent link="torso"/>
    <child link="fthigh"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.7" effort="120" velocity="100"/>
    <dynamics damping="4.5" friction="0"/>
  </joint>
  <joint name="fshin" type="revolute">
    <parent link="fthigh"/>
    <child link="fshin"/>
    <origin xyz="-0.14 0 -0.24" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="0.87" effort="60" velocity="100"/>
    <dynamics damping="3" friction="0"/>
  </joint>
  <joint name="ffoot" type="revolute">
    <parent link="fshin"/>
    <child link="ffoot"/>
    <origin xyz="0.13 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="30" velocity="100"/>
    <dynamics damping="1.5" friction="0"/>
  </joint>
</robot>

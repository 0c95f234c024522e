<!--
  HalfCheetah on a pier: the HalfCheetah of half_cheetah.xml running over eight spring-mounted
  floating blocks ("moving ground"), after the model released with the MAC code (and Nagabandi et
  al.'s HalfCheetahBlocks). Written for mac-rl from the published numbers; see robots/README.md.

  The floor sits at z -0.1 and collides with nothing: the cheetah stands only on the blocks.
  Each block is a box on a vertical slide joint (range +-0.15 m, spring stiffness 150 N/m).
  The released file writes block mass 10 and settotalmass="14" for the whole model, which scales
  every mass by 14 / (21.18 + 80) = 0.138362: the cheetah weighs 2.93 kg and each block 1.384 kg.
  This file writes those effective values directly (settotalmass is deprecated in MuJoCo 3.17):
  cheetah geom density 138.36218, block mass 1.3836218. See robots/README.md.

  qpos (17): blockz_0 .. blockz_7, then rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot
  qvel (17): the same order
  ctrl (6):  bthigh, bshin, bfoot, fthigh, fshin, ffoot, each in [-1, 1]
-->
<mujoco model="half_cheetah_pier">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" gravity="0 0 -9.81"/>

  <default>
    <joint limited="true" damping="0.01" armature="0.1" stiffness="8"
           solreflimit="0.02 1" solimplimit="0 0.8 0.03"/>
    <geom contype="1" conaffinity="0" condim="3" friction="0.4 0.1 0.1"
          solimp="0 0.8 0.01" solref="0.02 1" density="138.36218" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="40 40 40" contype="0" conaffinity="0" rgba="0.09 0.67 0.99 1"/>

    <!-- Blocks come first so that their coordinates are qpos[0..8]. -->
    <body name="block_0" pos="-8 0 0.05">
      <joint name="blockz_0" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_0" type="box" size="5.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.60 0.40 1"/>
    </body>
    <body name="block_1" pos="0 0 0.05">
      <joint name="blockz_1" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_1" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.50 0.30 1"/>
    </body>
    <body name="block_2" pos="4 0 0.05">
      <joint name="blockz_2" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_2" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.40 0.05 1"/>
    </body>
    <body name="block_3" pos="8 0 0.05">
      <joint name="blockz_3" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_3" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.30 0.03 1"/>
    </body>
    <body name="block_4" pos="12 0 0.05">
      <joint name="blockz_4" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_4" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.20 0.01 1"/>
    </body>
    <body name="block_5" pos="16 0 0.05">
      <joint name="blockz_5" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_5" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.15 0.01 1"/>
    </body>
    <body name="block_6" pos="20 0 0.05">
      <joint name="blockz_6" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_6" type="box" size="1.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.10 0.00 1"/>
    </body>
    <body name="block_7" pos="42 0 0.05">
      <joint name="blockz_7" type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="150" springref="0"/>
      <geom name="block_7" type="box" size="19.999 0.99 0.05" mass="1.3836218" contype="1" conaffinity="1" condim="3" rgba="0.64 0.10 0.00 1"/>
    </body>

    <body name="torso" pos="0 0 1.0">
      <camera name="track" mode="trackcom" pos="0 -3 0.3" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0" armature="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0" armature="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" limited="false" damping="0" armature="0" stiffness="0"/>
      <geom name="torso" type="capsule" fromto="-0.5 0 0 0.5 0 0" size="0.046"/>
      <geom name="head" type="capsule" pos="0.6 0 0.1" axisangle="0 1 0 0.87" size="0.046 0.15"/>

      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" type="hinge" axis="0 1 0" range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" type="capsule" pos="0.1 0 -0.13" axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <joint name="bshin" type="hinge" axis="0 1 0" range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" type="capsule" pos="-0.14 0 -0.07" axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <joint name="bfoot" type="hinge" axis="0 1 0" range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" type="capsule" pos="0.03 0 -0.097" axisangle="0 1 0 -0.27" size="0.046 0.094"/>
          </body>
        </body>
      </body>

      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" type="hinge" axis="0 1 0" range="-1 0.7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" type="capsule" pos="-0.07 0 -0.12" axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <joint name="fshin" type="hinge" axis="0 1 0" range="-1.2 0.87" stiffness="120" damping="3"/>
          <geom name="fshin" type="capsule" pos="0.065 0 -0.09" axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <joint name="ffoot" type="hinge" axis="0 1 0" range="-0.5 0.5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" type="capsule" pos="0.045 0 -0.07" axisangle="0 1 0 -0.6" size="0.046 0.07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
</mujoco>

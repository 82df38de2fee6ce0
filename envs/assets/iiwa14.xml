<!--
  A KUKA LBR iiwa 14-like arm built from capsules (no meshes), for agrl's 7-DOF experiment.

  Kinematics follow the public iiwa 14 figures: 0.36 m base to joint 2, 0.42 m joint 2 to
  joint 4, 0.40 m joint 4 to joint 6, 0.126 m joint 6 to the flange ("ee" site); joint axes
  z, y, z, -y, z, y, z; joint limits +-170, +-120, +-170, +-120, +-170, +-120, +-175 degrees.
  Link masses are round numbers of the iiwa's order (17.5 kg moving): with the servo below
  they barely matter.

  The original experiment ran RobotDART's velocity servo, which tracks the commanded joint
  velocity and cancels gravity. Here that is a stiff velocity actuator per joint (ctrlrange =
  the iiwa velocity limits) with gravity switched off, so a zero command holds the pose. With
  kv = 1e6 the joint velocity reaches the command within one 0.01 s step, and the velocity an
  arm had moves its next pose by less than 1e-5 rad: the joint angles alone are the state.
  Constraints (contacts and joint-limit forces) are disabled: the environment enforces joint
  limits, the capsule and the orientation tolerance by rejecting steps, and without an active
  constraint solver one MuJoCo step depends on qpos, qvel and ctrl only.
-->
<mujoco model="iiwa14_capsules">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 0">
    <flag constraint="disable" contact="disable"/>
  </option>

  <default>
    <joint type="hinge" armature="0.1"/>
    <geom contype="0" conaffinity="0"/>
    <velocity kv="1000000"/>
    <default class="link">
      <geom type="capsule" size="0.06" rgba="1 0.45 0.05 1"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" width="256" height="256"
             rgb1="0.9 0.93 0.97" rgb2="0.6 0.68 0.78"/>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.76"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light pos="0.6 -1.2 2.5" dir="-0.2 0.4 -1"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.05" material="grid"/>
    <geom name="link0" class="link" fromto="0 0 0 0 0 0.1575" size="0.09" rgba="0.3 0.3 0.3 1"
          mass="5"/>
    <body name="link1" pos="0 0 0.1575" childclass="link">
      <joint name="j1" axis="0 0 1" range="-170 170"/>
      <geom fromto="0 0 0 0 0 0.2025" mass="4"/>
      <body name="link2" pos="0 0 0.2025">
        <joint name="j2" axis="0 1 0" range="-120 120"/>
        <geom fromto="0 0 0 0 0 0.2045" mass="4"/>
        <body name="link3" pos="0 0 0.2045">
          <joint name="j3" axis="0 0 1" range="-170 170"/>
          <geom fromto="0 0 0 0 0 0.2155" size="0.055" mass="3"/>
          <body name="link4" pos="0 0 0.2155">
            <joint name="j4" axis="0 -1 0" range="-120 120"/>
            <geom fromto="0 0 0 0 0 0.1845" size="0.055" mass="2.7"/>
            <body name="link5" pos="0 0 0.1845">
              <joint name="j5" axis="0 0 1" range="-170 170"/>
              <geom fromto="0 0 0 0 0 0.2155" size="0.05" mass="1.7"/>
              <body name="link6" pos="0 0 0.2155">
                <joint name="j6" axis="0 1 0" range="-120 120"/>
                <geom fromto="0 0 0 0 0 0.081" size="0.05" mass="1.8"/>
                <body name="link7" pos="0 0 0.081">
                  <joint name="j7" axis="0 0 1" range="-175 175"/>
                  <geom type="cylinder" fromto="0 0 0 0 0 0.045" size="0.04"
                        rgba="0.3 0.3 0.3 1" mass="0.3"/>
                  <site name="ee" pos="0 0 0.045" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="v1" joint="j1" ctrlrange="-1.48 1.48"/>
    <velocity name="v2" joint="j2" ctrlrange="-1.48 1.48"/>
    <velocity name="v3" joint="j3" ctrlrange="-1.75 1.75"/>
    <velocity name="v4" joint="j4" ctrlrange="-1.31 1.31"/>
    <velocity name="v5" joint="j5" ctrlrange="-2.27 2.27"/>
    <velocity name="v6" joint="j6" ctrlrange="-2.36 2.36"/>
    <velocity name="v7" joint="j7" ctrlrange="-2.36 2.36"/>
  </actuator>

  <sensor>
    <framepos name="ee_pos" objtype="site" objname="ee"/>
    <framequat name="ee_quat" objtype="site" objname="ee"/>
  </sensor>
</mujoco>

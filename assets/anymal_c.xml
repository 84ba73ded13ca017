<!--
  ANYmal C, mesh-free, written by warp_quad's tools/make_asset.py from the figures gathered in docs/ROBOT.md
  (ANYbotics anymal_c_simple_description: masses, centres of mass, inertias, kinematics and limits).
  13 bodies, 12 hinges; base-aligned body frames (HAA about x, HFE and KFE about y on every leg).
  Collision: trunk box + two side capsules, a capsule per thigh and shank, a sphere per foot.
-->
<mujoco model="anymal_c">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <default>
    <joint damping="0" armature="0" actuatorfrcrange="-80 80"/>
    <geom density="0" friction="1.0 0.005 0.0001" condim="3"/>
    <default class="foot">
      <geom friction="1.0 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.6">
      <freejoint name="root"/>
      <inertial pos="-0.01779 -0.00018 0.0085" mass="26.3732" fullinertia="0.216712 1.78516 1.8337 0.009224 0.058933 -0.000164"/>
      <geom name="base_box" type="box" size="0.5245 0.07 0.09" rgba="0.8 0.45 0.1 1"/>
      <geom name="base_capsule_left" type="capsule" size="0.09" fromto="-0.4345 0.07 0 0.4345 0.07 0" rgba="0.8 0.45 0.1 1"/>
      <geom name="base_capsule_right" type="capsule" size="0.09" fromto="-0.4345 -0.07 0 0.4345 -0.07 0" rgba="0.8 0.45 0.1 1"/>
      <body name="LF_HIP" pos="0.2999 0.104 0">
        <inertial pos="0.05666 0.01739 -0.00046" mass="2.781" fullinertia="0.003296 0.004938 0.005833 -4.5e-05 -9.8e-05 0.000136"/>
        <joint name="LF_HAA" axis="1 0 0" range="-0.72 0.49"/>
        <body name="LF_THIGH" pos="0.0599 0.08381 0">
          <inertial pos="-5e-05 0.03081 -0.2457" mass="3.071" fullinertia="0.029904 0.029564 0.004861 -4.4e-05 -9.4e-05 0.004142"/>
          <joint name="LF_HFE" axis="0 1 0" range="-9.42478 9.42478"/>
          <geom name="LF_THIGH_capsule" type="capsule" size="0.04" fromto="0 0.03 0 0 0.03 -0.285" rgba="0.15 0.15 0.15 1"/>
          <body name="LF_SHANK" pos="0 0.1003 -0.285">
            <inertial pos="0.06125 0.00546 -0.08066" mass="0.58842" fullinertia="0.00881 0.010161 0.00155 5.4e-05 0.001819 -2.3e-05"/>
            <joint name="LF_KFE" axis="0 1 0" range="-9.42478 9.42478"/>
            <geom name="LF_SHANK_capsule" type="capsule" size="0.02" fromto="0 0.013 0 0.08795 0.01305 -0.31547" rgba="0.6 0.6 0.6 1"/>
            <geom name="LF_FOOT" type="sphere" size="0.03" pos="0.08795 0.01305 -0.31547" rgba="0.1 0.1 0.1 1" class="foot"/>
          </body>
        </body>
      </body>
      <body name="RF_HIP" pos="0.2999 -0.104 0">
        <inertial pos="0.05676 -0.01739 -0.00046" mass="2.781" fullinertia="0.003296 0.00494 0.005835 -4.5e-05 0.0001 -0.000136"/>
        <joint name="RF_HAA" axis="1 0 0" range="-0.49 0.72"/>
        <body name="RF_THIGH" pos="0.0599 -0.08381 0">
          <inertial pos="5e-05 -0.03081 -0.2457" mass="3.071" fullinertia="0.029904 0.029564 0.004861 -4.4e-05 0.000115 -0.004142"/>
          <joint name="RF_HFE" axis="0 1 0" range="-9.42478 9.42478"/>
          <geom name="RF_THIGH_capsule" type="capsule" size="0.04" fromto="0 -0.03 0 0 -0.03 -0.285" rgba="0.15 0.15 0.15 1"/>
          <body name="RF_SHANK" pos="0 -0.1003 -0.285">
            <inertial pos="0.06125 -0.00546 -0.08066" mass="0.58842" fullinertia="0.00881 0.010161 0.00155 -5.4e-05 0.001819 2.3e-05"/>
            <joint name="RF_KFE" axis="0 1 0" range="-9.42478 9.42478"/>
            <geom name="RF_SHANK_capsule" type="capsule" size="0.02" fromto="0 -0.013 0 0.08795 -0.01305 -0.31547" rgba="0.6 0.6 0.6 1"/>
            <geom name="RF_FOOT" type="sphere" size="0.03" pos="0.08795 -0.01305 -0.31547" rgba="0.1 0.1 0.1 1" class="foot"/>
          </body>
        </body>
      </body>
      <body name="LH_HIP" pos="-0.2999 0.104 0">
        <inertial pos="-0.05676 0.01739 -0.00046" mass="2.781" fullinertia="0.003296 0.00494 0.005835 -4.5e-05 -0.0001 0.000136"/>
        <joint name="LH_HAA" axis="1 0 0" range="-0.72 0.49"/>
        <body name="LH_THIGH" pos="-0.0599 0.08381 0">
          <inertial pos="-5e-05 0.03081 -0.2457" mass="3.071" fullinertia="0.029904 0.029564 0.004861 -4.4e-05 -0.000115 0.004142"/>
          <joint name="LH_HFE" axis="0 1 0" range="-9.42478 9.42478"/>
          <geom name="LH_THIGH_capsule" type="capsule" size="0.04" fromto="0 0.03 0 0 0.03 -0.285" rgba="0.15 0.15 0.15 1"/>
          <body name="LH_SHANK" pos="0 0.1003 -0.285">
            <inertial pos="-0.06125 0.00546 -0.08066" mass="0.58842" fullinertia="0.00881 0.010161 0.00155 -5.4e-05 -0.001819 -2.3e-05"/>
            <joint name="LH_KFE" axis="0 1 0" range="-9.42478 9.42478"/>
            <geom name="LH_SHANK_capsule" type="capsule" size="0.02" fromto="0 0.013 0 -0.08795 0.01305 -0.31547" rgba="0.6 0.6 0.6 1"/>
            <geom name="LH_FOOT" type="sphere" size="0.03" pos="-0.08795 0.01305 -0.31547" rgba="0.1 0.1 0.1 1" class="foot"/>
          </body>
        </body>
      </body>
      <body name="RH_HIP" pos="-0.2999 -0.104 0">
        <inertial pos="-0.05666 -0.01739 -0.00046" mass="2.781" fullinertia="0.003296 0.004938 0.005833 -4.5e-05 9.8e-05 -0.000136"/>
        <joint name="RH_HAA" axis="1 0 0" range="-0.49 0.72"/>
        <body name="RH_THIGH" pos="-0.0599 -0.08381 0">
          <inertial pos="5e-05 -0.03081 -0.2457" mass="3.071" fullinertia="0.029904 0.029564 0.004861 -4.4e-05 9.4e-05 -0.004142"/>
          <joint name="RH_HFE" axis="0 1 0" range="-9.42478 9.42478"/>
          <geom name="RH_THIGH_capsule" type="capsule" size="0.04" fromto="0 -0.03 0 0 -0.03 -0.285" rgba="0.15 0.15 0.15 1"/>
          <body name="RH_SHANK" pos="0 -0.1003 -0.285">
            <inertial pos="-0.06125 -0.00546 -0.08066" mass="0.58842" fullinertia="0.00881 0.010161 0.00155 5.4e-05 -0.001819 2.3e-05"/>
            <joint name="RH_KFE" axis="0 1 0" range="-9.42478 9.42478"/>
            <geom name="RH_SHANK_capsule" type="capsule" size="0.02" fromto="0 -0.013 0 -0.08795 -0.01305 -0.31547" rgba="0.6 0.6 0.6 1"/>
            <geom name="RH_FOOT" type="sphere" size="0.03" pos="-0.08795 -0.01305 -0.31547" rgba="0.1 0.1 0.1 1" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="LF_THIGH"/>
    <exclude body1="base" body2="RF_THIGH"/>
    <exclude body1="base" body2="LH_THIGH"/>
    <exclude body1="base" body2="RH_THIGH"/>
  </contact>
  <actuator>
    <motor name="LF_HAA" joint="LF_HAA" ctrlrange="-80 80" gear="1"/>
    <motor name="LF_HFE" joint="LF_HFE" ctrlrange="-80 80" gear="1"/>
    <motor name="LF_KFE" joint="LF_KFE" ctrlrange="-80 80" gear="1"/>
    <motor name="RF_HAA" joint="RF_HAA" ctrlrange="-80 80" gear="1"/>
    <motor name="RF_HFE" joint="RF_HFE" ctrlrange="-80 80" gear="1"/>
    <motor name="RF_KFE" joint="RF_KFE" ctrlrange="-80 80" gear="1"/>
    <motor name="LH_HAA" joint="LH_HAA" ctrlrange="-80 80" gear="1"/>
    <motor name="LH_HFE" joint="LH_HFE" ctrlrange="-80 80" gear="1"/>
    <motor name="LH_KFE" joint="LH_KFE" ctrlrange="-80 80" gear="1"/>
    <motor name="RH_HAA" joint="RH_HAA" ctrlrange="-80 80" gear="1"/>
    <motor name="RH_HFE" joint="RH_HFE" ctrlrange="-80 80" gear="1"/>
    <motor name="RH_KFE" joint="RH_KFE" ctrlrange="-80 80" gear="1"/>
  </actuator>
</mujoco>

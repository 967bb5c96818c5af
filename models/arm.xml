<!--
  One follower of the paper (Sec. IV): a single-axis arm on a horizontal hinge.

    I θ̈ + Q θ̇ + M g K sin θ + f + c ξ − u = 0,   I = 10.5 kg·m², Q = 30.5 N·m·s/rad,
    M = 1 kg, K = 1.5 m, g = 9.8 m/s².

  The physics lives here, not in code: the link's centre of mass sits K = 1.5 m below the hinge
  (θ = 0 hangs straight down) with mass M = 1 kg; its own inertia about the hinge axis through the
  centre of mass is I − M K² = 10.5 − 2.25 = 8.25 kg·m², so the inertia about the hinge is 10.5.
  Joint damping Q = 30.5. The visible geoms have no mass and no contacts. The actuator is a plain
  motor: ctrl is the joint torque u [N·m] (gear 1, no limit).
-->
<mujoco model="arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.8" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 2">
      <geom name="base" type="box" size="0.2 0.2 0.1" rgba="0.35 0.35 0.4 1"/>
      <geom name="axle" type="cylinder" size="0.06 0.15" quat="0.7071068 0.7071068 0 0" rgba="0.2 0.2 0.2 1"/>
      <body name="link">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="30.5"/>
        <inertial pos="0 0 -1.5" mass="1" diaginertia="8.25 8.25 0.01"/>
        <geom name="link" type="capsule" fromto="0 0 0 0 0 -1.5" size="0.05" rgba="0.85 0.45 0.15 1"/>
        <geom name="tip" type="sphere" pos="0 0 -1.5" size="0.12" rgba="0.9 0.7 0.2 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="1"/>
  </actuator>
</mujoco>

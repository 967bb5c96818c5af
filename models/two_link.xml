<!--
  A two-link arm moving in a horizontal plane (hinge axes along z, so gravity exerts no torque),
  with only the shoulder actuated. The elbow is passive: a torsional spring (3 N·m/rad) and damper
  (0.4 N·m·s/rad) keep it near straight, and it swings as the shoulder accelerates — to the
  controller an unmodelled, configuration-dependent load.

    link 1: 0.6 m, 1.5 kg (uniform rod)   shoulder damping 2 N·m·s/rad
    link 2: 0.5 m, 1.0 kg (uniform rod)   elbow stiffness 3 N·m/rad, damping 0.4 N·m·s/rad

  Shoulder inertia with the elbow straight: 1.5·0.6²/3 + 1.0·(0.85² + 0.5²/12) ≈ 0.923 kg·m²
  (Plant.inertia() reads it back from MuJoCo's mass matrix). The motor is a plain torque motor,
  gear 1, ctrlrange ±40 N·m. The <option> block equals models/arm.xml's.
-->
<mujoco model="two_link">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.8" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 1">
      <geom name="base" type="cylinder" size="0.1 0.05" rgba="0.35 0.35 0.4 1"/>
      <body name="upper">
        <joint name="shoulder" type="hinge" axis="0 0 1" damping="2"/>
        <inertial pos="0.3 0 0" mass="1.5" diaginertia="0.001 0.045 0.045"/>
        <geom name="upper" type="capsule" fromto="0 0 0 0.6 0 0" size="0.04" rgba="0.85 0.45 0.15 1"/>
        <body name="fore" pos="0.6 0 0">
          <joint name="elbow" type="hinge" axis="0 0 1" stiffness="3" damping="0.4"/>
          <inertial pos="0.25 0 0" mass="1" diaginertia="0.001 0.0208333 0.0208333"/>
          <geom name="elbow" type="sphere" size="0.06" rgba="0.2 0.2 0.2 1"/>
          <geom name="fore" type="capsule" fromto="0 0 0 0.5 0 0" size="0.035" rgba="0.9 0.7 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1" ctrlrange="-40 40"/>
  </actuator>
</mujoco>

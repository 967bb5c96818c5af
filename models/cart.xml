<!--
  A cart on a horizontal rail, held by a spring and a damper: one slide joint (y is metres).

    m ÿ + c ẏ + k y = F,   m = 2 kg, c = 8 N·s/m, k = 20 N/m   (ω_n = √(k/m) ≈ 3.16 rad/s, ζ ≈ 0.63)

  The motor pushes along the rail through gear 10: ctrl ∈ [-5, 5] (ctrlrange, clipped by MuJoCo)
  becomes F = 10 · ctrl ∈ [-50, 50] N. The controller commands F; Plant.command divides by the gear
  and MuJoCo clips, so large transients saturate (reported as saturated_time in summary.json).
  Gravity acts across the rail (no effect on the slide). The <option> block equals models/arm.xml's,
  so carts and arms can share one scene (scene.models). Visible geoms have no mass, no contacts.
-->
<mujoco model="cart">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.8" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <body name="rail" pos="0 0 1">
      <geom name="rail" type="box" size="1.5 0.04 0.02" rgba="0.35 0.35 0.4 1"/>
      <geom name="anchor" type="box" pos="-1.5 0 0.1" size="0.03 0.1 0.12" rgba="0.2 0.2 0.2 1"/>
      <body name="cart">
        <joint name="slider" type="slide" axis="1 0 0" stiffness="20" damping="8"/>
        <inertial pos="0 0 0.1" mass="2" diaginertia="0.02 0.02 0.02"/>
        <geom name="cart" type="box" pos="0 0 0.1" size="0.15 0.1 0.08" rgba="0.15 0.45 0.85 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="10" ctrlrange="-5 5"/>
  </actuator>
</mujoco>

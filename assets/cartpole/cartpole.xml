<!-- Cart-pole written for coordex: a 1 kg cart on a rail and a 1 m, 0.1 kg pole on a hinge. -->
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <geom name="rail" type="capsule" fromto="-3 0 1 3 0 1" size="0.02" contype="0" conaffinity="0" rgba="0.4 0.4 0.4 1"/>
    <body name="cart" pos="0 0 1">
      <joint name="slider" type="slide" axis="1 0 0" range="-3 3" damping="0.1"/>
      <geom name="cart" type="box" size="0.2 0.15 0.1" mass="1" contype="0" conaffinity="0" rgba="0.2 0.5 0.8 1"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.002"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.03" mass="0.1" contype="0" conaffinity="0" rgba="0.9 0.6 0.2 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>

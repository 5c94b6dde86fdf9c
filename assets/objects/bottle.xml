<!-- Bottle for WalkGrab: a 6.5 cm x 22 cm cylinder of 0.35 kg on a free joint (origin at its centre). -->
<mujoco model="bottle">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="body">
      <freejoint name="root"/>
      <geom name="collision" type="cylinder" size="0.0325 0.11" mass="0.35" friction="1.0 0.01 0.0001"
        rgba="0.3 0.6 0.9 1"/>
      <!-- A cap drawn only for looks: it shows which end is up in renders and has no mass or contacts. -->
      <geom name="cap" type="cylinder" size="0.015 0.008" pos="0 0 0.118" contype="0" conaffinity="0" mass="0"
        rgba="0.95 0.95 0.95 1"/>
      <site name="center" pos="0 0 0" size="0.005" rgba="1 0 0 1" group="5"/>
      <site name="bottom" pos="0 0 -0.11" size="0.005" rgba="1 0 0 1" group="5"/>
    </body>
  </worldbody>
</mujoco>

<!-- Cube for WalkPickTurn: 5.5 cm, 0.15 kg on a free joint (origin at its centre). -->
<mujoco model="cube">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="body">
      <freejoint name="root"/>
      <geom name="collision" type="box" size="0.0275 0.0275 0.0275" mass="0.15" friction="1.0 0.01 0.0001"
        rgba="0.85 0.2 0.15 1"/>
      <site name="center" pos="0 0 0" size="0.005" rgba="1 0 0 1" group="5"/>
    </body>
  </worldbody>
</mujoco>

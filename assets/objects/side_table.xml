<!-- Side table for WalkGrab: a 0.40 x 0.40 m top at 0.65 m on four legs; fixed (origin on the floor under the
     top's centre). -->
<mujoco model="side_table">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="leg">
      <geom type="box" size="0.02 0.02 0.3125" rgba="0.45 0.3 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <body name="table">
      <geom name="top" type="box" size="0.2 0.2 0.0125" pos="0 0 0.6375" rgba="0.6 0.42 0.28 1"/>
      <geom name="leg_fl" class="leg" pos="0.17 0.17 0.3125"/>
      <geom name="leg_fr" class="leg" pos="0.17 -0.17 0.3125"/>
      <geom name="leg_bl" class="leg" pos="-0.17 0.17 0.3125"/>
      <geom name="leg_br" class="leg" pos="-0.17 -0.17 0.3125"/>
      <site name="top_center" pos="0 0 0.65" size="0.005" rgba="1 0 0 1" group="5"/>
    </body>
  </worldbody>
</mujoco>

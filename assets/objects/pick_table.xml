<!-- Pick table for WalkPickTurn: a 0.50 x 0.80 m top at 0.60 m on four legs; fixed (origin on the floor under
     the top's centre). -->
<mujoco model="pick_table">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="leg">
      <geom type="box" size="0.025 0.025 0.2875" rgba="0.4 0.4 0.42 1"/>
    </default>
  </default>
  <worldbody>
    <body name="table">
      <geom name="top" type="box" size="0.25 0.4 0.0125" pos="0 0 0.5875" rgba="0.75 0.72 0.65 1"/>
      <geom name="leg_fl" class="leg" pos="0.21 0.36 0.2875"/>
      <geom name="leg_fr" class="leg" pos="0.21 -0.36 0.2875"/>
      <geom name="leg_bl" class="leg" pos="-0.21 0.36 0.2875"/>
      <geom name="leg_br" class="leg" pos="-0.21 -0.36 0.2875"/>
      <site name="top_center" pos="0 0 0.6" size="0.005" rgba="1 0 0 1" group="5"/>
    </body>
  </worldbody>
</mujoco>

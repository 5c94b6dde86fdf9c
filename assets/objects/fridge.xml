<!-- Compact fridge for OpenFridge: a fixed 0.60 x 0.60 x 1.30 m cabinet and a 5 kg door on a vertical hinge at
     its left front edge (seen from the front), with a vertical bar handle near the right edge.
     Frame: origin on the floor under the cabinet's centre; the door faces -x, so a robot at smaller x looking
     along +x faces it. The hinge angle is 0 closed and grows as the door opens, up to 110 degrees. -->
<mujoco model="fridge">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="cabinet">
      <geom name="cabinet" type="box" size="0.3 0.3 0.65" pos="0 0 0.65" rgba="0.92 0.93 0.95 1"/>
      <!-- Inside wall drawn only for looks (slightly proud of the front), so the opening reads as a cavity. -->
      <geom name="liner" type="box" size="0.001 0.26 0.6" pos="-0.3 0 0.65" contype="0" conaffinity="0"
        rgba="0.55 0.6 0.65 1"/>
      <site name="front_center" pos="-0.3 0 0.65" size="0.005" rgba="1 0 0 1" group="5"/>
      <!-- Hinge axis on the door's back face at the cabinet's +y front edge; the door hangs 5 mm in front. -->
      <body name="door" pos="-0.305 0.3 0.65">
        <!-- Axis -z: a positive angle swings the free edge out toward -x. Damping and dry friction make the door
             swing like a real one and stay where it is left; the weak spring is a closing tendency smaller than the
             friction (0.5 N m/rad x 1.92 rad < 1.5 N m), so it never closes the door on its own. -->
        <joint name="hinge" type="hinge" axis="0 0 -1" range="0 1.9199" damping="2.0" frictionloss="1.5"
          stiffness="0.5" springref="0" armature="0.01"/>
        <geom name="panel" type="box" size="0.02 0.29 0.63" pos="-0.02 -0.29 0" mass="5.0"
          rgba="0.82 0.85 0.88 1"/>
        <geom name="standoff_top" type="box" size="0.0325 0.01 0.01" pos="-0.0725 -0.53 0.38" mass="0.05"
          rgba="0.3 0.3 0.32 1"/>
        <geom name="standoff_bottom" type="box" size="0.0325 0.01 0.01" pos="-0.0725 -0.53 0.12" mass="0.05"
          rgba="0.3 0.3 0.32 1"/>
        <!-- 3 cm bar, 30 cm long, with 5 cm of clear space between it and the door: room for the fingers of a
             hook grip to pass behind it (with 3.5 cm they cleared bar and door by 4 mm at best). -->
        <geom name="handle" type="capsule" size="0.015" fromto="-0.105 -0.53 0.1 -0.105 -0.53 0.4" mass="0.2"
          rgba="0.3 0.3 0.32 1"/>
        <site name="handle_grasp" pos="-0.105 -0.53 0.25" size="0.01" rgba="1 0 0 1" group="5"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- The cabinet is welded to the world, so MuJoCo's parent-child filter does not cover this pair. -->
    <exclude body1="cabinet" body2="door"/>
  </contact>
</mujoco>

<mujoco>
  <!-- Fixture: a housing on the counter with a drawer (slide) below and a hinged door above.
       Opening faces -x (towards the user). Local frame: the housing's floor centre. -->
  <worldbody>
    <body name="unit" pos="0.67 0.45 0.9">
      <geom name="unit_back" type="box" pos="0.115 0 0.2" size="0.005 0.2 0.2" material="wood"/>
      <geom name="unit_left" type="box" pos="0 0.195 0.2" size="0.12 0.005 0.2" material="wood"/>
      <geom name="unit_right" type="box" pos="0 -0.195 0.2" size="0.12 0.005 0.2" material="wood"/>
      <geom name="unit_top" type="box" pos="0 0 0.395" size="0.12 0.2 0.005" material="wood"/>
      <geom name="unit_shelf" type="box" pos="0 0 0.135" size="0.12 0.19 0.005" material="wood"/>
      <body name="drawer" pos="0 0 0.01">
        <!-- damping 12 N s/m and frictionloss 1 N: a drawer that a touch sends sliding on (it
             ran 2 cm after a tap with damping 4) chatters ahead of a pushing hand. -->
        <joint name="drawer_slide" type="slide" axis="1 0 0" range="-0.18 0" damping="12"
               frictionloss="1" solreflimit="0.004 1"/>
        <geom name="drawer_bottom" type="box" pos="0 0 0.004" size="0.11 0.185 0.004"
              material="wood" mass="0.4"/>
        <geom name="drawer_front" type="box" pos="-0.115 0 0.055" size="0.005 0.189 0.055"
              material="wood" mass="0.2"/>
        <geom name="drawer_back" type="box" pos="0.105 0 0.04" size="0.005 0.185 0.04"
              material="wood" mass="0.1"/>
        <geom name="drawer_left" type="box" pos="0 0.18 0.04" size="0.11 0.005 0.04"
              material="wood" mass="0.1"/>
        <geom name="drawer_right" type="box" pos="0 -0.18 0.04" size="0.11 0.005 0.04"
              material="wood" mass="0.1"/>
        <geom name="drawer_handle" type="capsule" fromto="-0.15 -0.08 0.06 -0.15 0.08 0.06"
              size="0.008" material="metal" mass="0.05"/>
        <site name="drawer_grip" pos="-0.15 0 0.06" size="0.005"/>
      </body>
      <body name="door" pos="-0.128 -0.19 0.268">
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.9" damping="0.6"
               frictionloss="0.02" solreflimit="0.004 1"/>
        <geom name="door_leaf" type="box" pos="0 0.19 0" size="0.005 0.188 0.125" material="wood"
              mass="0.8"/>
        <geom name="door_handle" type="capsule" fromto="-0.025 0.34 -0.05 -0.025 0.34 0.05"
              size="0.008" material="metal" mass="0.05"/>
        <site name="door_grip" pos="-0.025 0.34 0" size="0.005"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="unit" body2="drawer"/>
    <exclude body1="unit" body2="door"/>
  </contact>
</mujoco>

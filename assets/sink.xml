<mujoco>
  <!-- Fixture: a shallow sink basin on the counter with a tap. Local frame: the basin floor. -->
  <worldbody>
    <body name="sink" pos="0.25 0.55 0.9">
      <!-- The wet basin floor is slippery (its low friction wins by priority): a plate in it
           slides about under a scrubbing sponge. -->
      <geom name="sink_floor" type="box" pos="0 0 0.003" size="0.12 0.15 0.003" material="metal"
            friction="0.1 0.005 0.0001" priority="1"/>
      <geom name="sink_wall_n" type="box" pos="0.115 0 0.03" size="0.005 0.15 0.03"
            material="metal"/>
      <geom name="sink_wall_s" type="box" pos="-0.115 0 0.03" size="0.005 0.15 0.03"
            material="metal"/>
      <geom name="sink_wall_e" type="box" pos="0 0.145 0.03" size="0.11 0.005 0.03"
            material="metal"/>
      <geom name="sink_wall_w" type="box" pos="0 -0.145 0.03" size="0.11 0.005 0.03"
            material="metal"/>
      <!-- The tap stands at the basin's +y end: behind it (+x) it stood in the cupboard door's
           swing and stopped the door at 0.3-0.4 rad. -->
      <geom name="tap_pipe" type="capsule" fromto="0 0.17 0 0 0.17 0.22" size="0.012"
            material="metal"/>
      <geom name="tap_spout" type="capsule" fromto="0 0.17 0.22 0 0.08 0.2" size="0.01"
            material="metal"/>
    </body>
  </worldbody>
</mujoco>

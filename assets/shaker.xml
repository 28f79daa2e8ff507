<mujoco>
  <!-- Tool: a salt shaker. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="shaker" pos="0 0.42 0.945">
      <freejoint name="shaker_free"/>
      <geom name="shaker_body" class="active" type="cylinder" size="0.02 0.04" material="ceramic" mass="0.08"/>
      <geom name="shaker_cap" class="active" type="cylinder" pos="0 0 0.045" size="0.02 0.006" material="metal"
            mass="0.01"/>
      <site name="shaker_tip" pos="0 0 0.051" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

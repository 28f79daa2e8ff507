<mujoco>
  <!-- Tool: a (stiff) sponge for wiping and washing; wet, so it slides (its low friction wins
       over the other geom's by priority) and does not drag the plate it wipes. Origin: the grasp
       point; long axis +x. -->
  <worldbody>
    <body name="sponge" pos="0.05 0.55 0.918">
      <freejoint name="sponge_free"/>
      <geom name="sponge_body" class="active" type="box" size="0.045 0.03 0.018" material="sponge" mass="0.03"
            friction="0.2 0.02 0.002" priority="1"/>
      <site name="sponge_tip" pos="0 0 -0.018" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

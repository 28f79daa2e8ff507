<mujoco>
  <!-- Tool or item: a cup, held from above around its body. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="cup" pos="0 0.3 0.945">
      <freejoint name="cup_free"/>
      <geom name="cup_body" class="active" type="cylinder" size="0.034 0.045" material="ceramic" mass="0.15"/>
      <geom name="cup_handle" class="active" type="box" pos="0.042 0 0" size="0.01 0.004 0.02"
            material="ceramic" mass="0.01"/>
      <site name="cup_tip" pos="0 0 -0.045" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

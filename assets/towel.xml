<mujoco>
  <!-- Tool or item: a folded towel with soft contact: things sink into it. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="towel" pos="0 0.68 0.912">
      <freejoint name="towel_free"/>
      <geom name="towel_body" class="active" type="box" size="0.08 0.055 0.012" material="cloth" mass="0.08"
            solref="0.06 1" solimp="0.3 0.95 0.03"/>
      <site name="towel_tip" pos="0 0 -0.012" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

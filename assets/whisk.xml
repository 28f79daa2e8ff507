<mujoco>
  <!-- Tool: a whisk; its head beats soft or fluid contents. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="whisk" pos="0 -0.4 0.921">
      <freejoint name="whisk_free"/>
      <geom name="whisk_handle" class="active" type="box" pos="0.005 0 0" size="0.055 0.01 0.008"
            material="handle" mass="0.04"/>
      <geom name="whisk_head" class="active" type="ellipsoid" pos="0.11 0 0" size="0.05 0.02 0.02"
            material="metal" mass="0.03"/>
      <site name="whisk_tip" pos="0.14 0 0" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

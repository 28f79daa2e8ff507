<mujoco>
  <!-- Tool: a spoon; its bowl dips into soft or fluid contents. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="spoon" pos="0 -0.5 0.912">
      <freejoint name="spoon_free"/>
      <geom name="spoon_handle" class="active" type="box" pos="0.02 0 0" size="0.07 0.007 0.003"
            material="metal" mass="0.03"/>
      <geom name="spoon_bowl" class="active" type="ellipsoid" pos="0.12 0 -0.004" size="0.025 0.017 0.007"
            material="metal" mass="0.02"/>
      <site name="spoon_tip" pos="0.12 0 -0.011" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

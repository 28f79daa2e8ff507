<mujoco>
  <!-- Tool: a kitchen knife; the blade passes through cuttable items (collision bit 4). Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="knife" pos="0 -0.7 0.9125" quat="0.7071068 0.7071068 0 0">
      <freejoint name="knife_free"/>
      <geom name="knife_handle" class="active" type="capsule" fromto="-0.05 0 0 0.04 0 0" size="0.012"
            material="handle" mass="0.06"/>
      <geom name="knife_blade" type="box" pos="0.13 0 -0.011" size="0.085 0.0012 0.017"
            material="metal" mass="0.05" contype="4" conaffinity="61"/>
      <site name="knife_tip" pos="0.13 0 -0.028" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

<mujoco>
  <!-- Tool: a turner (spatula) with a flat blade for flipping. Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="turner" pos="0 -0.6 0.915">
      <freejoint name="turner_free"/>
      <geom name="turner_handle" class="active" type="capsule" fromto="-0.05 0 0 0.06 0 -0.01" size="0.011"
            material="handle" mass="0.05"/>
      <geom name="turner_blade" class="active" type="box" pos="0.125 0 -0.012" size="0.05 0.04 0.002"
            material="metal" mass="0.05"/>
      <site name="turner_tip" pos="0.17 0 -0.014" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

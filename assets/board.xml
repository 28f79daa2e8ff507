<mujoco>
  <!-- Fixture: a cutting board; the loaf lies on it with the cut end over its -y edge. -->
  <worldbody>
    <body name="board" pos="0.17 -0.05 0.9">
      <geom name="board_top" type="box" pos="0 0 0.01" size="0.12 0.18 0.01" material="board"/>
    </body>
  </worldbody>
</mujoco>

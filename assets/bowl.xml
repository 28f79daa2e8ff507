<mujoco>
  <!-- Item: a heavy square bowl with soft contents (a region the spoon enters). -->
  <worldbody>
    <body name="bowl" pos="0.42 0.22 0.9">
      <freejoint name="bowl_free"/>
      <geom name="bowl_bottom" type="box" pos="0 0 0.004" size="0.07 0.07 0.004"
            material="ceramic" mass="1.2"/>
      <geom name="bowl_wall_n" type="box" pos="0.066 0 0.035" size="0.004 0.07 0.035"
            material="ceramic" contype="8" conaffinity="8" mass="0.2"/>
      <geom name="bowl_wall_s" type="box" pos="-0.066 0 0.035" size="0.004 0.07 0.035"
            material="ceramic" contype="8" conaffinity="8" mass="0.2"/>
      <geom name="bowl_wall_e" type="box" pos="0 0.066 0.035" size="0.062 0.004 0.035"
            material="ceramic" contype="8" conaffinity="8" mass="0.2"/>
      <geom name="bowl_wall_w" type="box" pos="0 -0.066 0.035" size="0.062 0.004 0.035"
            material="ceramic" contype="8" conaffinity="8" mass="0.2"/>
      <geom name="bowl_contents" type="box" pos="0 0 0.028" size="0.061 0.061 0.02"
            material="contents" class="visual"/>
      <site name="bowl_tip" pos="0 0 0.048" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

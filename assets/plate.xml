<mujoco>
  <!-- Item: a plate. -->
  <worldbody>
    <body name="plate" pos="0.42 0 0.904">
      <freejoint name="plate_free"/>
      <geom name="plate_body" type="cylinder" size="0.09 0.004" material="ceramic" mass="0.3"/>
    </body>
  </worldbody>
</mujoco>

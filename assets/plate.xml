<mujoco>
  <!-- Item: a plate, 12 cm or more from the cutting board (placements are jittered by 1.5 cm)
       so a fist fits between them to push it. -->
  <worldbody>
    <body name="plate" pos="0.44 0 0.904">
      <freejoint name="plate_free"/>
      <geom name="plate_body" type="cylinder" size="0.09 0.004" material="ceramic" mass="0.3"/>
    </body>
  </worldbody>
</mujoco>

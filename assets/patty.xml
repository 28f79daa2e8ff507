<mujoco>
  <!-- Item: a patty; rigid to the hand and turner, the knife blade enters it. A flat disc
       (cylinder) whose rim bulges 3 mm further round its middle (a flat ellipsoid): it lies
       flat on either face, and on its rim it cannot stand, as a real patty cannot. A raw patty is sticky (friction 2.5), so it
       rides a tilted turner's blade to about 70 degrees before it slides. -->
  <worldbody>
    <body name="patty" pos="0.42 -0.35 0.907">
      <freejoint name="patty_free"/>
      <geom name="patty_body" type="cylinder" size="0.042 0.007" material="patty" mass="0.09"
            contype="2" conaffinity="1" friction="2.5"/>
      <geom name="patty_rim" type="ellipsoid" size="0.045 0.045 0.007" material="patty"
            mass="0.01" contype="2" conaffinity="1" friction="2.5"/>
    </body>
  </worldbody>
</mujoco>

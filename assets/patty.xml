<mujoco>
  <!-- Item: a patty; rigid to the hand and turner, the knife blade enters it. -->
  <worldbody>
    <body name="patty" pos="0.42 -0.35 0.907">
      <freejoint name="patty_free"/>
      <geom name="patty_body" type="cylinder" size="0.045 0.007" material="patty" mass="0.1"
            contype="2" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>

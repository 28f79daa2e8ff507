<mujoco>
  <!-- Tool or item: a folded towel. Its cloth (bit 32) meets only the hand and tools, with soft
       contact, so they sink into it; a thin rigid core (hidden) in its middle rests on the
       counter and slides on it (lower friction by priority), so a hand rubbing the towel pushes
       it about, and a held towel meets what it dries with its soft cloth before its core. The
       cloth's friction (0.5, by priority over what it touches: cotton on glaze or skin) lets a
       towel rubbed across a cup's top slide over it: at 1, the rub tipped and dragged the cup
       2-9 cm and toppled the shaker (measured).
       Origin: the grasp point; long axis +x. -->
  <worldbody>
    <body name="towel" pos="0 0.68 0.901">
      <freejoint name="towel_free"/>
      <geom name="towel_body" type="box" size="0.08 0.055 0.012" material="cloth" mass="0.07"
            contype="32" conaffinity="32" solref="0.06 1" solimp="0.3 0.95 0.03"
            friction="0.5" priority="2"/>
      <geom name="towel_base" type="box" pos="0 0 0" size="0.079 0.054 0.001" mass="0.01"
            group="3" rgba="0 0 0 0" friction="0.2 0.005 0.0001" priority="1"/>
      <site name="towel_tip" pos="0 0 -0.012" size="0.003"/>
    </body>
  </worldbody>
</mujoco>

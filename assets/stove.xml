<mujoco>
  <!-- Fixture: a burner on the counter and a control panel with two damped knobs (each with a
       pointer the hand can push) and two spring-loaded push buttons.
       Local frame: the panel centre. -->
  <worldbody>
    <body name="stove" pos="0.62 -0.35 0.95">
      <geom name="stove_panel" type="box" size="0.03 0.15 0.05" material="metal"/>
      <geom name="burner" type="cylinder" pos="-0.22 0 -0.0495" size="0.08 0.0005"
            material="burner" class="visual"/>
      <body name="knob" pos="-0.03 -0.06 0.01">
        <joint name="knob_hinge" type="hinge" axis="-1 0 0" damping="0.01" frictionloss="0.002"/>
        <geom name="knob_cap" type="cylinder" pos="-0.012 0 0" size="0.022 0.012"
              zaxis="1 0 0" material="black" mass="0.03"/>
        <geom name="knob_pointer" type="box" pos="-0.028 0 0.014" size="0.006 0.004 0.014"
              material="red" mass="0.005"/>
        <site name="knob_grip" pos="-0.03 0 0" size="0.005"/>
      </body>
      <body name="knob_2" pos="-0.03 0.12 0.01">
        <joint name="knob_2_hinge" type="hinge" axis="-1 0 0" damping="0.01" frictionloss="0.002"/>
        <geom name="knob_2_cap" type="cylinder" pos="-0.012 0 0" size="0.022 0.012"
              zaxis="1 0 0" material="black" mass="0.03"/>
        <geom name="knob_2_pointer" type="box" pos="-0.028 0 0.014" size="0.006 0.004 0.014"
              material="red" mass="0.005"/>
        <site name="knob_2_grip" pos="-0.03 0 0" size="0.005"/>
      </body>
      <body name="button" pos="-0.03 0.07 0.01">
        <joint name="button_slide" type="slide" axis="1 0 0" range="0 0.012" stiffness="400"
               springref="-0.004" damping="2" solreflimit="0.004 1"/>
        <geom name="button_cap" type="cylinder" pos="-0.008 0 0" size="0.016 0.008"
              zaxis="1 0 0" material="red" mass="0.02"/>
        <site name="button_grip" pos="-0.016 0 0" size="0.005"/>
      </body>
      <body name="button_2" pos="-0.03 0.0 0.01">
        <joint name="button_2_slide" type="slide" axis="1 0 0" range="0 0.012" stiffness="400"
               springref="-0.004" damping="2" solreflimit="0.004 1"/>
        <geom name="button_2_cap" type="cylinder" pos="-0.008 0 0" size="0.016 0.008"
              zaxis="1 0 0" material="red" mass="0.02"/>
        <site name="button_2_grip" pos="-0.016 0 0" size="0.005"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="stove" body2="knob"/>
    <exclude body1="stove" body2="button"/>
    <exclude body1="stove" body2="knob_2"/>
    <exclude body1="stove" body2="button_2"/>
  </contact>
</mujoco>

<mujoco>
  <!-- The active unit: a floating two-finger hand pulled by a mocap target through a weld, so
       it moves physically and makes contacts. Its origin is the grasp point between the finger
       tips; with the identity orientation the fingers point down (-z) and close along y. -->
  <worldbody>
    <body name="hand_mocap" mocap="true" pos="0.1 0 1.1"/>
    <body name="hand" pos="0.1 0 1.1" gravcomp="1">
      <freejoint name="hand_free"/>
      <inertial pos="0 0 0.04" mass="0.5" diaginertia="0.001 0.001 0.001"/>
      <geom name="hand_palm" class="active" type="box" pos="0 0 0.058" size="0.035 0.055 0.012"
            material="skin"/>
      <site name="hand_grasp" pos="0 0 0" size="0.004"/>
      <body name="finger_l" pos="0 0.05 0.02" gravcomp="1">
        <joint name="finger_l_slide" type="slide" axis="0 -1 0" range="0 0.043" damping="1"/>
        <geom name="finger_l_pad" class="active" type="box" size="0.012 0.006 0.03" material="skin" mass="0.03"/>
      </body>
      <body name="finger_r" pos="0 -0.05 0.02" gravcomp="1">
        <joint name="finger_r_slide" type="slide" axis="0 1 0" range="0 0.043" damping="1"/>
        <geom name="finger_r_pad" class="active" type="box" size="0.012 0.006 0.03" material="skin" mass="0.03"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <weld name="hand_drive" body1="hand_mocap" body2="hand" solref="0.01 1"/>
    <weld name="grasp_weld" body1="hand" body2="hand_mocap" active="false" solref="0.004 1"/>
    <connect name="grasp_connect" body1="hand" body2="hand_mocap" anchor="0 0 0" active="false"
             solref="0.004 1"/>
  </equality>
  <actuator>
    <position name="finger_l_act" joint="finger_l_slide" kp="300" ctrlrange="0 0.043"
              forcerange="-12 12"/>
    <position name="finger_r_act" joint="finger_r_slide" kp="300" ctrlrange="0 0.043"
              forcerange="-12 12"/>
  </actuator>
</mujoco>

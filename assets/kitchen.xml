<mujoco model="motion_code_kitchen">
  <!-- Skeleton of the kitchen: options, shared defaults and materials, room and counter.
       mcenv.scene adds the fixture, tool and item parts, the hand, lights and cameras. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" cone="pyramidal"/>
  <size memory="16M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
    <map znear="0.01" zfar="20"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
  <default>
    <geom friction="1 0.02 0.002" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    <default class="static">
      <geom group="0"/>
    </default>
    <default class="active">
      <!-- Hand and tool geoms also meet bit 8 (bowl walls, which skip the counter), bit 16
           (the dough, whose counter contacts would dominate step time) and bit 32 (the towel's
           soft cloth). -->
      <geom conaffinity="57"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
  </default>
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" width="64" height="64"
             rgb1="0.55 0.5 0.45" rgb2="0.45 0.4 0.36"/>
    <material name="floor" texture="floor_tex" texrepeat="6 6"/>
    <!-- Surface textures drawn per seed (scene.TEXTURE_POOLS); grey, so the material's colour
         (itself jittered per seed) tints them. tex_plain (white) stands for no pattern: a
         material switched to no texture at all rendered with the texture state the previous
         episode left (frames then depended on what the process rendered before). -->
    <texture name="tex_plain" type="2d" builtin="flat" width="8" height="8" rgb1="1 1 1"/>
    <texture name="tex_checker" type="2d" builtin="checker" width="64" height="64"
             rgb1="1 1 1" rgb2="0.86 0.86 0.86"/>
    <texture name="tex_speckle" type="2d" builtin="flat" width="128" height="128"
             rgb1="1 1 1" mark="random" random="0.06" markrgb="0.72 0.72 0.72"/>
    <texture name="tex_gradient" type="2d" builtin="gradient" width="64" height="64"
             rgb1="1 1 1" rgb2="0.8 0.8 0.8"/>
    <texture name="tex_grain" type="2d" builtin="flat" width="128" height="128"
             rgb1="0.95 0.95 0.95" mark="random" random="0.25" markrgb="0.85 0.85 0.85"/>
    <texture name="tex_tiles" type="2d" builtin="flat" width="64" height="64"
             rgb1="1 1 1" mark="edge" markrgb="0.45 0.45 0.45"/>
    <texture name="tex_cross" type="2d" builtin="flat" width="64" height="64"
             rgb1="1 1 1" mark="cross" markrgb="0.5 0.5 0.5"/>
    <texture name="tex_bold" type="2d" builtin="checker" width="64" height="64"
             rgb1="1 1 1" rgb2="0.55 0.55 0.55"/>
    <material name="wall" rgba="0.85 0.84 0.8 1"/>
    <material name="counter" rgba="0.72 0.7 0.66 1" specular="0.2"/>
    <material name="wood" rgba="0.55 0.38 0.22 1"/>
    <material name="metal" rgba="0.7 0.72 0.75 1" specular="0.6" shininess="0.6"/>
    <material name="handle" rgba="0.15 0.12 0.1 1"/>
    <material name="board" rgba="0.78 0.6 0.38 1"/>
    <material name="bread" rgba="0.82 0.6 0.3 1"/>
    <material name="patty" rgba="0.5 0.25 0.18 1"/>
    <material name="ceramic" rgba="0.92 0.92 0.9 1"/>
    <material name="contents" rgba="0.9 0.75 0.35 1"/>
    <material name="cloth" rgba="0.3 0.5 0.8 1"/>
    <material name="sponge" rgba="0.95 0.85 0.2 1"/>
    <material name="skin" rgba="0.86 0.68 0.56 1"/>
    <material name="dough" rgba="0.95 0.9 0.75 1"/>
    <material name="red" rgba="0.8 0.12 0.1 1"/>
    <material name="black" rgba="0.08 0.08 0.08 1"/>
    <material name="burner" rgba="0.2 0.2 0.22 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" class="static"/>
    <geom name="wall" type="box" pos="0.85 0 1.25" size="0.02 1.2 1.25" material="wall"
          class="static"/>
    <geom name="counter" type="box" pos="0.35 0 0.45" size="0.45 0.8 0.45" material="counter"
          class="static"/>
  </worldbody>
</mujoco>

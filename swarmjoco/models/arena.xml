<!-- The closed inverted-U arena of Tuci et al. 2008 (Fig. 1; SPEC sec. 1). SI units, z up.
     x east, y north, origin at the centre of the start circle (middle of the top corridor).
     Free space: the top corridor x in [-0.9, 0.9], y in [-0.25, 0.25], and two legs, x in
     [0.4, 0.9] and [-0.9, -0.4], closed at y = -0.8; the block between the legs is solid.
     The four outer walls are planes (half-spaces facing into the arena): against spheres and
     rays they are the cheapest geoms MuJoCo has, and nothing lies beyond them. The block is a box.
     The light is a point source, not an obstacle (sec. 5): the lamp body holds only a bulb that
     floats above the walls, out of the 0.058 m plane of the IR rays. It stands here for Env. L;
     swarmjoco.scene moves it to (+0.65, -0.60) for Env. R. -->
<mujoco model="arena">
  <compiler angle="radian" autolimits="true"/>
  <!-- One physics step per 0.1 s control cycle (docs/model.md, "Time step"). The drive sets
       velocities directly and nothing depends on velocity, so semi-implicit Euler is exact here. -->
  <option timestep="0.1" integrator="Euler" gravity="0 0 0"/>
  <visual>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <global offwidth="1920" offheight="1080"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.86 0.86 0.84" rgb2="0.80 0.80 0.78" width="200" height="200"/>
    <material name="floor" texture="grid" texrepeat="20 18"/>
    <material name="wall" rgba="0.42 0.30 0.22 1"/>
  </asset>
  <default>
    <default class="wall_visual">
      <!-- drawn walls: never collide; swarmjoco leaves them out of the simulation model, where
           they would only cost ray tests (the planes above are what the rays and robots meet) -->
      <geom type="box" material="wall" contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="wall">
      <!-- contype 1 = walls; conaffinity 2 meets robots only. Frictionless, as the robots. -->
      <geom material="wall" contype="1" conaffinity="2" condim="1" friction="0 0 0" gap="0.0005"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="1.0 0.6 0.01" pos="0 -0.275 0" material="floor" contype="0" conaffinity="0"/>
    <!-- Each plane's frame puts its x axis along the wall and y up, so that its size (half
         length, half height) bounds where rays meet it; contacts treat planes as half-spaces. -->
    <body name="walls" childclass="wall">
      <geom name="wall_north" type="plane" size="0.9 0.075 0.01" pos="0 0.25 0.075" xyaxes="1 0 0 0 0 1"/>
      <geom name="wall_south" type="plane" size="0.9 0.075 0.01" pos="0 -0.8 0.075" xyaxes="-1 0 0 0 0 1"/>
      <geom name="wall_east" type="plane" size="0.525 0.075 0.01" pos="0.9 -0.275 0.075" xyaxes="0 -1 0 0 0 1"/>
      <geom name="wall_west" type="plane" size="0.525 0.075 0.01" pos="-0.9 -0.275 0.075" xyaxes="0 1 0 0 0 1"/>
      <geom name="block" type="box" size="0.4 0.275 0.075" pos="0 -0.525 0.075"/>
    </body>
    <body name="wall_visuals" childclass="wall_visual">
      <geom name="wall_north_visual" size="0.93 0.015 0.075" pos="0 0.265 0.075"/>
      <geom name="wall_south_visual" size="0.93 0.015 0.075" pos="0 -0.815 0.075"/>
      <geom name="wall_east_visual" size="0.015 0.54 0.075" pos="0.915 -0.275 0.075"/>
      <geom name="wall_west_visual" size="0.015 0.54 0.075" pos="-0.915 -0.275 0.075"/>
    </body>
    <body name="lamp" pos="-0.65 -0.6 0">
      <site name="light" pos="0 0 0" size="0.008" rgba="1 0.9 0.2 1"/>
      <geom name="bulb" type="sphere" size="0.03" pos="0 0 0.2" rgba="1 0.92 0.3 1" contype="0" conaffinity="0" group="1"/>
      <light name="bulb_light" pos="0 0 0.6" dir="0 0 -1" diffuse="0.5 0.45 0.25" specular="0 0 0" cutoff="35" exponent="2"/>
    </body>
    <!-- The whole arena from straight above, orthographic: a fixed orthographic camera's fovy is
         its view height in metres (1.45 m fits the 1.86 m wide arena in a 4:3 frame), in every
         MuJoCo release; swarmjoco's videos resize it to their frame (swarmjoco/rendering.py). -->
    <camera name="top" pos="0 -0.275 2.35" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="1.45"/>
  </worldbody>
</mujoco>

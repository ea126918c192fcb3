<!-- One s-bot-like robot (Tuci et al. 2008, sec. 5; SPEC sec. 2). SI units, z up, heading +x.
     It is a disc of radius 0.058 m moving in the plane on two slide joints (x, y) and a hinge (yaw).
     The differential drive is kinematic: each control cycle swarmjoco turns the two wheel speeds
     into the joint velocities of a wheeled robot that cannot slip sideways, and MuJoCo integrates
     them and resolves contacts (docs/model.md, "Drive").
     Collision: an invisible sphere of radius R whose centre lies in the 0.058 m sensor plane, so
     that in that plane it is the disc itself (cheaper than a cylinder against boxes and planes).
     Sensors: rangefinders at the 12 used IR positions (IR_3, IR_7 and IR_11 have sites only); the
     IR sites sit 0.01 m inside the perimeter, on the sensors' axes, so that a ray still starts in
     front of a wall the body has sunk into on impact (swarmjoco subtracts the 0.01 m); the
     ambient light and sound readings are user sensors filled by swarmjoco's sensor callback.
     The loudspeaker is an actuator with zero gear: its control is the emitted intensity eta. -->
<mujoco model="sbot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="sbot">
      <geom density="0" friction="0 0 0" condim="1"/>
      <site size="0.004" group="4"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1"/>
      </default>
      <default class="collision">
        <!-- contype 2 = robots; conaffinity 3 meets robots (2) and walls (1).
             gap: a contact is reported from 0.5 mm per geom (1 mm per pair) before touching,
             so that a sustained push stays one contact (docs/model.md, "Collisions").
             alpha 0 keeps the sphere out of rangefinder rays; the visual cylinder is seen. -->
        <geom type="sphere" size="0.058" contype="2" conaffinity="3" group="3" gap="0.0005" rgba="0.5 0.5 0.5 0"/>
      </default>
      <default class="ir">
        <site type="sphere" size="0.004" rgba="0.9 0.1 0.1 1"/>
      </default>
      <default class="ir_unused">
        <site type="sphere" size="0.003" rgba="0.5 0.5 0.5 1"/>
      </default>
      <default class="al">
        <site type="sphere" size="0.005" rgba="1 0.85 0.1 1"/>
      </default>
      <default class="mic">
        <site type="sphere" size="0.005" rgba="0.1 0.4 0.9 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" childclass="sbot">
      <!-- 0.66 kg, the s-bot's mass; the inertia of a uniform disc of radius R -->
      <inertial pos="0 0 0.058" mass="0.66" diaginertia="0.00074 0.00074 0.00111"/>
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="shell" class="collision" pos="0 0 0.058"/>
      <geom name="body" class="visual" type="cylinder" size="0.058 0.045" pos="0 0 0.058" rgba="0.35 0.35 0.40 1"/>
      <site name="centre" pos="0 0 0.058"/>
      <site name="heading" type="box" size="0.026 0.006 0.002" pos="0.026 0 0.105" rgba="0.05 0.05 0.05 1" group="1"/>
      <site name="speaker" type="cylinder" size="0.014 0.002" pos="0 0 0.104" rgba="0.2 0.8 0.2 1" group="1"/>
      <site name="ir_0" class="ir" pos="0.046951085 0.009979761 0.058" zaxis="0.978147600734 0.207911690818 0"/>
      <site name="ir_1" class="ir" pos="0.038832816 0.028213692 0.058" zaxis="0.809016994375 0.587785252292 0"/>
      <site name="ir_2" class="ir" pos="0.024000000 0.041569219 0.058" zaxis="0.500000000000 0.866025403784 0"/>
      <site name="ir_3" class="ir_unused" pos="0.005017366 0.047737051 0.058" zaxis="0.104528463268 0.994521895368 0"/>
      <site name="ir_4" class="ir" pos="-0.014832816 0.045650713 0.058" zaxis="-0.309016994375 0.951056516295 0"/>
      <site name="ir_5" class="ir" pos="-0.032118269 0.035670952 0.058" zaxis="-0.669130606359 0.743144825477 0"/>
      <site name="ir_6" class="ir" pos="-0.043850182 0.019523359 0.058" zaxis="-0.913545457643 0.406736643076 0"/>
      <site name="ir_7" class="ir_unused" pos="-0.048000000 0.000000000 0.058" zaxis="-1.000000000000 0.000000000000 0"/>
      <site name="ir_8" class="ir" pos="-0.043850182 -0.019523359 0.058" zaxis="-0.913545457643 -0.406736643076 0"/>
      <site name="ir_9" class="ir" pos="-0.032118269 -0.035670952 0.058" zaxis="-0.669130606359 -0.743144825477 0"/>
      <site name="ir_10" class="ir" pos="-0.014832816 -0.045650713 0.058" zaxis="-0.309016994375 -0.951056516295 0"/>
      <site name="ir_11" class="ir_unused" pos="0.005017366 -0.047737051 0.058" zaxis="0.104528463268 -0.994521895368 0"/>
      <site name="ir_12" class="ir" pos="0.024000000 -0.041569219 0.058" zaxis="0.500000000000 -0.866025403784 0"/>
      <site name="ir_13" class="ir" pos="0.038832816 -0.028213692 0.058" zaxis="0.809016994375 -0.587785252292 0"/>
      <site name="ir_14" class="ir" pos="0.046951085 -0.009979761 0.058" zaxis="0.978147600734 -0.207911690818 0"/>
      <site name="al_1" class="al" pos="0.022195639 0.053585013 0.058" zaxis="0.382683432365 0.923879532511 0"/>
      <site name="al_2" class="al" pos="0.022195639 -0.053585013 0.058" zaxis="0.382683432365 -0.923879532511 0"/>
      <site name="mic_1" class="mic" pos="0.041012193 0.041012193 0.058" zaxis="0.707106781187 0.707106781187 0"/>
      <site name="mic_2" class="mic" pos="0.041012193 -0.041012193 0.058" zaxis="0.707106781187 -0.707106781187 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- the loudspeaker: ctrl = eta in [0, 1]; zero gear, so it exerts no force -->
    <general name="speaker" joint="yaw" gear="0" ctrlrange="0 1"/>
  </actuator>

  <sensor>
    <rangefinder name="ir_0" site="ir_0"/>
    <rangefinder name="ir_1" site="ir_1"/>
    <rangefinder name="ir_2" site="ir_2"/>
    <rangefinder name="ir_4" site="ir_4"/>
    <rangefinder name="ir_5" site="ir_5"/>
    <rangefinder name="ir_6" site="ir_6"/>
    <rangefinder name="ir_8" site="ir_8"/>
    <rangefinder name="ir_9" site="ir_9"/>
    <rangefinder name="ir_10" site="ir_10"/>
    <rangefinder name="ir_12" site="ir_12"/>
    <rangefinder name="ir_13" site="ir_13"/>
    <rangefinder name="ir_14" site="ir_14"/>
    <user name="light" dim="2" needstage="pos" datatype="real" objtype="body" objname="chassis"/>
    <user name="sound" dim="2" needstage="pos" datatype="real" objtype="body" objname="chassis"/>
    <user name="sound_self" dim="2" needstage="pos" datatype="real" objtype="body" objname="chassis"/>
    <user name="sound_nonself" dim="2" needstage="pos" datatype="real" objtype="body" objname="chassis"/>
  </sensor>
</mujoco>

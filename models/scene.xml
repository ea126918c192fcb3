<!-- A scene to open by hand in MuJoCo's viewer (python -m mujoco.viewer models/scene.xml):
     the arena (Env. L) with two R_IR robots and one R_AL at a start position. swarmjoco itself
     composes the same scene in code with dm_control.mjcf (swarmjoco/scene.py), which also
     removes the sensors a robot type does not have (R_AL has no IR, R_IR no light sensor);
     here every robot keeps them all. -->
<mujoco model="swarm_scene">
  <include file="arena.xml"/>
  <asset>
    <model name="sbot" file="robot.xml"/>
  </asset>
  <worldbody>
    <frame name="robot0_start" pos="0.1039 0.06 0" euler="0 0 -2.618">
      <attach model="sbot" body="chassis" prefix="robot0/"/>
    </frame>
    <frame name="robot1_start" pos="-0.1039 0.06 0" euler="0 0 -0.5236">
      <attach model="sbot" body="chassis" prefix="robot1/"/>
    </frame>
    <frame name="robot2_start" pos="0 -0.12 0" euler="0 0 1.5708">
      <attach model="sbot" body="chassis" prefix="robot2/"/>
    </frame>
  </worldbody>
</mujoco>

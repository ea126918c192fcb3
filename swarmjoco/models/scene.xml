<!-- A scene to open by hand in MuJoCo's viewer (python -m mujoco.viewer, then drop this file on it):
     the arena (Env. L) with two R_IR robots and one R_AL on the start circle. The frames only
     move the robots (their joints stay world-aligned); load the keyframe "start" for headings
     towards the group centre. swarmjoco itself composes the scene in code with dm_control.mjcf
     (swarmjoco/scene.py), which also removes the sensors a robot type lacks (R_AL has no IR,
     R_IR no light sensor); here every robot keeps them all. With swarmjoco's sensor callback
     installed (swarmjoco.sensors.install_sensor_callback) the light and sound user sensors read
     the robots' world poses, so they are right here too. -->
<mujoco model="swarm_scene">
  <include file="arena.xml"/>
  <asset>
    <model name="sbot" file="robot.xml"/>
  </asset>
  <worldbody>
    <frame name="robot0_start" pos="0.103923 0.06 0">
      <attach model="sbot" body="chassis" prefix="robot0/"/>
    </frame>
    <frame name="robot1_start" pos="-0.103923 0.06 0">
      <attach model="sbot" body="chassis" prefix="robot1/"/>
    </frame>
    <frame name="robot2_start" pos="0 -0.12 0">
      <attach model="sbot" body="chassis" prefix="robot2/"/>
    </frame>
  </worldbody>
  <keyframe>
    <!-- joint values relative to the frames: x, y, yaw of robot0, robot1, robot2 -->
    <key name="start" qpos="0 0 -2.617994 0 0 -0.523599 0 0 1.570796"/>
  </keyframe>
</mujoco>

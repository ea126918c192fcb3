"""One trial's physics with named readers, in the manner of dm_control's Physics.

`SwarmPhysics` owns an `MjData` of the composed scene. Light and sound come out of MuJoCo's
`user` sensors, filled by `swarmjoco.sensors.sensor_callback` during `mj_forward`/`mj_step`; IR
and contacts come from the rangefinders and contact sensors. The batched engine does not use this
class (it steps `mujoco.batch`), but both read sensors through the same functions; tests, the
naive benchmark baseline and interactive use go through here (tests/test_engine_physics.py runs
trials on it against the engine's and against `trace.trace_trial`'s, noise off and on).
"""

from __future__ import annotations

import mujoco
import numpy as np

from swarmjoco import sensors
from swarmjoco.geometry import LIGHT_POSITIONS
from swarmjoco.scene import Scene, cached_scene
from swarmjoco.task import collision_onsets


class SwarmPhysics:
    """The three robots in one arena. Poses are (3, 3) arrays of x, y, heading (m, rad)."""

    def __init__(self, env: str = "L", render: bool = False):
        self.scene: Scene = cached_scene(env, render=render)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        sensors.install_sensor_callback()
        self._contact_prev = np.zeros(6, dtype=bool)
        self.collisions = 0  # C
        self.robot_wall = 0
        self.robot_robot = 0

    # -- state ----------------------------------------------------------------------------------
    def reset(self, pose: np.ndarray) -> None:
        """Place the robots, silence the speakers, zero the collision counters."""
        mujoco.mj_resetData(self.model, self.data)
        self.scene.set_pose(self.data, np.asarray(pose, dtype=float))
        self.forward()
        self._contact_prev = self.contacts()
        self.collisions = self.robot_wall = self.robot_robot = 0

    def forward(self) -> None:
        sensors.install_sensor_callback()
        mujoco.mj_forward(self.model, self.data)

    def pose(self) -> np.ndarray:
        return self.scene.pose(self.data).copy()

    def eta(self) -> np.ndarray:
        """The intensities the speakers emit now (heard by the next sensor reading)."""
        return self.data.ctrl[self.scene.speaker_ctrl].copy()

    # -- acting ---------------------------------------------------------------------------------
    def step(
        self,
        wheels: np.ndarray,
        eta: np.ndarray | None = None,
        displacement_noise: np.ndarray | None = None,
    ) -> tuple[int, int]:
        """Drive every robot for one control cycle (0.1 s) and count collision onsets.

        Args:
          wheels: (3, 2) left/right wheel speeds in m/s (noise, if any, already applied).
          eta: (3,) intensities to emit during this cycle (None keeps the current ones).
          displacement_noise: optional (3, 3) uniform draws perturbing (vx, vy, yaw rate).

        Returns:
          robot-wall and robot-robot collision onsets of the cycle.
        """
        scene = self.scene
        vel = sensors.wheel_velocity(np.asarray(wheels, dtype=float), self.pose()[:, 2])
        if displacement_noise is not None:
            vel = vel * (1.0 + displacement_noise)
        self.data.qvel[:] = 0.0
        self.data.qvel[scene.qvel_adr] = vel
        if eta is not None:
            self.data.ctrl[scene.speaker_ctrl] = eta
        sensors.install_sensor_callback()
        mujoco.mj_step(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        contact = self.contacts()
        wall, robot = collision_onsets(contact, self._contact_prev)
        self._contact_prev = contact
        self.robot_wall += int(wall)
        self.robot_robot += int(robot)
        self.collisions += int(wall) + 2 * int(robot)
        return int(wall), int(robot)

    # -- readers --------------------------------------------------------------------------------
    def ir_distances(self) -> np.ndarray:
        """(2, 12) sensor-to-surface distances of the two R_IR (m; -1 where a ray meets nothing)."""
        return sensors.ir_distance(self.data.sensordata[self.scene.ir_adr])

    def ir_readings(self) -> np.ndarray:
        """(2, 12) IR readings 1 - d/0.13 of the two R_IR, noise-free."""
        return sensors.ir_reading(self.ir_distances())

    def light(self) -> np.ndarray:
        """AL1, AL2 of R_AL, as the sensor callback filled them."""
        adr = self.scene.light_adr
        return self.data.sensordata[adr : adr + 2].copy()

    def sound_components(self) -> tuple[np.ndarray, np.ndarray]:
        """(3, 2) self and non-self components per robot and microphone [S1, S2]."""
        sd = self.data.sensordata
        self_part = np.stack([sd[a : a + 2] for a in self.scene.sound_self_adr])
        nonself = np.stack([sd[a : a + 2] for a in self.scene.sound_nonself_adr])
        return self_part, nonself

    def sound(self) -> np.ndarray:
        """(3, 2) sound readings S1, S2 of every robot."""
        return np.stack([self.data.sensordata[a : a + 2] for a in self.scene.sound_adr])

    def contacts(self) -> np.ndarray:
        """(6,) which collision pairs touch now (swarmjoco.scene.COLLISION_PAIRS order)."""
        return self.data.sensordata[self.scene.contact_adr] > 0

    def inputs(self) -> np.ndarray:
        """(3, 6) noise-free network inputs of the three robots."""
        return sensors.network_inputs(self.ir_readings(), self.light(), self.sound())

    def light_xy(self) -> np.ndarray:
        return np.array(LIGHT_POSITIONS[self.scene.env])

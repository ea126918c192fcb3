"""The MuJoCo scene: the arena with two R_IR and one R_AL, composed with dm_control.mjcf.

`build_scene` loads `models/arena.xml`, attaches three copies of `models/robot.xml` (as the
dm_control soccer task attaches its players), strips the sensors a robot type does not have,
adds the contact sensors that report collisions, and compiles. `Scene` wraps the compiled model
with the addresses the rest of the package reads by name, never by hard-coded index.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco.geometry import ENVS


def models_dir() -> Path:
    """The folder holding the MJCF files (override with SWARMJOCO_MODELS)."""
    env = os.environ.get("SWARMJOCO_MODELS")
    path = Path(env) if env else Path(__file__).resolve().parent.parent / "models"
    if not (path / "robot.xml").is_file():
        raise FileNotFoundError(
            f"MJCF models not found in {path}: "
            "set SWARMJOCO_MODELS to the repository's models/ folder"
        )
    return path


def check_env(env: str) -> str:
    if env not in ENVS:
        raise ValueError(f"unknown environment {env!r}: use 'L' or 'R'")
    return env


# Pairs whose contacts are collisions, in the order of the contact sensors and of every
# collision array in the package: three robot-wall pairs, then three robot-robot pairs.
COLLISION_PAIRS = (
    ("robot0", "walls"),
    ("robot1", "walls"),
    ("robot2", "walls"),
    ("robot0", "robot1"),
    ("robot0", "robot2"),
    ("robot1", "robot2"),
)
ROBOT_WALL = np.array([True, True, True, False, False, False])


def compose(env: str = "L", render: bool = False) -> mjcf.RootElement:
    """Compose the MJCF scene for environment `env` ('L' or 'R').

    Args:
      env: where the light stands, Env. L or Env. R.
      render: keep the drawn wall boxes (for cameras); the simulation model leaves them out,
        since they would only add ray tests to the rangefinders.
    """
    check_env(env)
    root = models_dir()
    arena = mjcf.from_path(str(root / "arena.xml"))
    arena.model = f"swarm_env_{env}"
    arena.find("body", "lamp").pos = [*g.LIGHT_POSITIONS[env], 0.0]
    if not render:
        # Only what the physics and the sensors meet: drawn things would cost ray tests.
        arena.find("body", "wall_visuals").remove()
        arena.find("geom", "floor").remove()
        arena.find("geom", "bulb").remove()
    robots = []
    for name, kind in zip(g.ROBOT_NAMES, g.ROBOT_KINDS, strict=True):
        robot = mjcf.from_path(str(root / "robot.xml"))
        robot.model = name
        if kind == "AL":  # R_AL has no infrared sensors
            for i in g.IR_USED:
                robot.find("sensor", f"ir_{i}").remove()
            robot.find("geom", "body").rgba = [0.95, 0.95, 0.92, 1.0]
            drop = [f"ir_{i}" for i in range(15)]
        else:  # R_IR has no ambient-light sensors
            robot.find("sensor", "light").remove()
            drop = ["al_1", "al_2"]
        if not render:
            # The simulation keeps only the rangefinders' sites: every site costs a pose
            # computation per step, and the light and sound functions work from poses and
            # geometry.py's angles (tests check those against the MJCF sites). The rays meet the
            # collision sphere (the cheapest ray test; in the 0.058 m plane it is the disc)
            # instead of the drawn cylinder, which is left out.
            drop += ["mic_1", "mic_2", "centre", "heading", "speaker"]
            if kind == "IR":
                drop += [f"ir_{i}" for i in g.IR_UNUSED]
            robot.find("geom", "body").remove()
            robot.find("geom", "shell").rgba = [0.5, 0.5, 0.5, 1.0]
        for site in drop:
            robot.find("site", site).remove()
        arena.attach(robot)
        robots.append(robot)
    walls = arena.find("body", "walls")
    bodies = {
        name: r.find("body", "chassis") for name, r in zip(g.ROBOT_NAMES, robots, strict=True)
    }
    bodies["walls"] = walls
    for a, b in COLLISION_PAIRS:
        arena.sensor.add(
            "contact",
            name=f"contact_{a}_{b}",
            body1=bodies[a],
            body2=bodies[b],
            data="found",
            num=1,
        )
    return arena


@dataclass
class Scene:
    """A compiled scene and the addresses of everything the engine reads or writes."""

    env: str
    model: mujoco.MjModel
    light_xy: np.ndarray  # (2,) m
    qpos_adr: np.ndarray  # (3 robots, 3) qpos address of x, y, yaw
    qvel_adr: np.ndarray  # (3, 3)
    speaker_ctrl: np.ndarray  # (3,) ctrl index of each loudspeaker
    ir_adr: np.ndarray  # (2 IR robots, 12) sensordata address of each rangefinder
    contact_adr: np.ndarray  # (6,) sensordata address of each collision pair's contact sensor
    light_adr: int  # sensordata address of R_AL's light sensor (2 values)
    sound_adr: np.ndarray  # (3,) address of each robot's sound sensor (2 values)
    sound_self_adr: np.ndarray
    sound_nonself_adr: np.ndarray
    nosensor_model: mujoco.MjModel = field(repr=False, default=None)

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """(3, 3) x, y, heading of every robot."""
        return data.qpos[self.qpos_adr]

    def set_pose(self, data: mujoco.MjData, pose: np.ndarray) -> None:
        data.qpos[self.qpos_adr] = pose


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[model.sensor(name).id])


def make_scene(env: str = "L", render: bool = False) -> Scene:
    """Compile the composed scene for `env` and look up its addresses by name."""
    root = compose(env, render=render)
    # mujoco 4.0.1 cannot compile a model with user sensors while a Python mjcb_sensor is
    # installed ("engine error: Python exception raised"), and SwarmPhysics installs one.
    with sn.sensor_callback_suspended():
        model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    names = g.ROBOT_NAMES
    qpos_adr = np.array(
        [[model.jnt_qposadr[model.joint(f"{r}/{j}").id] for j in ("x", "y", "yaw")] for r in names]
    )
    qvel_adr = np.array(
        [[model.jnt_dofadr[model.joint(f"{r}/{j}").id] for j in ("x", "y", "yaw")] for r in names]
    )
    nosensor = copy.copy(model)
    nosensor.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    return Scene(
        env=env,
        model=model,
        light_xy=np.array(g.LIGHT_POSITIONS[env], dtype=float),
        qpos_adr=qpos_adr,
        qvel_adr=qvel_adr,
        speaker_ctrl=np.array([model.actuator(f"{r}/speaker").id for r in names]),
        ir_adr=np.array(
            [[_sensor_adr(model, f"{names[k]}/ir_{i}") for i in g.IR_USED] for k in g.IR_ROBOTS]
        ),
        contact_adr=np.array([_sensor_adr(model, f"contact_{a}_{b}") for a, b in COLLISION_PAIRS]),
        light_adr=_sensor_adr(model, f"{names[g.AL_ROBOT]}/light"),
        sound_adr=np.array([_sensor_adr(model, f"{r}/sound") for r in names]),
        sound_self_adr=np.array([_sensor_adr(model, f"{r}/sound_self") for r in names]),
        sound_nonself_adr=np.array([_sensor_adr(model, f"{r}/sound_nonself") for r in names]),
        nosensor_model=nosensor,
    )


@lru_cache(maxsize=4)
def cached_scene(env: str = "L", render: bool = False) -> Scene:
    """One compiled scene per (env, render) and process; treat it as read-only."""
    return make_scene(env, render=render)

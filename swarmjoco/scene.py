"""The MuJoCo scene: the arena with two R_IR and one R_AL, composed with dm_control.mjcf.

`compose` loads `models/arena.xml`, attaches three copies of `models/robot.xml` (as the
dm_control soccer task attaches its players), strips the sensors a robot type does not have,
adds the contact sensors that report collisions, and `make_scene` compiles. `Scene` wraps the
compiled model with the addresses the rest of the package reads by name, never by hard-coded
index. The MJCF is the package's data, `swarmjoco/models/` (`models_dir`).
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from swarmjoco.geometry import ENVS, IR_UNUSED, IR_USED, LIGHT_POSITIONS
from swarmjoco.sensors import register_team, sensor_callback_suspended
from swarmjoco.team import PAPER, PAPER_LIGHT, PAPER_MICS, Layout


def models_dir() -> Path:
    """The folder holding the MJCF files: the package's own `swarmjoco/models/`, package data
    found through importlib.resources, so an installed wheel finds them from any folder (as
    dm_control's suite reads its XML). SWARMJOCO_MODELS names another folder instead."""
    env = os.environ.get("SWARMJOCO_MODELS")
    if env:
        path = Path(env)
    else:
        # An installed wheel or an editable install is a folder on disk, so this is a real
        # path (dm_control.mjcf reads files by path; a zipped package would fail the check).
        path = Path(str(resources.files("swarmjoco") / "models"))
    if not (path / "robot.xml").is_file():
        where = "SWARMJOCO_MODELS" if env else "the installed package"
        raise FileNotFoundError(
            f"MJCF models not found in {path} ({where}): reinstall swarmjoco (its wheel ships "
            "swarmjoco/models/), or set SWARMJOCO_MODELS to a folder holding robot.xml, "
            "arena.xml and scene.xml"
        )
    return path


def check_env(env: str) -> str:
    if env not in ENVS:
        raise ValueError(f"unknown environment {env!r}: use 'L' or 'R'")
    return env


# Pairs whose contacts are collisions, in the order of the contact sensors and of every
# collision array in the package: three robot-wall pairs, then three robot-robot pairs (for N
# robots: Layout.collision_pairs, N robot-wall pairs, then every robot-robot pair i < j).
COLLISION_PAIRS = PAPER.collision_pairs
ROBOT_WALL = np.array([True, True, True, False, False, False])


def _place_site(robot: mjcf.RootElement, name: str, angle: float) -> None:
    """Put a perimeter site (microphone, light sensor) at body angle `angle` (rad)."""
    site = robot.find("site", name)
    c, s = np.cos(angle), np.sin(angle)
    r = float(np.hypot(*site.pos[:2]))
    site.pos = [r * c, r * s, site.pos[2]]
    site.zaxis = [c, s, 0.0]


def compose(env: str = "L", render: bool = False, layout: Layout = PAPER) -> mjcf.RootElement:
    """Compose the MJCF scene for environment `env` ('L' or 'R').

    Args:
      env: where the light stands, Env. L or Env. R.
      render: keep the drawn wall boxes (for cameras); the simulation model leaves them out,
        since they would only add ray tests to the rangefinders.
      layout: the team and its hardware (default the paper's: robot0, robot1 R_IR, robot2
        R_AL). A robot that is R_IR at any time of the trial carries the rangefinders; with
        other sensor angles than the paper's, the microphone and light sites are moved.
    """
    check_env(env)
    root = models_dir()
    arena = mjcf.from_path(str(root / "arena.xml"))
    arena.model = f"swarm_env_{env}"
    arena.find("body", "lamp").pos = [*LIGHT_POSITIONS[env], 0.0]
    if not render:
        # Only what the physics and the sensors meet: drawn things would cost ray tests.
        arena.find("body", "wall_visuals").remove()
        arena.find("geom", "floor").remove()
        arena.find("geom", "bulb").remove()
    robots = []
    ir_sensing = set(layout.ir_sensing)
    for i, (name, kind) in enumerate(zip(layout.names, layout.kinds, strict=True)):
        robot = mjcf.from_path(str(root / "robot.xml"))
        robot.model = name
        if layout.mic_deg != PAPER_MICS:
            for s_, a in enumerate(layout.mic_angles):
                _place_site(robot, f"mic_{s_ + 1}", float(a))
        if layout.light_deg != PAPER_LIGHT:
            for s_, a in enumerate(layout.light_angles):
                _place_site(robot, f"al_{s_ + 1}", float(a))
        if kind == "AL" and i in ir_sensing:  # R_AL now, R_IR after a role change: both sets
            robot.find("geom", "body").rgba = [0.95, 0.95, 0.92, 1.0]
            drop = []
        elif kind == "AL":  # R_AL has no infrared sensors
            for j in IR_USED:
                robot.find("sensor", f"ir_{j}").remove()
            robot.find("geom", "body").rgba = [0.95, 0.95, 0.92, 1.0]
            drop = [f"ir_{j}" for j in range(15)]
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
            if i in ir_sensing:
                drop += [f"ir_{j}" for j in IR_UNUSED]
            if kind == "AL" and i in ir_sensing:
                drop += ["al_1", "al_2"]
            robot.find("geom", "body").remove()
            robot.find("geom", "shell").rgba = [0.5, 0.5, 0.5, 1.0]
        for site in drop:
            robot.find("site", site).remove()
        arena.attach(robot)
        robots.append(robot)
    walls = arena.find("body", "walls")
    bodies = {name: r.find("body", "chassis") for name, r in zip(layout.names, robots, strict=True)}
    bodies["walls"] = walls
    for a, b in layout.collision_pairs:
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
    qpos_adr: np.ndarray  # (3 robots, 3) qpos address of x, y, yaw (N robots: (N, 3))
    qvel_adr: np.ndarray  # (3, 3)
    speaker_ctrl: np.ndarray  # (3,) ctrl index of each loudspeaker
    ir_adr: np.ndarray  # (2 IR robots, 12) sensordata address of each rangefinder (I IR-sensing)
    contact_adr: np.ndarray  # (6,) sensordata address of each collision pair's contact sensor
    light_adr: int  # sensordata address of (the first) R_AL's light sensor (2 values); -1: none
    sound_adr: np.ndarray  # (3,) address of each robot's sound sensor (2 values)
    sound_self_adr: np.ndarray
    sound_nonself_adr: np.ndarray
    nosensor_model: mujoco.MjModel = field(repr=False, default=None)
    layout: Layout = field(repr=False, default=PAPER)

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """(N, 3) x, y, heading of every robot."""
        return data.qpos[self.qpos_adr]

    def set_pose(self, data: mujoco.MjData, pose: np.ndarray) -> None:
        data.qpos[self.qpos_adr] = pose


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[model.sensor(name).id])


def make_scene(env: str = "L", render: bool = False, layout: Layout = PAPER) -> Scene:
    """Compile the composed scene for `env` and `layout`; look up its addresses by name."""
    root = compose(env, render=render, layout=layout)
    # mujoco 4.0.1 cannot compile a model with user sensors while a Python mjcb_sensor is
    # installed ("engine error: Python exception raised"), and SwarmPhysics installs one.
    with sensor_callback_suspended():
        model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    register_team(model, layout)
    names = layout.names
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
        light_xy=np.array(LIGHT_POSITIONS[env], dtype=float),
        qpos_adr=qpos_adr,
        qvel_adr=qvel_adr,
        speaker_ctrl=np.array([model.actuator(f"{r}/speaker").id for r in names]),
        ir_adr=np.array(
            [
                [_sensor_adr(model, f"{names[k]}/ir_{i}") for i in IR_USED]
                for k in layout.ir_sensing
            ],
            dtype=int,
        ).reshape(len(layout.ir_sensing), len(IR_USED)),
        contact_adr=np.array(
            [_sensor_adr(model, f"contact_{a}_{b}") for a, b in layout.collision_pairs]
        ),
        light_adr=_sensor_adr(model, f"{names[layout.al[0]]}/light") if layout.al else -1,
        sound_adr=np.array([_sensor_adr(model, f"{r}/sound") for r in names]),
        sound_self_adr=np.array([_sensor_adr(model, f"{r}/sound_self") for r in names]),
        sound_nonself_adr=np.array([_sensor_adr(model, f"{r}/sound_nonself") for r in names]),
        nosensor_model=nosensor,
        layout=layout,
    )


@lru_cache(maxsize=8)
def cached_scene(env: str = "L", render: bool = False, layout: Layout = PAPER) -> Scene:
    """One compiled scene per (env, render, layout) and process; treat it as read-only."""
    return make_scene(env, render=render, layout=layout)

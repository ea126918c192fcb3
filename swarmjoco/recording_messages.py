"""The messages of an MCAP recording (swarmjoco.recording) in their JSON form, and their schemas.

/state and /trial are swarmjoco's own JSON messages (`state_message`, `end_message`,
`trial_message`), described by the JSON schemas the recording carries (`state_schema`,
`trial_schema`). /tf and /scene/* are Foxglove's well-known messages (`frame_transform`,
`robots_update`, `arena_update`) in the JSON form of Foxglove's schemas (times as {"sec",
"nsec"}): the writer turns them into the foxglove-sdk's classes (`recording.to_sdk`) and the
reader decodes a file's protobuf back into this form (`recording.proto_dict`). Which channel
holds what, at which log time: swarmjoco.recording.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from swarmjoco.controllers import ctrnn
from swarmjoco.figures import (
    HEADING_RGBA,
    KIND_RGBA,
    LIGHT_RGBA,
    WALL_COLOR,
    eta_rgba,
    speaker_radius,
)
from swarmjoco.geometry import N_ROBOTS, ROBOT_RADIUS
from swarmjoco.scene import cached_scene
from swarmjoco.task import LIGHT_REACHED
from swarmjoco.trace import TrialTrace

STATE_TOPIC, TRIAL_TOPIC = "/state", "/trial"
TF_TOPIC, ARENA_TOPIC, ROBOTS_TOPIC = "/tf", "/scene/arena", "/scene/robots"
WORLD_FRAME = "world"


def start_name(start: int | None) -> str:
    """0..11 -> 'P1'..'P12'; None -> 'random' (the inverse of task.parse_start)."""
    return "random" if start is None else f"P{start + 1}"


# ----------------------------------------------------------------------------------------------
# Messages
def _floats(a: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(a).reshape(-1)]


def state_message(log: TrialTrace, k: int) -> dict:
    """The /state message of row k (cycle k + 1)."""
    robots = []
    layout = log.layout
    kinds = layout.kinds_at(int(log.cycle[k]))
    for i, (name, kind) in enumerate(zip(layout.names, kinds, strict=True)):
        x, y, heading = (float(v) for v in log.pose[k, i])
        ir, light = log.ir_of(i), log.light_of(i)
        robots.append(
            {
                "name": name,
                "kind": kind,
                "x": x,
                "y": y,
                "heading": heading,
                "eta_heard": float(log.eta_heard[k, i]),
                "sound": _floats(log.sound[k, i]),
                "sound_self": _floats(log.sound_self[k, i]),
                "sound_nonself": _floats(log.sound_nonself[k, i]),
                "ir": None if ir is None else _floats(ir[k]),
                "light": None if light is None else _floats(light[k]),
                "inputs": _floats(log.inputs[k, i]),
                "neurons": _floats(log.neurons[k, i]),
                "wheels": _floats(log.wheels[k, i]),
            }
        )
    return {
        "cycle": int(log.cycle[k]),
        "time": float(log.time[k]),
        "collisions": int(log.collisions[k]),
        "robots": robots,
    }


def end_message(log: TrialTrace) -> dict:
    """The /state message of the trial's end (`TrialTrace.snapshot`): the poses and C after the
    last cycle, each loudspeaker's eta (the one emitted in the last cycle), no readings."""
    snap = log.snapshot(log.n_cycles)
    robots = []
    for i, (name, kind) in enumerate(zip(log.layout.names, snap.kinds, strict=True)):
        x, y, heading = (float(v) for v in snap.pose[i])
        robots.append(
            {"name": name, "kind": kind, "x": x, "y": y, "heading": heading,
             "eta_heard": float(snap.eta[i])} | dict.fromkeys(_READING_KEYS)
        )  # fmt: skip
    return {
        "cycle": snap.cycle,
        "time": snap.time,
        "collisions": snap.collisions,
        "end": True,
        "robots": robots,
    }


# the fields of a /state robot that the end message has no value for
_READING_KEYS = (
    "sound", "sound_self", "sound_nonself", "ir", "light", "inputs", "neurons", "wheels",
)  # fmt: skip


def trial_message(log: TrialTrace) -> dict:
    """The /trial message: what the trial was and how it ended."""
    r = log.result
    return {
        "env": log.env,
        "seed": log.seed,
        "start": start_name(log.start),
        "cycles": int(r["cycles"]),
        "fitness": float(r["fitness"]),
        "parts": r["parts"],
        "success": bool(r["success"]),
        "end": r["end"],
        "final_distance": float(r["final_distance"]),
        "light": _floats(log.light_xy),
        "genes": _floats(log.genes),
        "config": log.config.to_dict(),
    }


# Foxglove well-known messages, JSON encoding (times as {"sec", "nsec"}).
def _time(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}


def _vec(x: float, y: float, z: float) -> dict:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _yaw_quat(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> dict:
    return {"position": _vec(x, y, z), "orientation": _yaw_quat(yaw)}


def _color(rgba) -> dict:
    r, gr, b, a = (float(v) for v in rgba)
    return {"r": r, "g": gr, "b": b, "a": a}


def _entity(ns: int, frame: str, eid: str, locked: bool, **prims) -> dict:
    ent = {
        "timestamp": _time(ns),
        "frame_id": frame,
        "id": eid,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": locked,
        "metadata": [],
    }
    for key in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        ent[key] = prims.get(key, [])
    return ent


def arena_boxes(env: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, centre (3,), full size (3,)) of every drawn wall box of the render scene."""
    model = cached_scene(env, render=True).model
    boxes = []
    for gid in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid) or ""
        if model.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX or "/" in name:
            continue  # robots' geoms carry their prefix; the arena's boxes are the walls
        boxes.append((name, model.geom_pos[gid].copy(), 2.0 * model.geom_size[gid]))
    return boxes


def arena_update(env: str, light_xy: np.ndarray) -> dict:
    """foxglove.SceneUpdate of the static arena: walls, the light and its 0.10 m zone."""
    cubes = [
        {"pose": _pose(*c), "size": _vec(*s), "color": _color((*WALL_COLOR, 1.0))}
        for _, c, s in arena_boxes(env)
    ]
    lx, ly = (float(v) for v in light_xy)
    d = 2.0 * LIGHT_REACHED
    light = {
        "spheres": [
            {
                "pose": _pose(lx, ly, 0.2),
                "size": _vec(0.06, 0.06, 0.06),
                "color": _color(LIGHT_RGBA),
            }
        ],
        "cylinders": [
            {
                "pose": _pose(lx, ly, 0.001),
                "size": _vec(d, d, 0.002),
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": _color((*LIGHT_RGBA[:3], 0.35)),
            }
        ],
    }
    return {
        "deletions": [],
        "entities": [
            _entity(0, WORLD_FRAME, "walls", False, cubes=cubes),
            _entity(0, WORLD_FRAME, "light", False, **light),
        ],
    }


def restamp(update: dict, ns: int) -> dict:
    """The same scene update with its entities stamped `ns`."""
    return {
        "deletions": update["deletions"],
        "entities": [{**e, "timestamp": _time(ns)} for e in update["entities"]],
    }


def robots_update(log: TrialTrace, k: int, ns: int) -> dict:
    """foxglove.SceneUpdate of the robots at row k (k = T: the end), each in its own frame."""
    r = ROBOT_RADIUS
    entities = []
    snap = log.snapshot(k)
    for i, (name, kind) in enumerate(zip(log.layout.names, snap.kinds, strict=True)):
        eta = float(snap.eta[i])
        sd = 2.0 * float(speaker_radius(eta))
        entities.append(
            _entity(
                ns,
                name,
                name,
                True,
                cylinders=[
                    {
                        "pose": _pose(0.0, 0.0, 0.058),
                        "size": _vec(2 * r, 2 * r, 0.09),
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": _color(KIND_RGBA[kind]),
                    },
                    {
                        "pose": _pose(0.0, 0.0, 0.105),
                        "size": _vec(sd, sd, 0.004),
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": _color(eta_rgba(eta)),
                    },
                ],
                arrows=[
                    {
                        "pose": _pose(0.0, 0.0, 0.11),
                        "shaft_length": 0.05,
                        "shaft_diameter": 0.01,
                        "head_length": 0.025,
                        "head_diameter": 0.025,
                        "color": _color(HEADING_RGBA),
                    }
                ],
                texts=[
                    {
                        "pose": _pose(0.0, 0.0, 0.16),
                        "billboard": True,
                        "font_size": 14.0,
                        "scale_invariant": True,
                        "color": _color((0.0, 0.0, 0.0, 1.0)),
                        "text": f"{name} R_{kind} eta {eta:.2f}",
                    }
                ],
            )
        )
    return {"deletions": [], "entities": entities}


def frame_transform(log: TrialTrace, k: int, i: int, ns: int) -> dict:
    """foxglove.FrameTransform world -> robot i at row k (k = T: the end)."""
    x, y, yaw = (float(v) for v in log.snapshot(k).pose[i])
    return {
        "timestamp": _time(ns),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": log.layout.names[i],
        "translation": _vec(x, y, 0.0),
        "rotation": _yaw_quat(yaw),
    }


# ----------------------------------------------------------------------------------------------
# JSON schemas of /state and /trial (the Foxglove channels use the SDK's own schemas)
def _obj(props: dict, title: str | None = None, **extra) -> dict:
    out: dict[str, Any] = {"type": "object", "properties": props}
    if title:
        out["title"] = title
    out.update(extra)
    return out


_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


def _array(items: dict, n: int | None = None, nullable: bool = False) -> dict:
    a: dict[str, Any] = {"type": ["array", "null"] if nullable else "array", "items": items}
    if n is not None:
        a["minItems"] = a["maxItems"] = n
    return a


def state_schema(n_robots: int = N_ROBOTS, n_state: int = ctrnn.N_NEURONS) -> dict:
    """The JSON schema of /state (swarmjoco.State): `n_robots` robots, each with a
    controller state of `n_state` numbers."""
    pair = _array(_NUM, 2, nullable=True)  # null: the end message takes no readings
    robot = _obj(
        {
            "name": _STR,
            "kind": {"type": "string", "enum": ["IR", "AL"]},
            "x": {"type": "number", "description": "m, world frame"},
            "y": {"type": "number", "description": "m, world frame"},
            "heading": {"type": "number", "description": "rad, world frame, continuous"},
            "eta_heard": {
                "type": "number",
                "description": "intensity the loudspeaker emits while this message's readings "
                "are taken, i.e. the one emitted in the previous cycle (0 before the first)",
            },
            "sound": {**pair, "description": "[S1, S2] as the network read them"},
            "sound_self": {**pair, "description": "[S1, S2] self component, noise-free"},
            "sound_nonself": {**pair, "description": "[S1, S2] non-self component, noise-free"},
            "ir": {
                **_array(_NUM, 12, nullable=True),
                "description": "robots carrying IR (R_IR), IR_USED order",
            },
            "light": {
                **_array(_NUM, 2, nullable=True),
                "description": "[AL1, AL2], robots carrying light sensors (R_AL) only",
            },
            "inputs": {**_array(_NUM, 6, nullable=True), "description": "network inputs N1..N6"},
            "neurons": {
                **_array(_NUM, n_state, nullable=True),
                "description": "the controller's state after the update (the CTRNN's 14 cell "
                "potentials; the heuristic's memory)",
            },
            "wheels": {
                **_array(_NUM, 2, nullable=True),
                "description": "[left, right] commanded, m/s",
            },
        },
        required=["name", "kind", "x", "y", "heading", "eta_heard", "sound", "inputs", "wheels"],
    )
    return _obj(
        {
            "cycle": _INT,
            "time": {"type": "number", "description": "s of simulated time of the poses"},
            "collisions": {"type": "integer", "description": "cumulative C before this cycle"},
            "end": {
                "type": "boolean",
                "description": "true on the one message after the last cycle: the poses and C "
                "the trial ended with (its readings, inputs, neurons and wheels are null)",
            },
            "robots": _array(robot, n_robots),
        },
        "swarmjoco.State",
        description="One control cycle of a swarmjoco trial (readings at the poses given)",
        required=["cycle", "time", "collisions", "robots"],
    )


def trial_schema(n_params: int = ctrnn.N_GENES) -> dict:
    """The JSON schema of /trial (swarmjoco.Trial), of a controller of `n_params`
    parameters."""
    return _obj(
        {
            "env": {"type": "string", "enum": ["L", "R"]},
            "seed": _INT,
            "start": {"type": "string", "description": "P1..P12 or random"},
            "cycles": _INT,
            "fitness": {"type": "number", "description": "cm"},
            "parts": {"type": "object"},
            "success": _BOOL,
            "end": _STR,
            "final_distance": {"type": "number", "description": "m, centroid to light"},
            "light": _array(_NUM, 2),
            "genes": {
                **_array(_NUM, n_params),
                "description": "the controller's parameters (the CTRNN's 84 genes in [0, 1])",
            },
            "config": {"type": "object"},
        },
        "swarmjoco.Trial",
        description="How a swarmjoco trial was set up and how it ended",
        required=["env", "seed", "start", "cycles", "fitness", "success", "end"],
    )

"""MCAP recordings of one trial: Foxglove and JSON messages, their schemas, the writer, the reader.

`write_mcap` stores a `swarmjoco.trace.TrialTrace` as an MCAP file whose log time is simulated
time; `read_mcap` reads one back with the `mcap` reader alone, as its messages (`McapRecording`),
and `McapRecording.trace()` turns those back into a `TrialTrace` (what `swarmjoco.replay` plots).

Channels of a recording (/state and /trial: JSON messages with JSON schemas; /tf and /scene/*:
Foxglove's own protobuf schemas, written by the foxglove-sdk, as Foxglove's 3D panel reads them):
  /state  swarmjoco.State, one per control cycle: poses, the eta heard, every reading, network
          input, cell potential and wheel command of each robot (three for the paper's team,
          N for a team of N: robot0 .. robot{N-1}); then one more at the end ("end": true):
          the poses and C after the last cycle, with no readings (null).
  /trial  swarmjoco.Trial, one at the end: environment, seed, start, fitness and its parts, ...
  /tf     foxglove.FrameTransform, one per robot and cycle, and at the end: world -> robot<i>.
  /scene/arena   foxglove.SceneUpdate, at time 0 and every 10 s: walls (cubes), the light
          (sphere) and the 0.10 m zone around it (cylinder).
  /scene/robots  foxglove.SceneUpdate, per cycle and at the end: each robot's body (cylinder,
          R_IR dark, R_AL white), heading (arrow), loudspeaker (cylinder coloured and sized by
          the eta it emits at those poses: eta_heard) and label.

Time: the /state message of cycle t holds the poses at the start of cycle t, i.e. at simulated
time (t - 1) * 0.1 s, and that is its log time; every reading in it was taken at those poses,
the sound with the eta emitted in cycle t - 1 (the field "eta_heard"; recordings made before the
field was renamed call it "eta"). /trial is logged at the end of the last cycle, T * 0.1 s, with
the end /state (cycle T + 1, the one that would start there; its C is the trial's, which the
last cycle's /state, counted before that cycle, may not reach yet) and the end poses on /tf and
/scene/robots. Recordings made before the end message was written end on the last cycle's.

The channels are `TrialChannels`, the same for a file (`write_mcap`) and for a live stream to
Foxglove (`swarmjoco.live`): the foxglove-sdk logs every message to the sinks of its context, an
MCAP writer or a WebSocket server. Recordings made before the Foxglove channels used the SDK's
schemas (JSON there too) are read back alike.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from swarmjoco import geometry as g
from swarmjoco import task as tk
from swarmjoco.controllers import ctrnn
from swarmjoco.figures import (
    HEADING_RGBA,
    KIND_RGBA,
    LIGHT_RGBA,
    WALL_COLOR,
    eta_rgba,
    speaker_radius,
)
from swarmjoco.io import atomic_output
from swarmjoco.scene import cached_scene
from swarmjoco.trace import TrialTrace

NS_PER_CYCLE = 100_000_000  # one control cycle (0.1 s) in nanoseconds of log time
assert NS_PER_CYCLE == round(g.CONTROL_DT * 1e9)

STATE_TOPIC, TRIAL_TOPIC = "/state", "/trial"
TF_TOPIC, ARENA_TOPIC, ROBOTS_TOPIC = "/tf", "/scene/arena", "/scene/robots"
WORLD_FRAME = "world"
# The static arena is sent again every 100 cycles (10 s), so that a player that shows only the
# latest message of each topic before the playhead finds it wherever one seeks.
ARENA_PERIOD = 100


class RecordingError(ValueError):
    """An MCAP file that cannot be read as a swarmjoco recording."""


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
    lay = log.layout
    kinds = lay.kinds_at(int(log.cycle[k]))
    for i, (name, kind) in enumerate(zip(lay.names, kinds, strict=True)):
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
    d = 2.0 * tk.LIGHT_REACHED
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


def _restamp(update: dict, ns: int) -> dict:
    """The same scene update with its entities stamped `ns`."""
    return {
        "deletions": update["deletions"],
        "entities": [{**e, "timestamp": _time(ns)} for e in update["entities"]],
    }


def robots_update(log: TrialTrace, k: int, ns: int) -> dict:
    """foxglove.SceneUpdate of the robots at row k (k = T: the end), each in its own frame."""
    r = g.ROBOT_RADIUS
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


def _state_schema(n_robots: int = g.N_ROBOTS, n_state: int = ctrnn.N_NEURONS) -> dict:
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


def _trial_schema(n_params: int = ctrnn.N_GENES) -> dict:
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


# ----------------------------------------------------------------------------------------------
# Writing
def _json_bytes(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def foxglove_sdk():
    """foxglove-sdk's module and its message classes (imported when a recording is made)."""
    import warnings

    with warnings.catch_warnings():  # foxglove.schemas' deprecation notice, of a module unused
        warnings.simplefilter("ignore", DeprecationWarning)
        import foxglove
        from foxglove import messages

    return foxglove, messages


def _field_types(m) -> dict:
    """The foxglove.messages class of each message-valued field these recordings use."""
    return {
        "entities": m.SceneEntity,
        "deletions": m.SceneEntityDeletion,
        "timestamp": m.Timestamp,
        "lifetime": m.Duration,
        "metadata": m.KeyValuePair,
        "arrows": m.ArrowPrimitive,
        "cubes": m.CubePrimitive,
        "spheres": m.SpherePrimitive,
        "cylinders": m.CylinderPrimitive,
        "lines": m.LinePrimitive,
        "triangles": m.TriangleListPrimitive,
        "texts": m.TextPrimitive,
        "models": m.ModelPrimitive,
        "pose": m.Pose,
        "position": m.Vector3,
        "orientation": m.Quaternion,
        "rotation": m.Quaternion,
        "translation": m.Vector3,
        "size": m.Vector3,
        "color": m.Color,
    }


def to_sdk(cls, fields: dict, types: dict):
    """A Foxglove message (foxglove.messages `cls`) from its JSON form (the dicts above)."""
    kwargs = {}
    for key, value in fields.items():
        kind = types.get(key)
        if kind is None:
            kwargs[key] = value
        elif isinstance(value, list):
            kwargs[key] = [to_sdk(kind, v, types) for v in value]
        else:
            kwargs[key] = to_sdk(kind, value, types)
    return cls(**kwargs)


class TrialChannels:
    """The channels of a recording in a foxglove-sdk context: whatever sinks the context has (an
    MCAP file, a WebSocket server) receive every message.

    `cycle(log, k, ns)` logs row k at log time `ns` (/tf, /scene/robots, /state, and /scene/arena
    every ARENA_PERIOD rows); `end(log, ns)` the state after the last cycle (/tf, /scene/robots
    and the end /state); `trial(log, ns)` logs /trial; `arena(log, ns)` the static scene alone.
    """

    def __init__(
        self,
        n_robots: int,
        context=None,
        n_state: int = ctrnn.N_NEURONS,
        n_params: int = ctrnn.N_GENES,
    ):
        foxglove, m = foxglove_sdk()
        from foxglove.channels import FrameTransformChannel, SceneUpdateChannel

        self.m, self.types = m, _field_types(m)

        def json_channel(topic: str, name: str, schema: dict):
            sdk_schema = foxglove.Schema(name=name, encoding="jsonschema", data=_json_bytes(schema))
            return foxglove.Channel(
                topic, schema=sdk_schema, message_encoding="json", context=context
            )

        self.state = json_channel(STATE_TOPIC, "swarmjoco.State", _state_schema(n_robots, n_state))
        self.trial_channel = json_channel(TRIAL_TOPIC, "swarmjoco.Trial", _trial_schema(n_params))
        self.tf = FrameTransformChannel(TF_TOPIC, context=context)
        self.arena_channel = SceneUpdateChannel(ARENA_TOPIC, context=context)
        self.robots = SceneUpdateChannel(ROBOTS_TOPIC, context=context)
        self._arena: tuple[str, dict] | None = None

    def cycle(self, log: TrialTrace, k: int, ns: int, arena: bool | None = None) -> None:
        """Row k of `log` at log time `ns`; `arena` (default: every ARENA_PERIOD rows) sends the
        static arena too."""
        if arena is None:
            arena = k % ARENA_PERIOD == 0
        if arena:
            self.arena(log, ns)
        self._poses(log, k, ns)
        self.state.log(_json_bytes(state_message(log, k)), log_time=ns)

    def end(self, log: TrialTrace, ns: int) -> None:
        """The state after the last cycle at log time `ns` (nothing if the trace lacks it)."""
        if not log.has_end:
            return
        self._poses(log, log.n_cycles, ns)
        self.state.log(_json_bytes(end_message(log)), log_time=ns)

    def _poses(self, log: TrialTrace, k: int, ns: int) -> None:
        """/tf and /scene/robots of snapshot k."""
        m, types = self.m, self.types
        for i in range(log.n_robots):
            tf = frame_transform(log, k, i, ns)
            self.tf.log(to_sdk(m.FrameTransform, tf, types), log_time=ns)
        self.robots.log(to_sdk(m.SceneUpdate, robots_update(log, k, ns), types), log_time=ns)

    def arena_update(self, log: TrialTrace) -> dict:
        """The static arena of `log`'s environment (`arena_update`), kept for the next calls."""
        cached = self._arena
        if cached is None or cached[0] != log.env:
            cached = self._arena = (log.env, arena_update(log.env, log.light_xy))
        return cached[1]

    def arena(self, log: TrialTrace, ns: int) -> None:
        """The static arena of `log`'s environment (walls, light) at log time `ns`."""
        update = _restamp(self.arena_update(log), ns)
        self.arena_channel.log(to_sdk(self.m.SceneUpdate, update, self.types), log_time=ns)

    def trial(self, log: TrialTrace, ns: int) -> None:
        self.trial_channel.log(_json_bytes(trial_message(log)), log_time=ns)

    def close(self) -> None:
        for ch in (self.state, self.trial_channel, self.tf, self.arena_channel, self.robots):
            ch.close()


def controller_sizes(log: TrialTrace) -> tuple[int, int]:
    """The sizes of a trial's controller state and parameters (the CTRNN: 14 and 84)."""
    return int(log.neurons.shape[-1]), int(np.size(log.genes))


def write_mcap(log: TrialTrace, path: str | Path) -> Path:
    """Write `log` as an MCAP file at `path`, atomically (a temporary file, then a rename)."""
    foxglove, _ = foxglove_sdk()
    path = Path(path)
    with atomic_output(path) as tmp:
        context = foxglove.Context()  # its own: nothing else logs into this file
        writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=context)
        try:
            channels = TrialChannels(log.n_robots, context, *controller_sizes(log))
            for k in range(log.n_cycles):
                channels.cycle(log, k, int(log.cycle[k] - 1) * NS_PER_CYCLE)
            end_ns = int(log.result["cycles"]) * NS_PER_CYCLE
            channels.end(log, end_ns)
            channels.trial(log, end_ns)
        finally:
            writer.close()
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
    return path


# ----------------------------------------------------------------------------------------------
# Reading
_STATE_KEYS = ("x", "y", "heading", "eta_heard", "sound", "wheels", "inputs")


@dataclass
class McapRecording:
    """A recording read back: the /state messages of the cycles in order, /trial, the arena
    scene and the end /state (None in a recording made before it was written, or unfinished)."""

    states: list[dict]
    trial: dict | None
    arena: dict | None
    topics: dict[str, int]  # message count per topic
    end: dict | None = None

    def array(self, key: str) -> np.ndarray:
        """(T, N, ...) of a per-robot /state field; a null field (ir of R_AL, ...) reads NaN."""
        width = {"ir": 12, "light": 2}.get(key)
        out = [
            [np.full(width, np.nan) if width and r[key] is None else r[key] for r in s["robots"]]
            for s in self.states
        ]
        return np.array(out, dtype=float)

    @property
    def pose(self) -> np.ndarray:
        return np.stack([self.array("x"), self.array("y"), self.array("heading")], axis=-1)

    def light_xy(self) -> np.ndarray | None:
        """The light from /trial, or (an unfinished recording) from the arena's sphere."""
        light = (self.trial or {}).get("light")
        for ent in (self.arena or {}).get("entities", []) if light is None else ():
            for sph in ent.get("spheres", []):
                light = [sph["pose"]["position"]["x"], sph["pose"]["position"]["y"]]
        return None if light is None else np.array(light, dtype=float)

    def env(self) -> str:
        """The environment: from /trial, else the one whose light the arena shows."""
        if self.trial and self.trial.get("env") in g.ENVS:
            return self.trial["env"]
        light = self.light_xy()
        if light is not None:
            for env, xy in g.LIGHT_POSITIONS.items():
                if np.allclose(light, xy):
                    return env
        raise RecordingError("the recording says neither its environment nor where its light is")

    def trace(self) -> TrialTrace:
        """The trial as a `TrialTrace`. eta_emitted is the next cycle's eta_heard (the last
        cycle's: the end message's; NaN in a recording without one), the end poses and C those
        of the end message. Without /trial (an unfinished recording) seed, start, config and
        genes are unknown: -1, None, the defaults, NaN."""
        t = self.trial or {}
        heard = self.array("eta_heard")
        emitted = np.full_like(heard, np.nan)
        emitted[:-1] = heard[1:]
        end_pose = end_collisions = None
        if self.end is not None:  # the end's eta is the one emitted in the last cycle
            robots = self.end["robots"]
            emitted[-1] = [r["eta_heard"] for r in robots]
            end_pose = np.array([[r["x"], r["y"], r["heading"]] for r in robots], dtype=float)
            end_collisions = int(self.end["collisions"])
        config = tk.TaskConfig(**t["config"]) if isinstance(t.get("config"), dict) else None
        if config is None:  # the team the first message names; hardware unknown: the paper's
            config = tk.TaskConfig(team=tuple(r["kind"] for r in self.states[0]["robots"]))
        lay = config.layout
        ir = self.array("ir")[:, list(lay.ir_sensing)]
        if lay.is_paper:
            light = self.array("light")[:, g.AL_ROBOT]
        else:
            light = self.array("light")[:, list(lay.al_sensing)]
        start = t.get("start", "random")
        keys = ("fitness", "parts", "end", "cycles", "final_distance", "success")
        result = {k: t[k] for k in keys if k in t}
        return TrialTrace(
            env=self.env(),
            seed=int(t.get("seed", -1)),
            start=tk.parse_start(start),
            config=config,
            genes=np.array(t.get("genes", [np.nan] * 84), dtype=float),
            cycle=np.array([s["cycle"] for s in self.states], dtype=int),
            pose=self.pose,
            eta_heard=heard,
            eta_emitted=emitted,
            ir=ir,
            light=light,
            sound=self.array("sound"),
            sound_self=self.array("sound_self"),
            sound_nonself=self.array("sound_nonself"),
            inputs=self.array("inputs"),
            neurons=self.array("neurons"),
            wheels=self.array("wheels"),
            collisions=np.array([s["collisions"] for s in self.states], dtype=int),
            result=result,
            end_pose=end_pose,
            end_collisions=end_collisions,
        )


def read_mcap(path: str | Path) -> McapRecording:
    """Read a swarmjoco recording back with the mcap reader; RecordingError if it is not one."""
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    states: list[dict] = []
    trial = arena = end = None
    topics: dict[str, int] = {}
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                topics[channel.topic] = topics.get(channel.topic, 0) + 1
                if channel.topic not in (STATE_TOPIC, TRIAL_TOPIC, ARENA_TOPIC):
                    continue
                obj = decode_message(_schema, channel, message.data)
                if channel.topic == STATE_TOPIC and isinstance(obj, dict) and obj.get("end"):
                    end = obj
                elif channel.topic == STATE_TOPIC:
                    states.append(obj)
                elif channel.topic == TRIAL_TOPIC:
                    trial = obj
                else:
                    arena = obj
    except OSError:
        raise
    except Exception as exc:
        # The mcap reader raises McapError, struct.error, EOFError, zstd or JSON errors on a
        # damaged or foreign file: all of them mean "not a recording".
        raise RecordingError(f"{path}: not a readable MCAP recording ({_reason(exc)})") from None
    if not states:
        raise RecordingError(f"{path}: no {STATE_TOPIC} messages: not a swarmjoco recording")
    try:
        n_robots = len(states[0]["robots"])
        for s in states if end is None else [*states, end]:
            if len(s["robots"]) != n_robots or n_robots < 2:
                raise KeyError("robots")
            for r in s["robots"]:
                if "eta_heard" not in r and "eta" in r:  # written before the field was renamed
                    r["eta_heard"] = r.pop("eta")
                for key in _STATE_KEYS if s is not end else _STATE_KEYS[:4]:
                    r[key]  # noqa: B018 - presence check
    except (KeyError, TypeError) as exc:
        raise RecordingError(f"{path}: malformed {STATE_TOPIC} message (field {exc})") from None
    return McapRecording(states=states, trial=trial, arena=arena, topics=topics, end=end)


def decode_message(schema, channel, data: bytes) -> dict:
    """A message of a recording as a dict: JSON as it is, protobuf (the Foxglove channels) decoded
    with the schema the file holds, in the JSON form (times as {"sec", "nsec"})."""
    if channel.message_encoding == "json":
        return json.loads(data)
    if channel.message_encoding == "protobuf" and schema is not None:
        return proto_dict(_proto_class(schema.name, schema.data).FromString(data))
    raise RecordingError(f"{channel.topic}: cannot decode {channel.message_encoding!r} messages")


_PROTO_CLASSES: dict[tuple[str, bytes], Any] = {}


def _proto_class(name: str, descriptor_set: bytes):
    """The protobuf message class `name` of a schema's FileDescriptorSet (data, not code)."""
    key = (name, descriptor_set)
    if key not in _PROTO_CLASSES:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        files = list(descriptor_pb2.FileDescriptorSet.FromString(descriptor_set).file)
        pool = descriptor_pool.DescriptorPool()
        while files:  # dependencies first, whatever order the set lists them in
            known = {f.name for f in files}
            ready = [f for f in files if not set(f.dependency) & known]
            if not ready:
                raise RecordingError(f"schema {name}: its file descriptors depend on each other")
            for f in ready:
                pool.Add(f)
                files.remove(f)
        _PROTO_CLASSES[key] = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    return _PROTO_CLASSES[key]


def proto_dict(msg) -> dict:
    """A protobuf message as the JSON form of the Foxglove schemas (every field present)."""
    full = msg.DESCRIPTOR.full_name
    if full in ("google.protobuf.Timestamp", "google.protobuf.Duration"):
        return {"sec": int(msg.seconds), "nsec": int(msg.nanos)}
    out = {}
    for f in msg.DESCRIPTOR.fields:
        value = getattr(msg, f.name)
        repeated = f.is_repeated if hasattr(f, "is_repeated") else f.label == f.LABEL_REPEATED
        if f.message_type is not None:
            out[f.name] = [proto_dict(v) for v in value] if repeated else proto_dict(value)
        else:
            out[f.name] = list(value) if repeated else value
    return out


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__

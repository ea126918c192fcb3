"""Recordings of one trial: its per-cycle log, MCAP files (JSON, Foxglove channels), replay plots.

`simulate_trial` runs one trial on the engine and keeps what its observer sees every cycle
(a `TrialLog`); `write_mcap` stores that log as an MCAP file whose log time is simulated time;
`read_mcap` reads one back with the `mcap` reader alone; `replay_plots` draws the trajectory and
the sensor traces of a recording as PNG files. The video renderer (swarmjoco.rendering) draws
from the same `TrialLog`.

Channels of a recording (every message JSON, every schema a JSON schema):
  /state  swarmjoco.State, one per control cycle: poses, the eta the sound readings used, every
          reading, network input, cell potential and wheel command of the three robots.
  /trial  swarmjoco.Trial, one at the end: environment, seed, start, fitness and its parts, ...
  /tf     foxglove.FrameTransform, one per robot and cycle: world -> robot<i>.
  /scene/arena   foxglove.SceneUpdate, at time 0 and every 10 s: walls (cubes), the light
          (sphere) and the 0.10 m zone around it (cylinder).
  /scene/robots  foxglove.SceneUpdate, per cycle: each robot's body (cylinder, R_IR dark, R_AL
          white), heading (arrow), loudspeaker (cylinder coloured and sized by eta) and label.

Time: the /state message of cycle t holds the poses at the start of cycle t, i.e. at simulated
time (t - 1) * 0.1 s, and that is its log time; every reading in it was taken at those poses,
the sound with the eta emitted in cycle t - 1 (the field "eta"). /trial is logged at the end of
the last cycle, T * 0.1 s.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from swarmjoco import geometry as g
from swarmjoco import task as tk
from swarmjoco.engine import Engine, Trial
from swarmjoco.scene import cached_scene, check_env

NS_PER_CYCLE = 100_000_000  # one control cycle (0.1 s) in nanoseconds of log time
assert NS_PER_CYCLE == round(g.CONTROL_DT * 1e9)

STATE_TOPIC, TRIAL_TOPIC = "/state", "/trial"
TF_TOPIC, ARENA_TOPIC, ROBOTS_TOPIC = "/tf", "/scene/arena", "/scene/robots"
WORLD_FRAME = "world"
# The static arena is sent again every 100 cycles (10 s), so that a player that shows only the
# latest message of each topic before the playhead finds it wherever one seeks.
ARENA_PERIOD = 100

KIND_RGBA = {"IR": (0.35, 0.35, 0.40, 1.0), "AL": (0.95, 0.95, 0.92, 1.0)}  # as in the scene
HEADING_RGBA = (1.0, 0.45, 0.0, 1.0)
LIGHT_RGBA = (1.0, 0.85, 0.1, 1.0)


class RecordingError(ValueError):
    """An MCAP file that cannot be read as a swarmjoco recording."""


def start_name(start: int | None) -> str:
    """0..11 -> 'P1'..'P12'; None -> 'random' (the inverse of task.parse_start)."""
    return "random" if start is None else f"P{start + 1}"


def eta_rgba(eta: np.ndarray) -> np.ndarray:
    """Colour of a loudspeaker emitting eta in [0, 1]: dark blue (silent) to bright magenta."""
    e = np.clip(np.asarray(eta, dtype=float), 0.0, 1.0)[..., None]
    lo, hi = np.array([0.10, 0.12, 0.30, 1.0]), np.array([1.0, 0.10, 0.85, 1.0])
    return (1.0 - e) * lo + e * hi


def speaker_radius(eta: np.ndarray) -> np.ndarray:
    """Drawn radius (m) of a loudspeaker emitting eta: 0.010 m when silent, 0.036 m at eta = 1."""
    return 0.010 + 0.026 * np.clip(np.asarray(eta, dtype=float), 0.0, 1.0)


# ----------------------------------------------------------------------------------------------
# The per-cycle log of one trial
@dataclass
class TrialLog:
    """Everything the engine's observer saw in one trial, cycle by cycle (arrays over T cycles).

    Row k is cycle k + 1: poses at its start, the readings taken at those poses (sound with
    `eta`, the intensities emitted the cycle before), the network update and its outputs.
    """

    env: str
    seed: int
    start: int | None
    config: tk.TaskConfig
    genes: np.ndarray  # (84,)
    light_xy: np.ndarray  # (2,) m
    cycle: np.ndarray  # (T,) 1..T
    pose: np.ndarray  # (T, 3, 3) x, y (m), heading (rad, the yaw joint: continuous, not wrapped)
    eta: np.ndarray  # (T, 3) eta the sound readings used (emitted in the previous cycle)
    eta_out: np.ndarray  # (T, 3) eta emitted in this cycle
    ir: np.ndarray  # (T, 2, 12) readings of the two R_IR (after noise if noise is on)
    light: np.ndarray  # (T, 2) AL1, AL2 of R_AL
    sound: np.ndarray  # (T, 3, 2) S1, S2 (after noise if on)
    sound_self: np.ndarray  # (T, 3, 2) noise-free components
    sound_nonself: np.ndarray  # (T, 3, 2)
    inputs: np.ndarray  # (T, 3, 6)
    neurons: np.ndarray  # (T, 3, 14) after the update
    wheels: np.ndarray  # (T, 3, 2) commanded m/s
    collisions: np.ndarray  # (T,) C counted before cycle t (at these poses)
    result: dict = field(default_factory=dict)  # Results.record(i) plus "success"

    @property
    def n_cycles(self) -> int:
        return int(self.cycle.shape[0])

    @property
    def time(self) -> np.ndarray:
        """(T,) simulated time (s) of each row's poses: (t - 1) * 0.1."""
        return (self.cycle - 1) * g.CONTROL_DT


_INFO_KEYS = (
    "pose",
    "eta_heard",
    "eta",
    "ir",
    "light",
    "sound",
    "sound_self",
    "sound_nonself",
    "inputs",
    "neurons",
    "wheels",
)


def task_config(
    cycles: int = 4000, noise: bool = True, mode: str = "evolution", early_end: bool = True
) -> tk.TaskConfig:
    """The task rules of a rendered or recorded trial.

    Evolution rules by default: the trial stops when the group reaches the light, is lost or has
    collided more than four times (early_end), so a video shows the collisions it pays for;
    mode='postevaluation' stops it at the first collision instead.
    """
    return tk.TaskConfig(mode=mode, cycles=int(cycles), noise=bool(noise), early_end=early_end)


def simulate_trial(
    genes: np.ndarray,
    env: str,
    seed: int = 0,
    start: int | None = None,
    config: tk.TaskConfig | None = None,
    engine: Engine | None = None,
) -> TrialLog:
    """Run one trial on the engine and keep everything its observer reports, every cycle.

    Args:
      genes: (84,) genotype.
      env: 'L' or 'R'.
      seed: the trial seed (start, noise).
      start: None for a random start, 0..11 for P1..P12.
      config: task rules; `task_config()` by default (evolution rules, 4,000 cycles, noise on).
      engine: an engine to reuse.
    """
    check_env(env)
    config = config or task_config()
    genes = np.asarray(genes, dtype=float).reshape(-1)
    engine = engine or Engine(nthread=1)
    rows: dict[str, list[np.ndarray]] = {k: [] for k in _INFO_KEYS}
    cycles: list[int] = []
    collisions: list[int] = []
    counted = [0]  # C after the previous cycle = C before this one

    def observe(cycle: int, info: dict) -> None:
        row = int(np.flatnonzero(info["trials"] == 0)[0])
        cycles.append(cycle)
        for k in _INFO_KEYS:
            rows[k].append(np.array(info[k][row], dtype=float))
        collisions.append(counted[0])
        counted[0] = int(info["collisions"][row])

    results = engine.run(
        genes[None], [Trial(0, env, int(seed), start)], config=config, observer=observe
    )
    record = results.record(0)
    record["success"] = bool(
        record["final_distance"] < tk.LIGHT_REACHED and record["parts"]["collisions"] == 0
    )
    arr = {k: np.stack(v) for k, v in rows.items()}
    return TrialLog(
        env=env,
        seed=int(seed),
        start=start,
        config=config,
        genes=genes.copy(),
        light_xy=np.array(g.LIGHT_POSITIONS[env], dtype=float),
        cycle=np.array(cycles, dtype=int),
        pose=arr["pose"],
        eta=arr["eta_heard"],
        eta_out=arr["eta"],
        ir=arr["ir"],
        light=arr["light"],
        sound=arr["sound"],
        sound_self=arr["sound_self"],
        sound_nonself=arr["sound_nonself"],
        inputs=arr["inputs"],
        neurons=arr["neurons"],
        wheels=arr["wheels"],
        collisions=np.array(collisions, dtype=int),
        result=record,
    )


# ----------------------------------------------------------------------------------------------
# Messages
def _floats(a: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(a).reshape(-1)]


def state_message(log: TrialLog, k: int) -> dict:
    """The /state message of row k (cycle k + 1)."""
    robots = []
    for i, (name, kind) in enumerate(zip(g.ROBOT_NAMES, g.ROBOT_KINDS, strict=True)):
        x, y, heading = (float(v) for v in log.pose[k, i])
        robots.append(
            {
                "name": name,
                "kind": kind,
                "x": x,
                "y": y,
                "heading": heading,
                "eta": float(log.eta[k, i]),
                "sound": _floats(log.sound[k, i]),
                "sound_self": _floats(log.sound_self[k, i]),
                "sound_nonself": _floats(log.sound_nonself[k, i]),
                "ir": _floats(log.ir[k, g.IR_ROBOTS.index(i)]) if kind == "IR" else None,
                "light": _floats(log.light[k]) if kind == "AL" else None,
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


def trial_message(log: TrialLog) -> dict:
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
        {"pose": _pose(*c), "size": _vec(*s), "color": _color((0.42, 0.30, 0.22, 1.0))}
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
                "color": _color((1.0, 0.85, 0.1, 0.35)),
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


def robots_update(log: TrialLog, k: int, ns: int) -> dict:
    """foxglove.SceneUpdate of the three robots at row k, each drawn in its own frame."""
    r = g.ROBOT_RADIUS
    entities = []
    for i, (name, kind) in enumerate(zip(g.ROBOT_NAMES, g.ROBOT_KINDS, strict=True)):
        eta = float(log.eta[k, i])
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


def frame_transform(log: TrialLog, k: int, i: int, ns: int) -> dict:
    """foxglove.FrameTransform world -> robot i at row k."""
    x, y, yaw = (float(v) for v in log.pose[k, i])
    return {
        "timestamp": _time(ns),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": g.ROBOT_NAMES[i],
        "translation": _vec(x, y, 0.0),
        "rotation": _yaw_quat(yaw),
    }


# ----------------------------------------------------------------------------------------------
# JSON schemas. The swarmjoco ones describe /state and /trial; the Foxglove ones are the subset of
# Foxglove's well-known schemas (same names and fields) that these recordings use.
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


def _fox_schemas() -> dict[str, dict]:
    time = _obj({"sec": _INT, "nsec": _INT}, "time")
    vec3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM}, "foxglove.Vector3")
    quat = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM}, "foxglove.Quaternion")
    pose = _obj({"position": vec3, "orientation": quat}, "foxglove.Pose")
    color = _obj({"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM}, "foxglove.Color")
    cube = _obj({"pose": pose, "size": vec3, "color": color}, "foxglove.CubePrimitive")
    sphere = _obj({"pose": pose, "size": vec3, "color": color}, "foxglove.SpherePrimitive")
    cylinder = _obj(
        {"pose": pose, "size": vec3, "bottom_scale": _NUM, "top_scale": _NUM, "color": color},
        "foxglove.CylinderPrimitive",
    )
    arrow = _obj(
        {
            "pose": pose,
            "shaft_length": _NUM,
            "shaft_diameter": _NUM,
            "head_length": _NUM,
            "head_diameter": _NUM,
            "color": color,
        },
        "foxglove.ArrowPrimitive",
    )
    text = _obj(
        {
            "pose": pose,
            "billboard": _BOOL,
            "font_size": _NUM,
            "scale_invariant": _BOOL,
            "color": color,
            "text": _STR,
        },
        "foxglove.TextPrimitive",
    )
    entity = _obj(
        {
            "timestamp": time,
            "frame_id": _STR,
            "id": _STR,
            "lifetime": _obj({"sec": _INT, "nsec": _INT}, "duration"),
            "frame_locked": _BOOL,
            "metadata": _array(_obj({"key": _STR, "value": _STR}, "foxglove.KeyValuePair")),
            "arrows": _array(arrow),
            "cubes": _array(cube),
            "spheres": _array(sphere),
            "cylinders": _array(cylinder),
            "lines": _array({"type": "object"}),
            "triangles": _array({"type": "object"}),
            "texts": _array(text),
            "models": _array({"type": "object"}),
        },
        "foxglove.SceneEntity",
    )
    deletion = _obj({"timestamp": time, "type": _INT, "id": _STR}, "foxglove.SceneEntityDeletion")
    scene = _obj(
        {"deletions": _array(deletion), "entities": _array(entity)},
        "foxglove.SceneUpdate",
        description="An update to the entities displayed in a 3D scene (subset used by swarmjoco)",
    )
    tf = _obj(
        {
            "timestamp": time,
            "parent_frame_id": _STR,
            "child_frame_id": _STR,
            "translation": vec3,
            "rotation": quat,
        },
        "foxglove.FrameTransform",
        description="A transform between two reference frames in 3D space",
    )
    return {"foxglove.SceneUpdate": scene, "foxglove.FrameTransform": tf}


def _state_schema() -> dict:
    pair = _array(_NUM, 2)
    robot = _obj(
        {
            "name": _STR,
            "kind": {"type": "string", "enum": ["IR", "AL"]},
            "x": {"type": "number", "description": "m, world frame"},
            "y": {"type": "number", "description": "m, world frame"},
            "heading": {"type": "number", "description": "rad, world frame, continuous"},
            "eta": {
                "type": "number",
                "description": "intensity the sound readings of this message used "
                "(emitted in the previous cycle)",
            },
            "sound": {**pair, "description": "[S1, S2] as the network read them"},
            "sound_self": {**pair, "description": "[S1, S2] self component, noise-free"},
            "sound_nonself": {**pair, "description": "[S1, S2] non-self component, noise-free"},
            "ir": {**_array(_NUM, 12, nullable=True), "description": "IR robots, IR_USED order"},
            "light": {**_array(_NUM, 2, nullable=True), "description": "[AL1, AL2], R_AL only"},
            "inputs": {**_array(_NUM, 6), "description": "network inputs N1..N6"},
            "neurons": {**_array(_NUM, 14), "description": "cell potentials after the update"},
            "wheels": {**_array(_NUM, 2), "description": "[left, right] commanded, m/s"},
        },
        required=["name", "kind", "x", "y", "heading", "eta", "sound", "inputs", "wheels"],
    )
    return _obj(
        {
            "cycle": _INT,
            "time": {"type": "number", "description": "s of simulated time of the poses"},
            "collisions": {"type": "integer", "description": "cumulative C before this cycle"},
            "robots": _array(robot, 3),
        },
        "swarmjoco.State",
        description="One control cycle of a swarmjoco trial (readings at the poses given)",
        required=["cycle", "time", "collisions", "robots"],
    )


def _trial_schema() -> dict:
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
            "genes": _array(_NUM, 84),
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


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it replaces `path`, else it is removed.

    So an error never leaves half a file, and never destroys the file already at `path`. The
    new file gets the mode an ordinary open() would give it (0666 less the umask).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_mcap(log: TrialLog, path: str | Path) -> Path:
    """Write `log` as an MCAP file at `path`, atomically (a temporary file, then a rename)."""
    path = Path(path)
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        _write_stream(log, fh)
        fh.flush()
        os.fsync(fh.fileno())
    return path


def _write_stream(log: TrialLog, fh) -> None:
    from mcap.writer import Writer

    w = Writer(fh)
    w.start(profile="", library="swarmjoco")
    fox = _fox_schemas()

    def channel(topic: str, schema_name: str, schema: dict) -> int:
        sid = w.register_schema(name=schema_name, encoding="jsonschema", data=_json_bytes(schema))
        return w.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    ch_state = channel(STATE_TOPIC, "swarmjoco.State", _state_schema())
    ch_trial = channel(TRIAL_TOPIC, "swarmjoco.Trial", _trial_schema())
    ch_tf = channel(TF_TOPIC, "foxglove.FrameTransform", fox["foxglove.FrameTransform"])
    ch_arena = channel(ARENA_TOPIC, "foxglove.SceneUpdate", fox["foxglove.SceneUpdate"])
    ch_robots = channel(ROBOTS_TOPIC, "foxglove.SceneUpdate", fox["foxglove.SceneUpdate"])
    seq = {c: 0 for c in (ch_state, ch_trial, ch_tf, ch_arena, ch_robots)}

    def put(ch: int, ns: int, obj: dict) -> None:
        w.add_message(ch, log_time=ns, data=_json_bytes(obj), publish_time=ns, sequence=seq[ch])
        seq[ch] += 1

    arena = arena_update(log.env, log.light_xy)
    for k in range(log.n_cycles):
        ns = int(log.cycle[k] - 1) * NS_PER_CYCLE
        if k % ARENA_PERIOD == 0:
            put(ch_arena, ns, _restamp(arena, ns))
        for i in range(g.N_ROBOTS):
            put(ch_tf, ns, frame_transform(log, k, i, ns))
        put(ch_robots, ns, robots_update(log, k, ns))
        put(ch_state, ns, state_message(log, k))
    put(ch_trial, int(log.result["cycles"]) * NS_PER_CYCLE, trial_message(log))
    w.finish()


def record_trial(
    genes: np.ndarray,
    env: str,
    out: str | Path,
    seed: int = 0,
    start: int | None = None,
    config: tk.TaskConfig | None = None,
) -> TrialLog:
    """Simulate one trial and write its MCAP recording to `out`; returns the log."""
    log = simulate_trial(genes, env, seed=seed, start=start, config=config)
    write_mcap(log, out)
    return log


# ----------------------------------------------------------------------------------------------
# Reading
@dataclass
class Recording:
    """A recording read back: the /state messages in order, /trial and the arena scene."""

    states: list[dict]
    trial: dict | None
    arena: dict | None
    topics: dict[str, int]  # message count per topic

    def array(self, key: str) -> np.ndarray:
        """(T, 3, ...) of a per-robot /state field; a null field (ir of R_AL, ...) reads NaN."""
        width = {"ir": 12, "light": 2}.get(key)
        out = [
            [np.full(width, np.nan) if width and r[key] is None else r[key] for r in s["robots"]]
            for s in self.states
        ]
        return np.array(out, dtype=float)

    @property
    def time(self) -> np.ndarray:
        return np.array([s["time"] for s in self.states], dtype=float)

    @property
    def pose(self) -> np.ndarray:
        return np.stack([self.array("x"), self.array("y"), self.array("heading")], axis=-1)

    @property
    def kinds(self) -> list[str]:
        return [r["kind"] for r in self.states[0]["robots"]]

    @property
    def names(self) -> list[str]:
        return [r["name"] for r in self.states[0]["robots"]]


def read_mcap(path: str | Path) -> Recording:
    """Read a swarmjoco recording back with the mcap reader; RecordingError if it is not one."""
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    states: list[dict] = []
    trial = arena = None
    topics: dict[str, int] = {}
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                topics[channel.topic] = topics.get(channel.topic, 0) + 1
                if channel.topic not in (STATE_TOPIC, TRIAL_TOPIC, ARENA_TOPIC):
                    continue
                obj = json.loads(message.data)
                if channel.topic == STATE_TOPIC:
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
        for s in states:
            if len(s["robots"]) != g.N_ROBOTS:
                raise KeyError("robots")
            for r in s["robots"]:
                for key in ("x", "y", "heading", "eta", "sound", "wheels", "inputs"):
                    r[key]  # noqa: B018 - presence check
    except (KeyError, TypeError) as exc:
        raise RecordingError(f"{path}: malformed {STATE_TOPIC} message (field {exc})") from None
    return Recording(states=states, trial=trial, arena=arena, topics=topics)


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__


# ----------------------------------------------------------------------------------------------
# Replay plots (from a recording alone)
REPLAY_FILES = ("trajectory.png", "sound.png", "ir.png", "light.png", "eta.png", "wheels.png")


def _figure(nrows: int, ncols: int = 1, size=(9.0, 6.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    return fig, axes


def _save(fig, path: Path) -> Path:
    from swarmjoco.figures import save_png

    return save_png(fig, path)


def _labels(rec: Recording) -> list[str]:
    return [f"{n} (R_{k})" for n, k in zip(rec.names, rec.kinds, strict=True)]


def _colour(rec: Recording, i: int) -> str:
    """The shared colour of robot i (swarmjoco.figures), by its name in the recording."""
    from swarmjoco.figures import robot_color

    name = rec.names[i]
    return robot_color(g.ROBOT_NAMES.index(name) if name in g.ROBOT_NAMES else i)


def plot_trajectory(rec: Recording, path: Path) -> Path:
    """The robots' paths over the arena walls (from /scene/arena) and the light (from /trial)."""
    from matplotlib.patches import Circle, Rectangle

    fig, axes = _figure(1, 1, size=(9.0, 5.8))
    ax = axes[0, 0]
    for ent in (rec.arena or {}).get("entities", []):
        for cube in ent.get("cubes", []):
            p, s = cube["pose"]["position"], cube["size"]
            ax.add_patch(
                Rectangle(
                    (p["x"] - s["x"] / 2, p["y"] - s["y"] / 2),
                    s["x"],
                    s["y"],
                    color=(0.42, 0.30, 0.22),
                    zorder=1,
                )
            )
    light = (rec.trial or {}).get("light")
    if light is None:  # an unfinished recording: the arena message still has the light
        for ent in (rec.arena or {}).get("entities", []):
            for sph in ent.get("spheres", []):
                light = [sph["pose"]["position"]["x"], sph["pose"]["position"]["y"]]
    if light is not None:
        ax.add_patch(Circle(light, tk.LIGHT_REACHED, color=LIGHT_RGBA[:3], alpha=0.35, zorder=2))
        ax.plot(*light, marker="*", ms=18, color="gold", mec="k", zorder=5, label="light")
    pose = rec.pose
    for i, label in enumerate(_labels(rec)):
        c = _colour(rec, i)
        ls = "--" if i == 1 else "-"
        ax.plot(pose[:, i, 0], pose[:, i, 1], color=c, ls=ls, lw=1.2, label=label, zorder=3)
        for k, mk, face in ((0, "o", "white"), (-1, "s", c)):
            x, y, h = pose[k, i]
            ax.add_patch(Circle((x, y), g.ROBOT_RADIUS, fill=False, ec=c, lw=1.0, zorder=4))
            ax.plot(x, y, marker=mk, mfc=face, mec=c, ms=5, zorder=4)
            ax.arrow(x, y, 0.06 * np.cos(h), 0.06 * np.sin(h), color=c, width=0.004, zorder=4)
    ax.plot([], [], "o", mfc="white", mec="black", ls="none", label="start: body, heading")
    ax.plot([], [], "s", color="black", ls="none", label="end: body, heading")
    title = "trajectory"
    if rec.trial:
        t = rec.trial
        title = (
            f"Env. {t['env']}, start {t['start']}, seed {t['seed']}: {t['end']}, "
            f"{t['cycles']} cycles, fitness {t['fitness']:.1f} cm, "
            f"final distance {t['final_distance']:.3f} m"
        )
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-1.0, 1.0)
    ax.set_ylim(-0.9, 0.35)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    return _save(fig, path)


def _per_robot(rec: Recording, path: Path, title: str, series: Callable, ylabel: str) -> Path:
    """One panel per robot; `series(i)` yields (label, values, style) for robot i."""
    t = rec.time
    fig, axes = _figure(g.N_ROBOTS, 1, size=(9.0, 7.0))
    for i, label in enumerate(_labels(rec)):
        ax = axes[i, 0]
        for name, values, style in series(i):
            ax.plot(t, values, label=name, lw=1.0, **style)
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=9, color=_colour(rec, i))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle(title)
    return _save(fig, path)


def replay_plots(rec: Recording, out_dir: str | Path) -> list[Path]:
    """Draw a recording's trajectory and sensor plots into `out_dir`; returns the PNG paths."""
    out_dir = Path(out_dir)
    sound, s_self, s_non = rec.array("sound"), rec.array("sound_self"), rec.array("sound_nonself")
    inputs, eta, wheels = rec.array("inputs"), rec.array("eta"), rec.array("wheels")
    kinds = rec.kinds
    ir_robots = [i for i, k in enumerate(kinds) if k == "IR"]
    al_robots = [i for i, k in enumerate(kinds) if k == "AL"]
    paths = [plot_trajectory(rec, out_dir / "trajectory.png")]

    def sound_series(i):
        for s, mic in enumerate(("S1", "S2")):
            yield mic, sound[:, i, s], {"color": f"C{s}"}
            yield f"{mic} self", s_self[:, i, s], {"color": f"C{s}", "ls": ":"}
            yield f"{mic} non-self", s_non[:, i, s], {"color": f"C{s}", "ls": "--"}

    paths.append(
        _per_robot(
            rec,
            out_dir / "sound.png",
            "sound per robot and microphone: reading (solid, noisy), noise-free self (dotted) "
            "and non-self (dashed)",
            sound_series,
            "sound (0-1)",
        )
    )

    t = rec.time
    fig, axes = _figure(max(1, len(ir_robots)), 1, size=(9.0, 5.5))
    names = ("N1 front-left", "N2 rear-left", "N3 rear-right", "N4 front-right")
    for row, i in enumerate(ir_robots):
        ax = axes[row, 0]
        for n in range(4):
            ax.plot(t, inputs[:, i, n], lw=1.0, label=names[n])
        ax.set_title(_labels(rec)[i], fontsize=9, color=_colour(rec, i))
        ax.set_ylabel("IR input (0-1)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle("IR inputs (means of the IR groups)")
    paths.append(_save(fig, out_dir / "ir.png"))

    light = rec.array("light")
    fig, axes = _figure(max(1, len(al_robots)), 1, size=(9.0, 3.5))
    for row, i in enumerate(al_robots):
        ax = axes[row, 0]
        ax.plot(t, light[:, i, 0], lw=1.0, label="AL1 (left)")
        ax.plot(t, light[:, i, 1], lw=1.0, label="AL2 (right)")
        ax.set_title(_labels(rec)[i], fontsize=9, color=_colour(rec, i))
        ax.set_ylabel("light reading (0-1)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    fig.suptitle("ambient light readings")
    paths.append(_save(fig, out_dir / "light.png"))

    fig, axes = _figure(1, 1, size=(9.0, 3.5))
    ax = axes[0, 0]
    for i, label in enumerate(_labels(rec)):
        ls = "--" if i == 1 else "-"
        ax.plot(t, eta[:, i], lw=1.0, label=label, color=_colour(rec, i), ls=ls)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("eta (0-1)")
    ax.set_xlabel("simulated time (s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.suptitle("emitted sound intensity (as heard, one cycle late)")
    paths.append(_save(fig, out_dir / "eta.png"))

    def wheel_series(i):
        yield "left", wheels[:, i, 0], {}
        yield "right", wheels[:, i, 1], {}

    paths.append(
        _per_robot(
            rec, out_dir / "wheels.png", "commanded wheel speeds", wheel_series, "speed (m/s)"
        )
    )
    return paths


def replay(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Read the recording at `path` and draw its plots into `out_dir` (nothing written on error)."""
    return replay_plots(read_mcap(path), out_dir)

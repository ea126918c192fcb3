"""MCAP recordings of one trial: the channels, the writer and the reader.

`write_mcap` stores a `swarmjoco.trace.TrialTrace` as an MCAP file whose log time is simulated
time; `read_mcap` reads one back with the `mcap` reader alone, as its messages (`McapRecording`),
and `McapRecording.trace()` turns those back into a `TrialTrace` (what `swarmjoco.replay` plots).
The messages and their schemas are built in `swarmjoco.recording_messages`.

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
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarmjoco import geometry
from swarmjoco.controllers import ctrnn
from swarmjoco.io import atomic_output
from swarmjoco.recording_messages import (
    ARENA_TOPIC,
    ROBOTS_TOPIC,
    STATE_TOPIC,
    TF_TOPIC,
    TRIAL_TOPIC,
    arena_update,
    end_message,
    frame_transform,
    restamp,
    robots_update,
    state_message,
    state_schema,
    trial_message,
    trial_schema,
)
from swarmjoco.task import TaskConfig, parse_start
from swarmjoco.trace import TrialTrace

NS_PER_CYCLE = 100_000_000  # one control cycle (0.1 s) in nanoseconds of log time
assert NS_PER_CYCLE == round(geometry.CONTROL_DT * 1e9)

# The static arena is sent again every 100 cycles (10 s), so that a player that shows only the
# latest message of each topic before the playhead finds it wherever one seeks.
ARENA_PERIOD = 100


class RecordingError(ValueError):
    """An MCAP file that cannot be read as a swarmjoco recording."""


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

        self.state = json_channel(STATE_TOPIC, "swarmjoco.State", state_schema(n_robots, n_state))
        self.trial_channel = json_channel(TRIAL_TOPIC, "swarmjoco.Trial", trial_schema(n_params))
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
        update = restamp(self.arena_update(log), ns)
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
        if self.trial and self.trial.get("env") in geometry.ENVS:
            return self.trial["env"]
        light = self.light_xy()
        if light is not None:
            for env, xy in geometry.LIGHT_POSITIONS.items():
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
        config = TaskConfig(**t["config"]) if isinstance(t.get("config"), dict) else None
        if config is None:  # the team the first message names; hardware unknown: the paper's
            config = TaskConfig(team=tuple(r["kind"] for r in self.states[0]["robots"]))
        layout = config.layout
        ir = self.array("ir")[:, list(layout.ir_sensing)]
        if layout.is_paper:
            light = self.array("light")[:, geometry.AL_ROBOT]
        else:
            light = self.array("light")[:, list(layout.al_sensing)]
        start = t.get("start", "random")
        keys = ("fitness", "parts", "end", "cycles", "final_distance", "success")
        result = {k: t[k] for k in keys if k in t}
        return TrialTrace(
            env=self.env(),
            seed=int(t.get("seed", -1)),
            start=parse_start(start),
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

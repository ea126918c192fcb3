"""The sensor and drive equations (paper sec. 5; docs/model.md sec. 3, 6), pure functions of poses.

Every function is vectorised over any leading batch axes: a pose array has shape (..., 3, 3) for
(robot, [x, y, heading]) in metres and radians, world frame. The batched engine calls these
functions on whole batches; the MuJoCo sensor callback below calls the same functions on a batch
of one, so the readings in `MjData.sensordata` and those of the engine are one implementation.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from swarmjoco import geometry


# ----------------------------------------------------------------------------------------------
# Infrared
def ir_distance(ray: np.ndarray) -> np.ndarray:
    """Sensor-to-surface distance d (m) from a rangefinder's ray length; -1 where nothing is hit.

    The rangefinder sites sit IR_SITE_INSET inside the perimeter, so d = ray - inset; a surface
    closer than the perimeter (a body sunk into a wall on impact) gives d = 0.
    """
    ray = np.asarray(ray, dtype=float)
    return np.where(ray < 0.0, -1.0, np.maximum(ray - geometry.IR_SITE_INSET, 0.0))


def ir_reading(dist: np.ndarray, ir_range: float = geometry.IR_RANGE) -> np.ndarray:
    """IR reading from the sensor-to-surface distance d (m): 1 - d/0.13 for 0 <= d < 0.13, else 0.

    A negative d means the ray met nothing (MuJoCo's -1); that reads 0.
    """
    dist = np.asarray(dist, dtype=float)
    hit = (dist >= 0.0) & (dist < ir_range)
    return np.where(hit, 1.0 - dist / ir_range, 0.0)


def ir_readings(ray: np.ndarray, ir_range: float = geometry.IR_RANGE) -> np.ndarray:
    """IR readings straight from rangefinder rays: `ir_reading(ir_distance(ray))` in fewer passes.

    The same operations on every element (d = max(ray - inset, 0), then 1 - d/0.13), so the
    readings are bit-identical; a ray that met nothing (negative) or is NaN reads 0, as there.
    """
    ray = np.asarray(ray, dtype=float)
    dist = np.maximum(ray - geometry.IR_SITE_INSET, 0.0)
    return np.where((ray >= 0.0) & (dist < ir_range), 1.0 - dist / ir_range, 0.0)


def ir_inputs(ir12: np.ndarray) -> np.ndarray:
    """N1..N4 from the 12 used IR readings (in `geometry.IR_USED` order): (..., 12) -> (..., 4).

    N1 = mean(IR0..2) front-left, N2 = mean(IR4..6) rear-left, N3 = mean(IR8..10) rear-right,
    N4 = mean(IR12..14) front-right (Fig. 2).
    """
    ir12 = np.asarray(ir12, dtype=float)
    # np.mean's own operations (a sum along the axis, then a division by the count) without its
    # Python overhead
    return np.add.reduce(ir12.reshape(*ir12.shape[:-1], 4, 3), axis=-1) / 3.0


# ----------------------------------------------------------------------------------------------
# Ambient light
def perimeter_points(pose: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points on the robots' perimeter at body angles `angles`, and their outward unit axes.

    Args:
      pose: (..., 3) x, y, heading of one robot, or (..., n, 3) of several.
      angles: (k,) body-frame angles (rad, counter-clockwise from the heading).

    Returns:
      points (..., k, 2) and axes (..., k, 2), world frame.
    """
    pose = np.asarray(pose, dtype=float)
    phi = pose[..., 2:3] + np.asarray(angles, dtype=float)  # (..., k)
    axes = np.empty((*phi.shape, 2))
    np.cos(phi, out=axes[..., 0])
    np.sin(phi, out=axes[..., 1])
    points = pose[..., None, :2] + geometry.ROBOT_RADIUS * axes
    return points, axes


def light_readings(pose_al: np.ndarray, light_xy: np.ndarray) -> np.ndarray:
    """AL1, AL2 of the R_AL robot: clip((1 - d/1.5) * max(0, cos phi), 0, 1).

    d is the sensor-to-light distance (m); phi the angle between the sensor's outward axis and
    the direction to the light. Walls do not occlude the light (sec. 5).

    Args:
      pose_al: (..., 3) pose of R_AL.
      light_xy: (..., 2) or (2,) light position (m).

    Returns:
      (..., 2) readings [AL1 (left, +67.5 deg), AL2 (right, -67.5 deg)].
    """
    points, axes = perimeter_points(pose_al, geometry.AL_ANGLES)
    return light_readings_at(points, axes, light_xy)


def light_readings_at(points: np.ndarray, axes: np.ndarray, light_xy: np.ndarray) -> np.ndarray:
    """`light_readings` from R_AL's sensor points and axes (..., 2, 2), e.g. of `sensor_points`."""
    to_light = np.asarray(light_xy, dtype=float)[..., None, :] - points
    dist = np.linalg.norm(to_light, axis=-1)
    cos_phi = np.einsum("...k,...k->...", axes, to_light) / np.maximum(dist, 1e-12)
    return np.clip((1.0 - dist / geometry.LIGHT_RANGE) * np.maximum(cos_phi, 0.0), 0.0, 1.0)


# Every microphone (robot 0, 1, 2; S1, S2) and R_AL's two light sensors, as one row of angles
_POINT_ROBOT = np.array([0, 0, 1, 1, 2, 2, geometry.AL_ROBOT, geometry.AL_ROBOT])
_POINT_ANGLES = np.concatenate(
    [np.tile(geometry.MIC_ANGLES, geometry.N_ROBOTS), geometry.AL_ANGLES]
)


def sensor_points(pose: np.ndarray, layout=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The microphones of all robots and R_AL's light sensors, in one pass over the angles.

    Args:
      pose: (..., 3, 3) poses ((..., N, 3) with a `layout`).
      layout: a `swarmjoco.team.Layout` (None: the paper's team and sensors).

    Returns:
      mics (..., 3, 2, 2) = perimeter_points(pose, MIC_ANGLES)[0], and R_AL's light sensor
      points and axes (..., 2, 2) = perimeter_points(pose[..., AL_ROBOT, :], AL_ANGLES): each
      value from the same operations (heading + angle, cos, sin, centre + R axis), bit for bit.
      With a layout: mics (..., N, 2, 2) and the light sensors of every light-sensing robot,
      (..., 2 A, 2), robot by robot.
    """
    pose = np.asarray(pose, dtype=float)
    if layout is None:
        robot, angles, n = _POINT_ROBOT, _POINT_ANGLES, geometry.N_ROBOTS
    else:
        robot, angles, n = layout.point_robot, layout.point_angles, layout.n
    phi = pose[..., robot, 2] + angles  # (..., 8)
    axes = np.empty((*phi.shape, 2))
    np.cos(phi, out=axes[..., 0])
    np.sin(phi, out=axes[..., 1])
    # np.take copies the same rows as fancy indexing, with less overhead
    points = np.take(pose, robot, axis=-2)[..., :2] + geometry.ROBOT_RADIUS * axes
    m = 2 * n
    mics = points[..., :m, :].reshape(*points.shape[:-2], n, 2, 2)
    return mics, points[..., m:, :], axes[..., m:, :]


# ----------------------------------------------------------------------------------------------
# Sound (Eq. 1-2)
def shadow_attenuation(delta: np.ndarray, delta_sen: np.ndarray) -> np.ndarray:
    """psi of Eq. 1: 1 - 0.45 * delta_sh / R, with delta_sh the path inside the receiver's body.

    A = (delta^2 - R^2) / delta_sen^2; A >= 1 means the microphone faces the source (delta_sh = 0);
    otherwise delta_sh = delta_sen * (1 - A), which is exactly the chord of the receiver's disc
    cut by the line from the source to the microphone (0 to 2R).
    """
    r = geometry.ROBOT_RADIUS
    a = (delta**2 - r**2) / delta_sen**2
    delta_sh = np.where(a >= 1.0, 0.0, delta_sen * (1.0 - a))
    return 1.0 - (1.0 - geometry.SHADOW_MIN) / 2.0 * delta_sh / r


# Ordered (receiver, emitter) pairs, grouped by receiver: the non-self sum runs over them.
_RECEIVER = np.array([0, 0, 1, 1, 2, 2])
_EMITTER = np.array([1, 2, 0, 2, 0, 1])


def sound_components(
    pose: np.ndarray,
    eta: np.ndarray,
    source_xy: np.ndarray | None = None,
    mics: np.ndarray | None = None,
    layout=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Self and non-self components of every microphone of every robot (Eq. 2).

    Args:
      pose: (..., 3, 3) poses of the three robots.
      eta: (..., 3) emitted intensities (of the previous cycle).
      source_xy: optional (..., 3 receivers, 3 emitters, 2) positions at which each receiver
        hears each emitter, for the displacement tests of sec. 8.4; by default the emitters'
        own centres. The diagonal (a robot and itself) is ignored.
      mics: optional (..., 3, 2, 2) microphone positions of these poses (`sensor_points`).
      layout: a `swarmjoco.team.Layout` for N robots and its microphone angles (None: the
        paper's three robots); every shape above then has N for 3.

    Returns:
      self (..., 3, 2) = eta_i for both microphones, and non-self (..., 3, 2) =
      sum_{j != i} eta_j (R / delta_sen)^2 psi, for microphones [S1 (left), S2 (right)].
    """
    pose = np.asarray(pose, dtype=float)
    eta = np.asarray(eta, dtype=float)
    if layout is None:
        receiver, emitter, n, mic_angles = (
            _RECEIVER,
            _EMITTER,
            geometry.N_ROBOTS,
            geometry.MIC_ANGLES,
        )
    else:
        receiver, emitter, n = layout.receiver, layout.emitter, layout.n
        mic_angles = layout.mic_angles
    if mics is None:
        mics, _ = perimeter_points(pose, mic_angles)  # (..., 3, 2 mics, 2)
    centres = pose[..., :2]
    # np.take: the same copies as fancy indexing along these axes, with less overhead
    if source_xy is None:
        src = np.take(centres, emitter, axis=-2)  # (..., 6, 2)
    else:
        src = np.asarray(source_xy, dtype=float)[..., receiver, emitter, :]
    rel = src - np.take(centres, receiver, axis=-2)
    delta = np.sqrt(rel[..., 0] ** 2 + rel[..., 1] ** 2)[..., None]  # (..., 6, 1)
    to_mic = src[..., None, :] - np.take(mics, receiver, axis=-3)  # (..., 6, 2 mics, 2)
    delta_sen = np.sqrt(to_mic[..., 0] ** 2 + to_mic[..., 1] ** 2)
    gain = (geometry.ROBOT_RADIUS / delta_sen) ** 2 * shadow_attenuation(delta, delta_sen)
    heard = gain * eta[..., emitter, None]  # (..., 6, 2)
    nonself = heard.reshape(*heard.shape[:-2], n, n - 1, 2).sum(axis=-2)
    self_part = np.empty((*eta.shape, 2))
    self_part[...] = eta[..., :, None]
    return self_part, nonself


def sound_readings(self_part: np.ndarray, nonself: np.ndarray) -> np.ndarray:
    """S = clip(self + non-self, 0, 1): the microphones saturate at 1 (sec. 5)."""
    return np.clip(self_part + nonself, 0.0, 1.0)


# ----------------------------------------------------------------------------------------------
# Network inputs
# the R_IR rows as a slice when they are adjacent (a view instead of a fancy-index copy)
_IR_ROBOTS = (
    slice(geometry.IR_ROBOTS[0], geometry.IR_ROBOTS[-1] + 1)
    if list(geometry.IR_ROBOTS) == list(range(geometry.IR_ROBOTS[0], geometry.IR_ROBOTS[-1] + 1))
    else list(geometry.IR_ROBOTS)
)


def network_inputs(ir12: np.ndarray, light: np.ndarray, sound: np.ndarray) -> np.ndarray:
    """The six sensory inputs of each robot (Fig. 2).

    Args:
      ir12: (..., 2, 12) IR readings of the two R_IR.
      light: (..., 2) AL1, AL2 of R_AL.
      sound: (..., 3, 2) S1, S2 of every robot.

    Returns:
      (..., 3, 6): R_IR: N1..N4 = IR groups; R_AL: N1 = N2 = AL1, N3 = N4 = AL2; all: N5 = S2,
      N6 = S1.
    """
    light = np.asarray(light, dtype=float)
    out = np.empty((*light.shape[:-1], 3, 6))
    out[..., _IR_ROBOTS, :4] = ir_inputs(ir12)
    out[..., geometry.AL_ROBOT, 0:2] = light[..., 0:1]
    out[..., geometry.AL_ROBOT, 2:4] = light[..., 1:2]
    out[..., :, 4] = sound[..., 1]
    out[..., :, 5] = sound[..., 0]
    return out


def team_inputs(
    ir12: np.ndarray,
    light: np.ndarray,
    sound: np.ndarray,
    ir_rows: tuple[int, ...],
    al_rows: tuple[int, ...],
    ir_of: list[int] | None = None,
    al_of: list[int] | None = None,
) -> np.ndarray:
    """`network_inputs` of a team of N robots: (..., N, 6).

    Args:
      ir12: (..., I, 12) IR readings of the I IR-sensing robots; light: (..., A, 2) AL1, AL2 of
        the A light-sensing robots; sound: (..., N, 2).
      ir_rows, al_rows: the robots that are R_IR, R_AL now (N1..N4 from IR, from light).
      ir_of, al_of: for each of those robots, its row in ir12 / light (default: 0, 1, ...).
    """
    sound = np.asarray(sound, dtype=float)
    out = np.empty((*sound.shape[:-1], 6))
    ir_rows, al_rows = list(ir_rows), list(al_rows)
    if ir_rows:
        rows = ir12 if ir_of is None else ir12[..., ir_of, :]
        out[..., ir_rows, :4] = ir_inputs(rows)
    if al_rows:
        lt = light if al_of is None else light[..., al_of, :]
        out[..., al_rows, 0:2] = lt[..., 0:1]
        out[..., al_rows, 2:4] = lt[..., 1:2]
    out[..., :, 4] = sound[..., 1]
    out[..., :, 5] = sound[..., 0]
    return out


# ----------------------------------------------------------------------------------------------
# Noise (sec. 5: "ten percent uniform noise")
NOISE_AMPLITUDE = 0.1


def apply_noise(x: np.ndarray, u: np.ndarray, mode: str = "multiplicative") -> np.ndarray:
    """Perturb x with uniform draws u in [-0.1, 0.1]: x (1 + u), or x + u in additive mode."""
    if mode == "multiplicative":
        return x * (1.0 + u)
    if mode == "additive":
        return x + u
    raise ValueError(f"unknown noise mode {mode!r}: use 'multiplicative' or 'additive'")


# ----------------------------------------------------------------------------------------------
# Drive
def wheel_velocity(
    wheels: np.ndarray, heading: np.ndarray, dt: float = geometry.CONTROL_DT
) -> np.ndarray:
    """Joint velocities (vx, vy, yaw rate) of a differential drive with no lateral slip.

    With v = (l + r)/2 and w = (r - l)/L the robot follows an arc for dt; the returned constant
    world-frame velocity moves it along that arc's chord, so that one step of length dt lands on
    the arc's end point exactly: |v| sinc(w dt / 2) along heading + w dt / 2.

    Args:
      wheels: (..., 2) left and right wheel speeds (m/s).
      heading: (...) headings (rad).

    Returns:
      (..., 3) vx, vy (m/s) and yaw rate (rad/s).
    """
    wheels = np.asarray(wheels, dtype=float)
    v = 0.5 * (wheels[..., 0] + wheels[..., 1])
    w = (wheels[..., 1] - wheels[..., 0]) / geometry.WHEEL_SEPARATION
    half = 0.5 * w * dt
    chord = v * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    direction = heading + half
    out = np.empty((*w.shape, 3))
    np.multiply(chord, np.cos(direction), out=out[..., 0])
    np.multiply(chord, np.sin(direction), out=out[..., 1])
    out[..., 2] = w
    return out


# ----------------------------------------------------------------------------------------------
# Geometry helpers used by the task and the analyses
def pairwise_distances(xy: np.ndarray) -> np.ndarray:
    """(..., 3, 2) centres -> (..., 3) distances of pairs (0, 1), (0, 2), (1, 2); (..., N, 2) ->
    (..., N(N-1)/2), pairs (i, j) with i < j in order."""
    xy = np.asarray(xy, dtype=float)
    if xy.shape[-2] != 3:
        i, j = np.triu_indices(xy.shape[-2], 1)
        d = xy[..., i, :] - xy[..., j, :]
        return np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    diff = np.empty((*np.broadcast_shapes(xy.shape[:-2]), 3, 2))
    np.subtract(xy[..., 0, :], xy[..., 1, :], out=diff[..., 0, :])
    np.subtract(xy[..., 0, :], xy[..., 2, :], out=diff[..., 1, :])
    np.subtract(xy[..., 1, :], xy[..., 2, :], out=diff[..., 2, :])
    return np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)


# ----------------------------------------------------------------------------------------------
# The MuJoCo sensor callback: fills the `user` sensors light, sound, sound_self, sound_nonself.
# Keyed by the MjModel itself, held weakly: the callback gets the very Python object the model
# was made as, and an entry goes when its model does (so a new model never reads a stale one).
_SENSOR_ADDRESSES: weakref.WeakKeyDictionary[mujoco.MjModel, dict | None] = (
    weakref.WeakKeyDictionary()
)
# model -> swarmjoco.team.Layout (scene.make_scene)
_TEAMS: weakref.WeakKeyDictionary[mujoco.MjModel, object] = weakref.WeakKeyDictionary()


def register_team(m: mujoco.MjModel, layout) -> None:
    """Tell the callback the team and hardware of a model built by swarmjoco.scene (the paper's
    microphone and light angles are used for models it was not told about)."""
    _TEAMS[m] = layout
    _SENSOR_ADDRESSES.pop(m, None)


def _sensor_addresses(m: mujoco.MjModel) -> dict | None:
    if m not in _SENSOR_ADDRESSES:
        _SENSOR_ADDRESSES[m] = _find_sensor_addresses(m)
    return _SENSOR_ADDRESSES[m]


def _find_sensor_addresses(m: mujoco.MjModel) -> dict | None:
    """Addresses of swarmjoco's user sensors in model m, or None if m is not a swarm scene."""

    def sensor(name: str) -> int | None:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
        return None if sid < 0 else int(m.sensor_adr[sid])

    def joint_adr(name: str) -> int | None:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        return None if jid < 0 else int(m.jnt_qposadr[jid])

    names = []
    while mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"robot{len(names)}/chassis") >= 0:
        names.append(f"robot{len(names)}")
    if len(names) < 2:
        return None
    team = _TEAMS.get(m)
    qpos = [[joint_adr(f"{r}/{j}") for j in ("x", "y", "yaw")] for r in names]
    chassis = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{r}/chassis") for r in names]
    light_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "light")
    speakers = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{r}/speaker") for r in names]
    if any(a is None for row in qpos for a in row) or light_site < 0 or min(speakers) < 0:
        return None
    if min(chassis) < 0:
        return None
    # A robot's frame may be placed and turned by its parent (models/scene.xml attaches the
    # robots in rotated frames): its yaw offset is that of its parent body and its own body_quat.
    quat = m.body_quat[chassis]
    return {
        "chassis": np.array(chassis),
        "parent": m.body_parentid[chassis],
        "own_yaw": 2.0 * np.arctan2(quat[:, 3], quat[:, 0]),
        "qpos": np.array(qpos),
        "speaker": np.array(speakers),
        "light_site": light_site,
        "light": [sensor(f"{r}/light") for r in names],
        "sound": [sensor(f"{r}/sound") for r in names],
        "sound_self": [sensor(f"{r}/sound_self") for r in names],
        "sound_nonself": [sensor(f"{r}/sound_nonself") for r in names],
        "team": team if team is not None and team.n == len(names) else None,
        "light_angles": geometry.AL_ANGLES if team is None else team.light_angles,
    }


def world_pose(d: mujoco.MjData, addresses: dict) -> np.ndarray:
    """(3, 3) world x, y, heading of the robots, whatever frames they are attached in.

    In swarmjoco's composed scene the frames are the identity, and this equals the joint
    positions exactly (positions are sums with zeros; the yaw offsets are exactly 0).
    """
    xmat = d.xmat[addresses["parent"]]
    frame_yaw = np.arctan2(xmat[:, 3], xmat[:, 0]) + addresses["own_yaw"]
    pose = np.empty((len(addresses["chassis"]), 3))
    pose[:, :2] = d.xpos[addresses["chassis"], :2]
    pose[:, 2] = d.qpos[addresses["qpos"][:, 2]] + frame_yaw
    return pose


def sensor_callback(m: mujoco.MjModel, d: mujoco.MjData, stage: int) -> None:
    """mjcb_sensor: light and sound readings, noise-free, at the current poses and controls.

    Poses come from the robots' bodies (world frame), eta from the loudspeakers' controls and the
    light position from the `light` site, so the readings are right in any scene built from
    models/robot.xml and models/arena.xml, including models/scene.xml in MuJoCo's viewer.
    """
    if stage != mujoco.mjtStage.mjSTAGE_POS:
        return
    addresses = _sensor_addresses(m)
    if addresses is None:
        return
    pose = world_pose(d, addresses)
    eta = d.ctrl[addresses["speaker"]]
    light_xy = d.site_xpos[addresses["light_site"], :2]
    team = addresses["team"]
    if team is None and len(pose) != geometry.N_ROBOTS:
        from swarmjoco.team import Layout  # a scene of other robots than the paper's three

        team = Layout(("IR",) * len(pose))
    self_part, nonself = sound_components(pose, eta, layout=team)
    sound = sound_readings(self_part, nonself)
    for i in range(len(pose)):
        for key, values in (
            ("sound", sound),
            ("sound_self", self_part),
            ("sound_nonself", nonself),
        ):
            adr = addresses[key][i]
            if adr is not None:
                d.sensordata[adr : adr + 2] = values[i]
        adr = addresses["light"][i]
        if adr is not None:
            points, axes = perimeter_points(pose[i], addresses["light_angles"])
            d.sensordata[adr : adr + 2] = light_readings_at(points, axes, light_xy)


def install_sensor_callback() -> None:
    """Install `sensor_callback` as MuJoCo's mjcb_sensor (idempotent)."""
    mujoco.set_mjcb_sensor(sensor_callback)


@contextmanager
def sensor_callback_suspended() -> Iterator[None]:
    """Remove any Python mjcb_sensor for a while: mujoco.batch refuses Python callbacks."""
    previous = mujoco.get_mjcb_sensor()
    mujoco.set_mjcb_sensor(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_sensor(previous)

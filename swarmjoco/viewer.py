"""Watching one trial in MuJoCo's interactive viewer (`mujoco.viewer`): `swarmjoco view`.

The trial is simulated first (`swarmjoco.trace.trace_trial`, the engine's own trial), then played
on the render scene cycle by cycle, in real time (0.1 s of simulated time per cycle) or at
`speed` times it, with the readings written over the view: each robot's type and the eta it
emits, the light readings of the robots that carry light sensors, the group's centroid and its
distance to the light (the centroid is also drawn, as a small white sphere on the floor).
Keys: space pauses and resumes, the right arrow steps one cycle (pausing first), the left arrow
steps back one, + and - double or halve the speed; the mouse moves the camera as in MuJoCo's
viewer. The playback ends on the trial's end (the poses and collision count after the last
cycle, `TrialTrace.snapshot`). The viewer needs a display (on a machine without one: Xvfb).

The camera starts framing the whole arena, walls and light, in the window whatever its aspect
ratio (`frame_arena`: the distance and look-at point from the arena's extent, the window's
aspect and MuJoCo's field of view), below the readings and above the keys; it follows a resize
of the window until the mouse moves it.

Ctrl-C (SIGINT) and SIGTERM close the window as its close button does, from the loop that runs
it, and then raise KeyboardInterrupt. (Raised inside that loop instead, KeyboardInterrupt left
the viewer's own thread drawing while the interpreter shut down and terminated GLFW under it:
"X Error ... GLXBadDrawable", a hang in glfw.terminate or a crash.)
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from swarmjoco.figures import HEADING_RGBA, eta_rgba, speaker_radius
from swarmjoco.geometry import CONTROL_DT
from swarmjoco.trace import TrialTrace

# GLFW key codes the viewer passes to key_callback
KEY_SPACE, KEY_RIGHT, KEY_LEFT = 32, 262, 263
KEY_PLUS, KEY_KP_PLUS, KEY_MINUS, KEY_KP_MINUS, KEY_EQUAL = 43, 334, 45, 333, 61
MAX_SPEED = 1000.0
CENTROID_RGBA = (1.0, 1.0, 1.0, 0.9)
# The default camera: looking north (x to the right), 60 degrees down
AZIMUTH, ELEVATION = 90.0, -60.0
FRAME_MARGIN = 0.04  # of the half-width and half-height left around the arena
# The size of the viewer's text: MuJoCo's overlay font under Xvfb at a content scale of 1,
# measured on a screenshot (a line 22 px, a character about 7 px, a box's padding and the gap
# between its columns); the most of the window's width or height the readings box may keep
# clear of the arena (beyond, the box covers the arena's corner rather than shrink it further)
TEXT_LINE_PX, TEXT_CHAR_PX, TEXT_PAD_PX, TEXT_GAP_PX = 22, 7, 8, 10
MAX_TEXT_SHARE = 0.45


@dataclass
class Player:
    """Which cycle of a trace is shown, paused or playing, at what speed (no display needed).

    `advance(now)` moves on by the cycles due since the last call at `speed` x real time (one
    cycle is 0.1 s of simulated time); keys pause, step and change the speed.
    """

    n_cycles: int
    speed: float = 1.0
    paused: bool = False
    k: int = 0  # the row of the trace shown
    _clock: float | None = field(default=None, repr=False)
    _debt: float = field(default=0.0, repr=False)

    def advance(self, now: float) -> bool:
        """Show the cycles due by `now` (seconds, monotonic); True when the row changed."""
        last, self._clock = self._clock, now
        if self.paused or last is None or self.at_end:
            self._debt = 0.0
            return False
        self._debt += (now - last) * self.speed / CONTROL_DT
        steps = int(self._debt)
        if steps == 0:
            return False
        self._debt -= steps
        before = self.k
        self.k = min(self.n_cycles - 1, self.k + steps)
        return self.k != before

    @property
    def at_end(self) -> bool:
        return self.k >= self.n_cycles - 1

    def key(self, keycode: int) -> None:
        """space: pause/resume; right/left: one cycle on/back (paused); +/-: speed x2 / x0.5."""
        if keycode == KEY_SPACE:
            self.paused = not self.paused
        elif keycode in (KEY_RIGHT, KEY_LEFT):
            self.paused = True
            step = 1 if keycode == KEY_RIGHT else -1
            self.k = int(np.clip(self.k + step, 0, self.n_cycles - 1))
        elif keycode in (KEY_PLUS, KEY_KP_PLUS, KEY_EQUAL):
            self.speed = min(MAX_SPEED, self.speed * 2.0)
        elif keycode in (KEY_MINUS, KEY_KP_MINUS):
            self.speed = max(1.0 / 64.0, self.speed / 2.0)


def readings(log: TrialTrace, k: int) -> dict:
    """What the overlay shows of row k (k = T: the trial's end, `TrialTrace.snapshot`): time,
    cycle, collisions, per robot (type, eta emitted, eta heard, light readings or None), the
    centroid and its distance to the light. At the end no network runs and no reading is taken:
    eta emitted and the light readings are None, eta heard the one emitted in the last cycle."""
    snap = log.snapshot(k)
    centroid = snap.pose[:, :2].mean(axis=0)
    robots = []
    for i, kind in enumerate(snap.kinds):
        light = None if snap.end else log.light_of(i)
        robots.append(
            {
                "name": log.layout.names[i],
                "kind": kind,
                "eta_emitted": None if snap.end else float(log.eta_emitted[k, i]),
                "eta_heard": float(snap.eta[i]),
                "light": None if light is None else [float(v) for v in light[k]],
            }
        )
    return {
        "time": snap.time,
        "cycle": snap.cycle,
        "cycles": int(log.cycle[-1]),
        "end": snap.end,
        "collisions": snap.collisions,
        "robots": robots,
        "centroid": [float(v) for v in centroid],
        "distance": float(np.hypot(*(centroid - np.asarray(log.light_xy, dtype=float)))),
    }


def overlay_texts(log: TrialTrace, k: int, player: Player) -> list[tuple[str, str]]:
    """(left column, right column) of the text boxes: the state at row k, then the keys."""
    r = readings(log, k)
    state = "paused" if player.paused else ("end of the trial" if player.at_end else "playing")
    left = ["Env.", "time", "cycle", "collisions C", "speed"]
    right = [
        f"{log.env} (light {'left' if log.env == 'L' else 'right'})",
        f"{r['time']:.1f} s",
        f"end, after {r['cycles']}" if r["end"] else f"{r['cycle']} of {r['cycles']}",
        str(r["collisions"]),
        f"{player.speed:g}x real time, {state}",
    ]
    for rob in r["robots"]:
        left.append(f"{rob['name']} R_{rob['kind']}")
        if rob["eta_emitted"] is None:  # the end: what the loudspeaker still sounds
            text = f"eta {rob['eta_heard']:.2f} (the last emitted)"
        else:
            text = f"eta {rob['eta_emitted']:.2f} (heard {rob['eta_heard']:.2f})"
        if rob["light"] is not None:
            text += f", light AL1 {rob['light'][0]:.2f} AL2 {rob['light'][1]:.2f}"
        right.append(text)
    left += ["centroid", "to the light"]
    right += [f"({r['centroid'][0]:+.3f}, {r['centroid'][1]:+.3f}) m", f"{r['distance']:.3f} m"]
    if player.at_end and log.result:
        res = log.result
        left.append("result")
        right.append(f"{res['end']}, fitness {res['fitness']:.1f} cm")
    keys = "space: pause / play   right, left: one cycle on, back   + / -: speed x2, x0.5"
    return [("\n".join(left), "\n".join(right)), (keys, "")]


class TrialView:
    """The render scene of a trace's environment and team, posed at any row."""

    def __init__(self, log: TrialTrace):
        import mujoco

        from swarmjoco.scene import make_scene

        self.log = log
        scene = make_scene(log.env, render=True, layout=log.layout)
        m = scene.model
        self.scene, self.model = scene, m
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # poses only
        names = log.layout.names
        self.speaker = np.array([m.site(f"{r}/speaker").id for r in names])
        heading = np.array([m.site(f"{r}/heading").id for r in names])
        m.site_rgba[heading] = HEADING_RGBA
        self.data = mujoco.MjData(m)

    def pose(self, k: int) -> None:
        """Robots at row k (k = T: the end); loudspeakers coloured and sized by the eta they
        emit there."""
        import mujoco

        m, d, log = self.model, self.data, self.log
        snap = log.snapshot(k)
        eta = np.nan_to_num(snap.eta if snap.end else log.eta_emitted[k])
        d.qpos[self.scene.qpos_adr] = snap.pose
        d.ctrl[self.scene.speaker_ctrl] = eta
        m.site_rgba[self.speaker] = eta_rgba(eta)
        m.site_size[self.speaker, 0] = speaker_radius(eta)
        mujoco.mj_forward(m, d)

    def draw_centroid(self, scn, k: int) -> None:
        """The group's centroid as a small sphere on the floor, in the viewer's user scene."""
        import mujoco

        x, y = self.log.snapshot(k).pose[:, :2].mean(axis=0)
        scn.ngeom = 0
        if scn.maxgeom < 1:
            return
        mujoco.mjv_initGeom(
            scn.geoms[0],
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=np.array([0.012, 0.0, 0.0]),
            pos=np.array([x, y, 0.012]),
            mat=np.eye(3).reshape(-1),
            rgba=np.array(CENTROID_RGBA, dtype=np.float32),
        )
        scn.ngeom = 1


def arena_points(model, data) -> np.ndarray:
    """(n, 3) corners of the bounding box of every geom of the arena (the walls, the block, the
    light's bulb: geoms not of a robot, planes left out) at `data`'s state (after mj_forward)."""
    import mujoco

    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    points = []
    for gid in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid) or ""
        if "/" in name or model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue  # a robot's geom (robot0/...), the floor or a collision plane
        centre, half = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:]
        local = centre + corners * half
        rot = data.geom_xmat[gid].reshape(3, 3)
        points.append(data.geom_xpos[gid] + local @ rot.T)
    return np.concatenate(points)


def camera_axes(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) unit vectors of MuJoCo's free camera at these angles (degrees),
    as mjv_updateCamera computes them."""
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return np.cross(forward, up), up, forward


def _fit(u: np.ndarray, z: np.ndarray, low: float, high: float) -> tuple[float, float]:
    """The camera's offset o along one screen axis and the largest depth shift d such that every
    point (u: its coordinate on that axis, z: its depth) lies within the view's slopes,
    low <= (u - o) / (z - d) <= high (low < 0 < high: tangents of the view's edges)."""
    # (u - o) <= high (z - d)  <=>  d <= min(z - u / high) + o / high; likewise the low edge
    a, b = np.min(z - u / high), np.min(z - u / low)
    o = (b - a) / (1.0 / high - 1.0 / low)
    return float(o), float(a + o / high)


def _frame(points, aspect, fovy, azimuth, elevation, margin, top, bottom, left):
    """frame_arena's camera position and depth shift d (the larger, the larger the arena)."""
    right, up, forward = camera_axes(azimuth, elevation)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    x, y, z = p @ right, p @ up, p @ forward
    t = math.tan(math.radians(fovy) / 2.0)  # half-height of the view at depth 1
    # normalised coordinates in [-1, 1]: a band takes 2 * its share of the range
    a, d_h = _fit(x, z, (-1.0 + 2.0 * left + margin) * t * aspect, (1.0 - margin) * t * aspect)
    b, d_v = _fit(y, z, (-1.0 + 2.0 * bottom + margin) * t, (1.0 - 2.0 * top - margin) * t)
    d = min(d_h, d_v)
    return a * right + b * up + d * forward, d, float(np.mean(z))


def frame_arena(
    points: np.ndarray,
    aspect: float,
    fovy: float,
    azimuth: float = AZIMUTH,
    elevation: float = ELEVATION,
    margin: float = FRAME_MARGIN,
    top: float = 0.0,
    bottom: float = 0.0,
    left: float = 0.0,
) -> tuple[np.ndarray, float]:
    """MuJoCo free-camera look-at point and distance that frame `points` as closely as they fit.

    Args:
      points: (n, 3) world points that must all be in view (`arena_points`).
      aspect: the viewport's width / height.
      fovy: MuJoCo's vertical field of view, degrees (model.vis.global_.fovy).
      azimuth, elevation: the camera's direction, degrees (MuJoCo's free camera).
      margin: the share of the half-width and half-height left free around the points.
      top, bottom, left: the shares of the viewport's height (top, bottom) and width (left)
        kept clear along those edges (text boxes).

    Returns:
      (lookat (3,), distance): the camera sits at lookat - distance * forward, with the look-at
      point where its axis meets the floor (z = 0) when it looks down.
    """
    if aspect <= 0 or not 0 < fovy < 180:
        raise ValueError(f"aspect must be > 0 and fovy in (0, 180) degrees, not {aspect}, {fovy}")
    if min(top, bottom, left) < 0 or top + bottom + margin >= 1 or left + margin >= 1:
        raise ValueError(f"top {top}, bottom {bottom}, left {left}: no room left for the view")
    camera, d, depth = _frame(points, aspect, fovy, azimuth, elevation, margin, top, bottom, left)
    forward = camera_axes(azimuth, elevation)[2]
    if forward[2] < -1e-9 and camera[2] > 0:
        distance = -camera[2] / forward[2]  # along the axis down to the floor
    else:
        distance = depth - d  # to the points' mean depth
    return camera + distance * forward, float(distance)


def text_box(left: str, right: str) -> tuple[int, int]:
    """The size (px) of one of the viewer's text boxes (two columns of lines), estimated with
    TEXT_LINE_PX a line and TEXT_CHAR_PX a character."""
    lines = max(left.count("\n"), right.count("\n")) + 1
    chars = max(map(len, left.split("\n"))) + max(map(len, right.split("\n")))
    return chars * TEXT_CHAR_PX + 2 * TEXT_PAD_PX + TEXT_GAP_PX, lines * TEXT_LINE_PX + TEXT_PAD_PX


def frame_clear_of_text(
    points: np.ndarray,
    size: tuple[int, int],
    fovy: float,
    top_left: tuple[int, int] = (0, 0),
    bottom_px: int = 0,
) -> tuple[np.ndarray, float]:
    """`frame_arena` in a viewport of `size` (w, h px) with a text box of `top_left` (w, h px)
    at its top left and a band of `bottom_px` along its bottom: the arena goes below the box or
    to its right, whichever lets it be drawn larger (a box wider or taller than MAX_TEXT_SHARE
    of the viewport is not avoided that way: the arena may pass under it)."""
    w, h = size
    bottom = min(bottom_px / h, 0.1)
    candidates = [(0.0, 0.0)]  # (top, left)
    if top_left[1] / h <= MAX_TEXT_SHARE:
        candidates.append((top_left[1] / h, 0.0))
    if top_left[0] / w <= MAX_TEXT_SHARE:
        candidates.append((0.0, top_left[0] / w))
    if len(candidates) > 1:
        candidates = candidates[1:]  # the arena clear of the box, if it can be
    best = max(
        candidates,
        key=lambda c: _frame(points, w / h, fovy, AZIMUTH, ELEVATION, FRAME_MARGIN, c[0],
                             bottom, c[1])[1],
    )  # fmt: skip
    return frame_arena(points, w / h, fovy, top=best[0], bottom=bottom, left=best[1])


@contextmanager
def stop_requests() -> Iterator[threading.Event]:
    """Within (in the main thread): SIGINT and SIGTERM set the event yielded instead of raising,
    so that the loop that runs the viewer closes it as its close button does; the previous
    handlers come back on exit. Outside the main thread (no handler allowed) nothing changes."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def ask(signum: int, frame) -> None:
        stop.set()

    before = {s: signal.signal(s, ask) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def check_display() -> None:
    """RuntimeError unless GLFW can start here (MuJoCo's viewer would only print that it
    cannot, and return)."""
    import warnings

    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # glfw's own warning says the same as the error
        ok = glfw.init()
    if not ok:
        raise RuntimeError("GLFW cannot start: no display (set DISPLAY, or run under Xvfb)")
    glfw.terminate()


class _Framing:
    """The default camera, framed again while the window's size changes, until the mouse moves
    the camera elsewhere."""

    def __init__(self, view: TrialView):
        self.points = arena_points(view.model, view.data)
        self.fovy = float(view.model.vis.global_.fovy)
        self.size: tuple[int, int] | None = None
        self.set: tuple[float, ...] | None = None  # the camera as last framed

    def update(self, handle, top_left: tuple[int, int], bottom_px: int) -> None:
        """Frame the arena if the viewport's size changed and the camera is still as framed
        (clear of a text box of `top_left` (w, h px) and a band of `bottom_px` at the bottom)."""
        viewport = handle.viewport
        size = None if viewport is None else (int(viewport.width), int(viewport.height))
        if size is None or min(size) < 1 or size == self.size:
            return
        cam = handle.cam
        now = (*cam.lookat, cam.distance, cam.azimuth, cam.elevation)
        if self.set is not None and not np.allclose(now, self.set):
            return  # moved by the mouse: left where the user put it
        lookat, distance = frame_clear_of_text(self.points, size, self.fovy, top_left, bottom_px)
        with handle.lock():
            cam.azimuth, cam.elevation = AZIMUTH, ELEVATION
            cam.lookat[:], cam.distance = lookat, distance
        self.size, self.set = size, (*lookat, distance, AZIMUTH, ELEVATION)


def watch(log: TrialTrace, speed: float = 1.0, close_at_end: bool = False) -> Player:
    """Play `log` in MuJoCo's viewer until its window is closed (or, `close_at_end`, until the
    trial's end has been shown); returns the player's last state.

    Raises:
      KeyboardInterrupt: after Ctrl-C or SIGTERM, once the window is closed (`stop_requests`).
    """
    import mujoco
    import mujoco.viewer

    check_display()
    view = TrialView(log)
    player = Player(n_cycles=log.n_snapshots, speed=float(speed))
    keys: list[int] = []  # from the viewer's thread; handled in this one
    view.pose(0)
    with stop_requests() as stop:
        with mujoco.viewer.launch_passive(
            view.model, view.data, key_callback=keys.append, show_left_ui=False,
            show_right_ui=False,
        ) as handle:  # fmt: skip
            framing = _Framing(view)
            # the readings box at its widest (a row with light readings) and tallest (the end,
            # with the result)
            last = Player(n_cycles=player.n_cycles, k=player.n_cycles - 1)
            first, end = overlay_texts(log, 0, player), overlay_texts(log, last.k, last)
            (w0, h0), (w1, h1) = text_box(*first[0]), text_box(*end[0])
            box = (max(w0, w1), max(h0, h1))
            keys_px = text_box(*first[1])[1]
            shown = -1
            while handle.is_running() and not stop.is_set():
                while keys:
                    player.key(keys.pop(0))
                player.advance(time.monotonic())
                if player.k != shown:
                    with handle.lock():
                        view.pose(player.k)
                        view.draw_centroid(handle.user_scn, player.k)
                    shown = player.k
                texts = overlay_texts(log, player.k, player)
                framing.update(handle, box, keys_px)
                handle.set_texts(  # takes the viewer's lock itself
                    [
                        (None, mujoco.mjtGridPos.mjGRID_TOPLEFT, *texts[0]),
                        (None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, *texts[1]),
                    ]
                )
                handle.sync()
                if close_at_end and player.at_end:
                    time.sleep(0.5)  # the last frame stays up a moment
                    break
                time.sleep(1.0 / 60.0)
        # the window is closed here (the handle's exit), as by its close button
    if stop.is_set():
        raise KeyboardInterrupt
    return player

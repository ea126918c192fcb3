"""Watching one trial in MuJoCo's interactive viewer (`mujoco.viewer`): `swarmjoco view`.

The trial is simulated first (`swarmjoco.trace.trace_trial`, the engine's own trial), then played
on the render scene cycle by cycle, in real time (0.1 s of simulated time per cycle) or at
`speed` times it, with the readings written over the view: each robot's type and the eta it
emits, the light readings of the robots that carry light sensors, the group's centroid and its
distance to the light (the centroid is also drawn, as a small white sphere on the floor).
Keys: space pauses and resumes, the right arrow steps one cycle (pausing first), the left arrow
steps back one, + and - double or halve the speed; the mouse moves the camera as in MuJoCo's
viewer. The viewer needs a display (on a machine without one: Xvfb).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from swarmjoco import geometry as g
from swarmjoco.figures import HEADING_RGBA, eta_rgba, speaker_radius
from swarmjoco.trace import TrialTrace

# GLFW key codes the viewer passes to key_callback
KEY_SPACE, KEY_RIGHT, KEY_LEFT = 32, 262, 263
KEY_PLUS, KEY_KP_PLUS, KEY_MINUS, KEY_KP_MINUS, KEY_EQUAL = 43, 334, 45, 333, 61
MAX_SPEED = 1000.0
CENTROID_RGBA = (1.0, 1.0, 1.0, 0.9)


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
        self._debt += (now - last) * self.speed / g.CONTROL_DT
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
    """What the overlay shows of row k: time, cycle, collisions, per robot (type, eta emitted,
    eta heard, light readings or None), the centroid and its distance to the light."""
    kinds = log.layout.kinds_at(int(log.cycle[k]))
    centroid = log.pose[k, :, :2].mean(axis=0)
    robots = []
    for i, kind in enumerate(kinds):
        light = log.light_of(i)
        emitted = float(log.eta_emitted[k, i])
        robots.append(
            {
                "name": log.layout.names[i],
                "kind": kind,
                "eta_emitted": emitted,
                "eta_heard": float(log.eta_heard[k, i]),
                "light": None if light is None else [float(v) for v in light[k]],
            }
        )
    return {
        "time": float(log.time[k]),
        "cycle": int(log.cycle[k]),
        "cycles": int(log.cycle[-1]),
        "collisions": int(log.collisions[k]),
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
        f"{r['cycle']} of {r['cycles']}",
        str(r["collisions"]),
        f"{player.speed:g}x real time, {state}",
    ]
    for rob in r["robots"]:
        left.append(f"{rob['name']} R_{rob['kind']}")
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
        """Robots at row k; loudspeakers coloured and sized by the eta they emit there."""
        import mujoco

        m, d, log = self.model, self.data, self.log
        eta = np.nan_to_num(log.eta_emitted[k])
        d.qpos[self.scene.qpos_adr] = log.pose[k]
        d.ctrl[self.scene.speaker_ctrl] = eta
        m.site_rgba[self.speaker] = eta_rgba(eta)
        m.site_size[self.speaker, 0] = speaker_radius(eta)
        mujoco.mj_forward(m, d)

    def draw_centroid(self, scn, k: int) -> None:
        """The group's centroid as a small sphere on the floor, in the viewer's user scene."""
        import mujoco

        x, y = self.log.pose[k, :, :2].mean(axis=0)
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


def watch(log: TrialTrace, speed: float = 1.0, close_at_end: bool = False) -> Player:
    """Play `log` in MuJoCo's viewer until its window is closed (or, `close_at_end`, until the
    last cycle has been shown); returns the player's last state."""
    import mujoco
    import mujoco.viewer

    check_display()
    view = TrialView(log)
    player = Player(n_cycles=log.n_cycles, speed=float(speed))
    keys: list[int] = []  # from the viewer's thread; handled in this one
    view.pose(0)
    with mujoco.viewer.launch_passive(
        view.model, view.data, key_callback=keys.append, show_left_ui=False, show_right_ui=False
    ) as handle:
        with handle.lock():
            handle.cam.azimuth, handle.cam.elevation = 90.0, -60.0
            handle.cam.distance, handle.cam.lookat[:] = 2.6, [-0.5, -0.25, 0.0]  # clear of the text
        shown = -1
        while handle.is_running():
            while keys:
                player.key(keys.pop(0))
            player.advance(time.monotonic())
            if player.k != shown:
                with handle.lock():
                    view.pose(player.k)
                    view.draw_centroid(handle.user_scn, player.k)
                shown = player.k
            texts = overlay_texts(log, player.k, player)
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
    return player

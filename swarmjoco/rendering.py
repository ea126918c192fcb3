"""Offscreen videos of a trial: MuJoCo's renderer with no window (EGL, else OSMesa) to H.264 MP4.

A video is drawn from a `swarmjoco.trace.TrialTrace`: frame k shows the poses at the start of
the cycle of row k (simulated time (t - 1) * 0.1 s, printed in the frame), each loudspeaker
coloured and sized by the eta it is emitting then (`eta_heard`, the eta the sound readings of
that cycle used: dark blue when silent, bright magenta at 1; the same colours as the Foxglove
scene of a recording), the heading as an orange bar from the centre to the perimeter, each
robot's body in its own colour (the one of every figure: swarmjoco.figures) and, seen from
above, tagged with its name and type (robot0 R_IR, robot1 R_IR, robot2 R_AL; a team of N robots
robot0 .. robot{N-1}, from the trace's layout), the light as its
bulb over a translucent yellow disc of radius 0.10 m (the zone the centroid must reach), and the
environment in the text band.

Frames: one per control cycle by default, played at 10 frames/s, which is real time, and a last
one of the trial's end (the poses and collision count after the last cycle: a trial of T cycles
gives T + 1 frames). `fps` sets the playback rate and `every` keeps one frame in `every` cycles
(the end frame is always kept), so the video plays fps * every / 10 times faster than real time
(fps 30: 3x; fps 20 with every 5: 10x).

GL: MuJoCo fixes its OpenGL backend when it is first imported (MUJOCO_GL; swarmjoco's command line
sets egl unless told otherwise). If no context can be made with that backend, the others (egl,
osmesa) are probed in a subprocess and the video is drawn by a child process that uses the first
that works; if none does, `RenderingUnavailable` says what failed and how to fix it.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from swarmjoco import geometry
from swarmjoco.figures import HEADING_RGBA, eta_rgba, robot_rgba, speaker_radius
from swarmjoco.io import atomic_output
from swarmjoco.scene import make_scene
from swarmjoco.task import LIGHT_REACHED
from swarmjoco.team import PAPER, Layout
from swarmjoco.trace import TrialTrace

CAMERAS = ("top", "follow")
BACKENDS = ("egl", "osmesa")
MAX_SIZE = 4096
# The arena's outer extent (the drawn walls are 0.03 m thick outside the free space), m.
ARENA_X = (-geometry.CORRIDOR_X - 0.03, geometry.CORRIDOR_X + 0.03)
ARENA_Y = (geometry.LEG_END_Y - 0.03, geometry.CORRIDOR_Y + 0.03)
FOLLOW_DISTANCE = 1.1  # m from the centroid, 60 degrees above the horizon, looking north
FOLLOW_ELEVATION = -60.0
GOAL_RGBA = (1.0, 0.85, 0.1, 0.45)


class RenderingUnavailable(OSError):
    """No OpenGL context for offscreen rendering could be made (one-line message)."""


class GLContextError(RenderingUnavailable):
    """This process's MuJoCo could not make an offscreen GL context (others may)."""


@dataclass(frozen=True)
class VideoOptions:
    """How a trial is filmed.

    width, height: frame size in pixels, even (H.264 in yuv420p needs even sizes).
    fps: playback frames per second; every: one frame per `every` control cycles.
    camera: 'top' (the whole arena from above, orthographic) or 'follow' (tracks the centroid).
    samples: multisample anti-aliasing samples (MuJoCo's offsamples). 0 by default: with Mesa's
      software renderer 4 samples cost about four times the frame time.
    """

    width: int = 640
    height: int = 480
    fps: float = 10.0
    every: int = 1
    camera: str = "top"
    samples: int = 0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, int) or not 16 <= v <= MAX_SIZE or v % 2:
                raise ValueError(
                    f"{name} must be an even number of pixels in [16, {MAX_SIZE}], not {v!r}"
                )
        if not (isinstance(self.fps, int | float) and 0.0 < self.fps <= 240.0):
            raise ValueError(f"fps must be in (0, 240], not {self.fps!r}")
        if not isinstance(self.every, int) or self.every < 1:
            raise ValueError(f"every must be a positive integer, not {self.every!r}")
        if self.camera not in CAMERAS:
            raise ValueError(f"camera must be 'top' or 'follow', not {self.camera!r}")
        if not isinstance(self.samples, int) or not 0 <= self.samples <= 16:
            raise ValueError(f"samples must be an integer in [0, 16], not {self.samples!r}")

    @property
    def speed(self) -> float:
        """How many times faster than real time the video plays."""
        return self.fps * self.every * geometry.CONTROL_DT

    def frame_rows(self, log: TrialTrace) -> list[int]:
        """The snapshots of `log` that become frames (`TrialTrace.snapshot`): every `every`-th
        row from the first, then the trial's end (the state after the last cycle), so that the
        last frame shows the poses and collisions the trial ended with."""
        rows = list(range(0, log.n_cycles, self.every))
        if log.has_end:
            rows.append(log.n_cycles)
        return rows


# ----------------------------------------------------------------------------------------------
# GL backends
def current_backend() -> str:
    """The OpenGL backend this process's MuJoCo uses ('egl', 'osmesa', 'glfw', ...)."""
    cls = getattr(mujoco, "GLContext", None)
    module = getattr(cls, "__module__", "") or ""
    leaf = module.rsplit(".", 1)[-1]
    if leaf in ("egl", "osmesa", "glfw", "cgl", "wgl"):
        return leaf
    return os.environ.get("MUJOCO_GL", "glfw").lower() or "glfw"


_PROBE = (
    "import mujoco\n"
    "r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 16, 16)\n"
    "r.render()\n"
    "r.close()\n"
)


def _child_env(backend: str) -> dict[str, str]:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend  # mujoco.egl / mujoco.osmesa insist on their own
    return env


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else "failed"


def probe_backend(backend: str, timeout: float = 60.0) -> str | None:
    """Try to render with `backend` in a fresh process: None if it works, else why not."""
    try:
        out = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=_child_env(backend),
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None if out.returncode == 0 else _last_line(out.stderr)


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__


def unavailable_message(errors: dict[str, str]) -> str:
    tried = "; ".join(f"MUJOCO_GL={b}: {e}" for b, e in errors.items())
    return (
        f"no OpenGL context for offscreen rendering ({tried}); install Mesa's EGL "
        "(apt-get install libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL "
        "to a backend that works here"
    )


def gl_backend() -> str | None:
    """A backend that renders here, this process's own first; None if there is none."""
    here = current_backend()
    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
        return here
    except Exception:  # noqa: BLE001 - any failure to make a context means "not this one"
        pass
    for backend in BACKENDS:
        if backend != here and probe_backend(backend) is None:
            return backend
    return None


# ----------------------------------------------------------------------------------------------
# Frames
class TrialRenderer:
    """Draws frames of a trial's scene; owns a render-model copy whose speaker sites it recolours.

    Raises:
      GLContextError: this process's MuJoCo cannot make an offscreen context.
    """

    def __init__(self, env: str, options: VideoOptions, layout: Layout = PAPER):
        self.options = options
        self.layout = layout
        # our own copy: its site colours change per frame
        scene = make_scene(env, render=True, layout=layout)
        m = scene.model
        self.scene, self.model = scene, m
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, options.width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, options.height)
        m.vis.quality.offsamples = options.samples
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # poses only
        names = layout.names
        self.speaker = np.array([m.site(f"{r}/speaker").id for r in names])
        heading = np.array([m.site(f"{r}/heading").id for r in names])
        # The heading: an orange bar from the centre to just past the perimeter, above the
        # loudspeaker disc (which grows with eta) so that neither hides the other.
        m.site_rgba[heading] = HEADING_RGBA
        m.site_size[heading] = [0.032, 0.007, 0.0015]
        m.site_pos[heading] = [0.032, 0.0, 0.1075]
        m.site_pos[self.speaker, 2] = 0.1045
        m.site_size[self.speaker, 1] = 0.001
        # one colour per robot, the one of every figure (swarmjoco.figures)
        for i, r in enumerate(names):
            m.geom_rgba[m.geom(f"{r}/body").id] = robot_rgba(i)
        self.data = mujoco.MjData(m)
        self.light_xy = scene.light_xy
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = 90.0  # looking north: x to the right, y up the frame
        self._font, self._line_px = _font(options.height)
        self._tag_font = _font(round(options.height * 0.75))[0]
        n_lines = len(frame_lines(None, 0, options.width, layout.n))
        self.band_px = n_lines * self._line_px + 8  # the text band at the top of the frame
        if options.camera == "top":
            # The arena's fixed orthographic camera 'top' (models/arena.xml), straight above:
            # the whole arena fills the frame below the text band, with no parallax (the bulb
            # is drawn right over the light). A fixed orthographic camera's fovy is its view
            # height in metres in every MuJoCo release; a free one's is not (MuJoCo 4.1 derives
            # it from the distance and global/fovy in degrees, where 4.0 read global/fovy as
            # metres), so the free camera cannot give the same frame on both.
            top = m.camera("top").id
            span_x, span_y = ARENA_X[1] - ARENA_X[0] + 0.04, ARENA_Y[1] - ARENA_Y[0] + 0.04
            free = 1.0 - self.band_px / options.height
            self.view_height = max(span_y / max(free, 0.3), span_x * options.height / options.width)
            bottom = ARENA_Y[0] - 0.02
            self.view_centre = np.array([np.mean(ARENA_X), bottom + self.view_height / 2.0])
            m.cam_fovy[top] = self.view_height
            m.cam_pos[top, :2] = self.view_centre
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self.camera.fixedcamid = top
        else:
            self.camera.orthographic = 0
            self.camera.elevation = FOLLOW_ELEVATION
            self.camera.distance = FOLLOW_DISTANCE
            m.vis.global_.fovy = 45.0
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        try:
            self.renderer = mujoco.Renderer(m, options.height, options.width)
        except Exception as exc:  # noqa: BLE001 - GL context failures come in many types
            raise GLContextError(_reason(exc)) from exc
        # Shadows cost three quarters of the frame time with Mesa and add nothing here.
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0

    def pixel(self, xy: np.ndarray) -> np.ndarray:
        """Pixel (column, row) of world points xy (..., 2) in a 'top' frame."""
        if self.options.camera != "top":
            raise ValueError("pixel() maps the orthographic 'top' camera only")
        h, w = self.options.height, self.options.width
        scale = self.pixels_per_metre
        xy = np.asarray(xy, dtype=float)
        col = w / 2.0 + (xy[..., 0] - self.view_centre[0]) * scale
        row = h / 2.0 - (xy[..., 1] - self.view_centre[1]) * scale
        return np.stack([col, row], axis=-1)

    @property
    def pixels_per_metre(self) -> float:
        """The scale of a 'top' frame."""
        if self.options.camera != "top":
            raise ValueError("pixels_per_metre is the orthographic 'top' camera's scale only")
        return self.options.height / self.view_height

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> TrialRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def kinds(self) -> tuple[str, ...]:
        """The robots' types the tags under them name."""
        return self.layout.kinds

    def frame(self, pose: np.ndarray, eta: np.ndarray, lines: list[Line] = ()) -> np.ndarray:
        """(height, width, 3) uint8 image of the robots at `pose` (N, 3) emitting `eta` (N,)."""
        m, d, scene = self.model, self.data, self.scene
        d.qpos[scene.qpos_adr] = pose
        d.ctrl[scene.speaker_ctrl] = eta
        m.site_rgba[self.speaker] = eta_rgba(eta)
        m.site_size[self.speaker, 0] = speaker_radius(eta)
        mujoco.mj_forward(m, d)
        if self.options.camera == "follow":
            self.camera.lookat[:] = [*np.asarray(pose)[:, :2].mean(axis=0), 0.05]
        self.renderer.update_scene(d, camera=self.camera, scene_option=self.option)
        self._add_goal_zone()
        pixels = self.renderer.render()
        if self.options.camera == "top":
            scale = self.pixels_per_metre
            px = self.pixel(np.asarray(pose)[:, :2])
            tags = [f"robot{i} R_{k}" for i, k in enumerate(self.kinds)]
            _label_robots(pixels, px, self._tag_font, 1.15 * geometry.ROBOT_RADIUS * scale, tags)
        if lines:
            _overlay(pixels, lines, self._font, self.band_px)
        return pixels

    def _add_goal_zone(self) -> None:
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return
        mujoco.mjv_initGeom(
            scn.geoms[scn.ngeom],
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            np.array([LIGHT_REACHED, 0.0005, 0.0]),
            np.array([*self.light_xy, 0.001]),
            np.eye(3).reshape(-1),
            np.array(GOAL_RGBA, dtype=np.float32),
        )
        scn.ngeom += 1


def _font(height: int):
    """A font for the frame text and its line height in pixels."""
    from PIL import ImageFont

    size = max(9, round(height / 32))
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one small bitmap font
        font = ImageFont.load_default()
    top, bottom = font.getbbox("Ag")[1::2]
    return font, int(bottom - top) + 3


Line = str | list[tuple[str, tuple[int, int, int] | None]]


def _overlay(pixels: np.ndarray, lines: list[Line], font, band_px: int) -> None:
    """Print `lines` on a translucent dark band across the top `band_px` rows, in place.

    A line is a string, or a list of (text, rgb) segments: a segment with a colour is drawn
    after a square swatch of that colour (outlined in white, so that black shows too).
    """
    from PIL import Image, ImageDraw

    band_px = min(band_px, pixels.shape[0])
    # Darken and draw on the band only: a full-frame PIL round trip would cost more than a frame.
    band = Image.fromarray((pixels[:band_px] * 0.4).astype(np.uint8))
    draw = ImageDraw.Draw(band)
    step = (band_px - 8) / max(len(lines), 1)
    top, bottom = font.getbbox("Ag")[1::2]
    for i, line in enumerate(lines):
        y = 4 + i * step
        if isinstance(line, str):
            _draw_words(draw, (6, y), line, font, (255, 255, 255))
            continue
        x = 6.0
        for text, rgb in line:
            if rgb is not None:
                side = bottom - top
                draw.rectangle([x, y + top, x + side, y + bottom], fill=rgb, outline=(255,) * 3)
                x += side + 4
            x += _draw_words(draw, (x, y), text, font, (255, 255, 255))
    pixels[:band_px] = np.asarray(band)


def _word_gap(font) -> float:
    """The width drawn for a space: the font's own (2 px in Pillow's default font at the tags'
    size, narrower than some gaps within a word, so "robot1 R_IR" read "robot1R_IR") or the
    width of an "n", whichever is wider."""
    return max(font.getlength(" "), font.getlength("n"))


def _words_length(text: str, font) -> float:
    """The width `_draw_words` draws `text` in."""
    words = text.split(" ")
    return sum(font.getlength(w) for w in words) + _word_gap(font) * (len(words) - 1)


def _draw_words(draw, xy: tuple[float, float], text: str, font, fill) -> float:
    """Draw `text` at `xy` with each space `_word_gap` wide; returns the width drawn."""
    x, y = xy
    gap = _word_gap(font)
    for j, word in enumerate(text.split(" ")):
        if j:
            x += gap
        if word:
            draw.text((x, y), word, font=font, fill=fill)
            x += font.getlength(word)
    return x - xy[0]


def _robot_rgb(i: int) -> tuple[int, int, int]:
    from swarmjoco.figures import robot_rgba

    return tuple(round(255 * c) for c in robot_rgba(i)[:3])


def _label_robots(pixels: np.ndarray, px: np.ndarray, font, below_px: float, tags) -> None:
    """Write each robot's tag ("robot0 R_IR") under it, in place, on a white tag outlined in
    the robot's colour. Only the tags' pixels go through PIL (cheap)."""
    from PIL import Image, ImageDraw

    h, w = pixels.shape[:2]
    for i, (col, row) in enumerate(px):
        text = tags[i]
        left, top, right, bottom = font.getbbox(text)
        ink = right - left + _words_length(text, font) - font.getlength(text)  # wider spaces
        tw, th = int(ink) + 6, int(bottom - top) + 6
        x0 = int(round(col - tw / 2))
        y0 = int(round(row + below_px))
        x0, y0 = min(max(x0, 0), w - tw), min(max(y0, 0), h - th)
        if tw > w or th > h:
            continue
        tag = Image.new("RGB", (tw, th), (255, 255, 255))
        draw = ImageDraw.Draw(tag)
        draw.rectangle([0, 0, tw - 1, th - 1], outline=_robot_rgb(i), width=2)
        _draw_words(draw, (3 - left, 3 - top), text, font, (0, 0, 0))
        pixels[y0 : y0 + th, x0 : x0 + tw] = np.asarray(tag)


ETA_PER_LINE = 3  # robots per line of eta in the text band (the paper's team: one line)


def frame_lines(log: TrialTrace | None, k: int, width: int, n_robots: int = 3) -> list[Line]:
    """The text printed on frame k (row k of the log, or its end for k = log.n_cycles: the
    state after the last cycle, `TrialTrace.snapshot`): the environment, simulated time, cycle,
    collisions, and each robot (its colour, name, type) with the eta it emits, ETA_PER_LINE
    robots a line.

    With log None, placeholder lines of the same count for `n_robots` (to size the text band).
    """
    if log is None:
        lines: list[Line] = ["t"] + ["eta"] * -(-n_robots // ETA_PER_LINE)
    else:
        snap = log.snapshot(k)
        tags = [
            (f"robot{i} R_{kind} {snap.eta[i]:.2f}  ", _robot_rgb(i))
            for i, kind in enumerate(snap.kinds)
        ]
        when = f"end after cycle {snap.cycle - 1}" if snap.end else f"cycle {snap.cycle}"
        lines = [
            f"t = {snap.time:6.1f} s   {when}   C = {snap.collisions}   Env. {log.env} (light "
            f"{'left' if log.env == 'L' else 'right'})",
        ]
        for first in range(0, len(tags), ETA_PER_LINE):
            lines.append([("eta:  " if first == 0 else "      ", None)]
                         + tags[first : first + ETA_PER_LINE])  # fmt: skip
    if width >= 480:
        lines.append("heading orange bar; speaker disc blue (eta 0) to magenta (eta 1)")
    return lines


# ----------------------------------------------------------------------------------------------
# Videos
def encode_frames(
    log: TrialTrace,
    out: Path,
    options: VideoOptions,
    renderer: TrialRenderer,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Render every frame of `log` into an H.264 MP4 at `out`, atomically; returns the count."""
    import imageio_ffmpeg

    n = 0
    # The temporary name ends in .mp4: ffmpeg picks the container from it.
    with atomic_output(out, suffix=".tmp.mp4") as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (options.width, options.height),
            fps=options.fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-preset", "veryfast", "-crf", "20", "-movflags", "+faststart"],
        )
        writer.send(None)
        try:
            for k in options.frame_rows(log):
                snap = log.snapshot(k)
                lines = frame_lines(log, k, options.width, log.n_robots)
                pixels = renderer.frame(snap.pose, snap.eta, lines)
                writer.send(np.ascontiguousarray(pixels))
                n += 1
                if progress is not None:
                    progress(1)
        finally:
            writer.close()
    return n


def render_video(
    log: TrialTrace,
    out: str | Path,
    options: VideoOptions | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Film the trial in `log` into the MP4 file `out` (replaced atomically); returns the frames.

    Raises:
      RenderingUnavailable: no OpenGL backend works on this machine.
    """
    options = options or VideoOptions()
    out = Path(out)
    try:
        renderer = TrialRenderer(log.env, options, log.layout)
    except GLContextError as exc:
        here = current_backend()
        errors = {here: str(exc)}
        for backend in BACKENDS:
            if backend == here:
                continue
            err = probe_backend(backend)
            if err is None:
                return _render_in_child(log, out, options, backend)
            errors[backend] = err
        raise RenderingUnavailable(unavailable_message(errors)) from None
    with renderer:
        return encode_frames(log, out, options, renderer, progress)


def _render_in_child(log: TrialTrace, out: Path, options: VideoOptions, backend: str) -> int:
    """Render in a fresh Python process whose MuJoCo uses `backend`."""
    job = pickle.dumps({"log": log, "out": str(out), "options": options})
    proc = subprocess.run(
        [sys.executable, "-c", "from swarmjoco.rendering import _child_main; _child_main()"],
        input=job,
        env=_child_env(backend),
        capture_output=True,
    )
    if proc.returncode != 0:
        raise RenderingUnavailable(
            f"rendering with MUJOCO_GL={backend} failed: {_last_line(proc.stderr.decode())}"
        )
    return int(proc.stdout.decode().strip().splitlines()[-1])


def _child_main() -> None:
    job = pickle.loads(sys.stdin.buffer.read())
    with TrialRenderer(job["log"].env, job["options"], job["log"].layout) as renderer:
        n = encode_frames(job["log"], Path(job["out"]), job["options"], renderer)
    print(n)

"""Offscreen videos: they decode with the right frames and size, show what they must, fail cleanly.

Tests that need OpenGL skip where no backend (egl, osmesa) can make a context.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco import rendering as rd
from swarmjoco import task as tk
from swarmjoco.cli import main
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

W, H = 160, 120
CYCLES = 30


@pytest.fixture(scope="module")
def backend():
    found = rd.gl_backend()
    if found is None:
        pytest.skip("no OpenGL backend for offscreen rendering (egl, osmesa) on this machine")
    return found


@pytest.fixture(scope="module")
def log():
    genes = np.random.default_rng(9).uniform(size=84)  # robots that move, turn and sing
    return trace_trial(genes, Trial(0, "L", 1), tk.preset(cycles=CYCLES, noise=False))


@pytest.fixture(scope="module")
def top(backend):
    if backend != rd.current_backend():
        pytest.skip(f"this process's MuJoCo cannot render; {backend} works only in a child")
    with rd.TrialRenderer("L", rd.VideoOptions(width=W, height=H)) as renderer:
        yield renderer


def read_video(path):
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen]
    return meta, np.stack(frames)


def check_video(meta, frames, n, band_px=0):
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (W, H)
    assert frames.shape == (n, H, W, 3)
    scene = frames[:, band_px:].astype(float)
    assert all(f.std() > 10.0 for f in scene), "a frame is blank"
    assert np.abs(scene[-1] - scene[0]).mean() > 0.5, "the scene does not change over time"
    assert (np.abs(np.diff(scene, axis=0)).mean(axis=(1, 2, 3)) > 0.0).all(), "a frame repeats"


def test_video_decodes_with_expected_frames_and_size(backend, log, tmp_path):
    out = tmp_path / "trial.mp4"
    n = rd.render_video(log, out, rd.VideoOptions(width=W, height=H))
    assert n == log.n_cycles + 1 == CYCLES + 1  # a frame per cycle, then the trial's end
    meta, frames = read_video(out)
    assert meta["fps"] == pytest.approx(10.0)
    check_video(meta, frames, CYCLES + 1, band_px=30)
    assert [p.name for p in tmp_path.iterdir()] == ["trial.mp4"]  # no temporary file left


def test_every_and_fps_subsample_and_speed_up(backend, log, tmp_path):
    out = tmp_path / "fast.mp4"
    options = rd.VideoOptions(width=W, height=H, fps=5, every=3, camera="follow")
    assert options.speed == pytest.approx(1.5)
    assert options.frame_rows(log) == [*range(0, CYCLES, 3), CYCLES]  # and the end
    assert rd.render_video(log, out, options) == 11
    meta, frames = read_video(out)
    assert meta["fps"] == pytest.approx(5.0)
    check_video(meta, frames, 11, band_px=30)


def _disc(renderer, xy, radius_m):
    """Pixels within radius_m of world point xy in a 'top' frame (a boolean mask)."""
    col, row = renderer.pixel(xy)
    rows, cols = np.mgrid[0 : renderer.options.height, 0 : renderer.options.width]
    return (cols - col) ** 2 + (rows - row) ** 2 <= (radius_m * renderer.pixels_per_metre) ** 2


def test_robots_eta_heading_and_light_are_visible(top):
    pose = np.array([[-0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    quiet = top.frame(pose, np.zeros(3)).astype(float)
    loud = top.frame(pose, np.array([1.0, 0.0, 0.0])).astype(float)
    turned = top.frame(pose + [[0, 0, np.pi], [0, 0, 0], [0, 0, 0]], np.zeros(3)).astype(float)
    inside = [_disc(top, pose[i, :2], 0.8 * g.ROBOT_RADIUS) for i in range(3)]
    changed = np.abs(loud - quiet).sum(axis=-1) > 30
    assert changed[inside[0]].any(), "robot 0's eta is not visible"
    assert not changed[inside[1] | inside[2]].any(), "eta of robot 0 drawn elsewhere"
    assert (np.abs(turned - quiet).sum(axis=-1) > 30)[inside[0]].any(), "heading not visible"
    # one colour per robot, the figures' (robot0 blue #0072B2, robot1 green #009E73, robot2
    # black #1A1A1A): compare a ring of the body outside the speaker and heading bar
    ring = [
        _disc(top, pose[i, :2], 0.9 * g.ROBOT_RADIUS)
        & ~_disc(top, pose[i, :2], 0.7 * g.ROBOT_RADIUS)
        for i in range(3)
    ]
    r0, r1, r2 = (np.median(quiet[r], axis=0) for r in ring)  # RGB, shaded by the lights
    assert r0[2] > r0[0] + 60 and r0[2] > r0[1] + 20, r0  # blue
    assert r1[1] > r1[0] + 60 and r1[1] > r1[2] + 10, r1  # green
    assert r2.max() < 60, r2  # black
    light = quiet[_disc(top, g.LIGHT_POSITIONS["L"], 0.05)]
    assert (light[:, 0] > 200).mean() > 0.9 and (light[:, 2] < 150).mean() > 0.5, "light"


@pytest.mark.parametrize("size", [(W, H), (640, 480)])
def test_default_camera_shows_the_whole_arena(backend, size):
    # The default camera films the arena from above, orthographic. Worked by hand: the drawn
    # walls' outer faces span x in [-0.93, 0.93] and y in [-0.83, 0.28]
    # (swarmjoco/models/arena.xml); the view keeps 0.02 m around them, so the scale is
    # min(w / 1.90, (h - band) / 1.15) px/m and the arena's bottom edge is 0.02 m above the
    # frame's, centred left to right. (MuJoCo 4.1 reads an orthographic free camera's fovy
    # differently from 4.0: this frame was a close-up of the floor there.)
    if backend != rd.current_backend():
        pytest.skip(f"this process's MuJoCo cannot render; {backend} works only in a child")
    w, h = size
    with rd.TrialRenderer("L", rd.VideoOptions(width=w, height=h)) as top:
        pose = np.array([[-0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
        frame = top.frame(pose, np.zeros(3)).astype(float)
        band = top.band_px
    scale = min(w / 1.90, (h - band) / 1.15)
    left, right = w / 2 - 0.93 * scale, w / 2 + 0.93 * scale
    bottom = h - 0.02 * scale
    upper = bottom - 1.11 * scale
    wall = (frame[..., 0] - frame[..., 2] > 25) & (frame[..., 0] < 170)  # brown, 0.42 0.30 0.22
    assert wall.any(), "no wall in the frame"
    rows, cols = np.nonzero(wall)
    assert abs(cols.min() - left) <= 1.5 and abs(cols.max() - right) <= 1.5, (cols.min(), left)
    assert abs(rows.min() - upper) <= 1.5 and abs(rows.max() - bottom) <= 1.5, (rows.min(), upper)
    # each of the four walls, 0.03 m thick: brown across the middle of its span
    t = 0.03 * scale
    mid_col, mid_row = round(w / 2), round((upper + bottom) / 2)
    assert wall[round(upper) : round(upper + t), mid_col].all(), "north wall"
    assert wall[round(bottom - t) : round(bottom), mid_col].all(), "south wall"
    assert wall[mid_row, round(left) : round(left + t)].all(), "west wall"
    assert wall[mid_row, round(right - t) : round(right)].all(), "east wall"
    # the floor inside the east leg is the light checker, not wall
    leg = frame[mid_row, round(w / 2 + 0.5 * scale) : round(w / 2 + 0.8 * scale)]
    assert (leg > 150).all(), "east leg floor"
    # pixel(), which places the robots' tags, maps the arena's corner where the frame shows it
    np.testing.assert_allclose(top.pixel(np.array([0.93, -0.83])), [right, bottom], atol=1e-9)


def test_time_is_printed(top, log):
    pose, eta = log.pose[0], log.eta_heard[0]
    a = top.frame(pose, eta, ["t =    0.0 s"]).astype(float)
    b = top.frame(pose, eta, ["t =    1.0 s"]).astype(float)
    band = top.band_px
    assert np.abs(a[:band] - b[:band]).sum() > 0, "the time text is not drawn"
    np.testing.assert_array_equal(a[band:], b[band:])
    lines = rd.frame_lines(log, 12, W)
    assert lines[0].startswith("t =    1.2 s") and "cycle 13" in lines[0]


def test_the_last_frame_shows_the_trials_end():
    # a trial whose last cycle collides (C 3 before it, 5 after): the video ends on the state
    # after the last cycle, with the trial's count, not on the last cycle's start
    genes = np.random.default_rng(9).uniform(size=84)
    log = trace_trial(genes, Trial(0, "L", 1), tk.preset(cycles=300))
    final = log.result["parts"]["collisions"]
    assert log.result["end"] == "collisions" and log.collisions[-1] < final
    rows = rd.VideoOptions(every=7).frame_rows(log)
    assert rows[-1] == log.n_cycles and rows[:-1] == list(range(0, log.n_cycles, 7))
    last = rd.frame_lines(log, rows[-1], W)[0]
    t_end = log.result["cycles"] * g.CONTROL_DT
    assert last.startswith(f"t = {t_end:6.1f} s") and f"C = {final} " in last
    assert f"end after cycle {log.result['cycles']}" in last
    assert f"C = {log.collisions[-1]} " in rd.frame_lines(log, log.n_cycles - 1, W)[0]


@pytest.mark.parametrize("height", [120, 480, 1080])
@pytest.mark.parametrize("tag", ["robot0 R_IR", "robot1 R_IR", "robot2 R_AL"])
def test_a_robots_tag_shows_the_space_between_its_name_and_type(height, tag):
    # "robot1 R_IR", not "robot1R_IR": the default font draws a space 2 px wide at the tags'
    # size (480-px frames), hardly wider than the gaps inside a word; the tag draws it at least
    # an "n" wide
    font = rd._font(round(height * 0.75))[0]
    pixels = np.full((120, 400, 3), 255, np.uint8)
    rd._label_robots(pixels, np.array([[200.0, 20.0]]), font, 0.0, [tag])
    inked = np.flatnonzero((pixels < 250).any(axis=(1, 2)))
    cols = np.flatnonzero((pixels < 250).any(axis=(0, 2)))
    inner = pixels[inked[0] + 3 : inked[-1] - 2, cols[0] + 3 : cols[-1] - 2]  # inside the border
    ink = np.flatnonzero((inner.min(axis=-1) < 128).any(axis=0))
    gaps = sorted(np.diff(ink) - 1)  # blank columns between inked ones
    assert gaps[-1] >= 2 * gaps[-2] and gaps[-1] >= font.getlength("n") - 1, gaps[-3:]
    assert ink[0] >= 0 and ink[-1] < inner.shape[1]  # the wider text still fits its tag


def test_child_process_renders_with_a_named_backend(backend, log, tmp_path):
    out = tmp_path / "child.mp4"
    options = rd.VideoOptions(width=W, height=H, every=10)
    assert rd._render_in_child(log, out, options, backend) == 4  # 3 cycles and the end
    meta, frames = read_video(out)
    assert frames.shape == (4, H, W, 3)


def test_render_cli(backend, tmp_path, capsys):
    genotype = tmp_path / "g.json"
    genotype.write_text(json.dumps({"genes": np.random.default_rng(9).uniform(size=84).tolist()}))
    out = tmp_path / "v.mp4"
    argv = ["render", str(genotype), "--env", "R", "--out", str(out), "--cycles", "12"]
    assert main([*argv, "--width", str(W), "--height", str(H), "--start", "P2", "--fps", "20"]) == 0
    assert "13 frames" in capsys.readouterr().out  # 12 cycles and the end
    meta, frames = read_video(out)
    assert frames.shape == (13, H, W, 3) and meta["fps"] == pytest.approx(20.0)


# ----------------------------------------------------------------------------------------------
# Errors (no GL needed): one line, exit status 2, an existing output left alone
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--width", "161"], "even"),
        (["--height", "abc"], "--height"),
        (["--fps", "0"], "fps"),
        (["--fps", "fast"], "--fps"),
        (["--every", "0"], "--every"),
        (["--camera", "side"], "camera"),
        (["--env", "M"], "--env must be L or R"),
        (["--start", "north"], "P1..P12"),
    ],
)
def test_render_bad_flags(tmp_path, capsys, flags, words):
    genotype = tmp_path / "g.json"
    genotype.write_text(json.dumps({"genes": [0.5] * 84}))
    out = tmp_path / "old.mp4"
    out.write_bytes(b"precious")
    argv = ["render", str(genotype), "--env", "L", "--out", str(out), "--cycles", "3"]
    assert main([*argv, *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json", "old.mp4"]


def test_render_bad_genotype(tmp_path, capsys):
    genotype = tmp_path / "g.json"
    genotype.write_text('{"genes": [0.5, "x"]}')
    assert main(["render", str(genotype), "--env", "L", "--out", str(tmp_path / "v.mp4")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "g.json" in err
    assert not (tmp_path / "v.mp4").exists()


def test_no_gl_is_a_clear_one_line_error(monkeypatch, log, tmp_path, capsys):
    def no_context(*args, **kwargs):
        raise RuntimeError("Cannot initialize a display\nsecond line")

    monkeypatch.setattr(rd.mujoco, "Renderer", no_context)
    monkeypatch.setattr(rd, "probe_backend", lambda b, timeout=60.0: f"{b} is missing")
    out = tmp_path / "v.mp4"
    out.write_bytes(b"precious")
    with pytest.raises(rd.RenderingUnavailable) as info:
        rd.render_video(log, out, rd.VideoOptions(width=W, height=H))
    msg = str(info.value)
    assert "\n" not in msg and "Cannot initialize a display" in msg
    assert "osmesa is missing" in msg and "MUJOCO_GL" in msg
    assert out.read_bytes() == b"precious"
    genotype = tmp_path / "g.json"
    genotype.write_text(json.dumps({"genes": [0.5] * 84}))
    # --force: replacing is allowed, yet the old file survives a failed render
    argv = ["render", str(genotype), "--env", "L", "--out", str(out), "--cycles", "3", "--force"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no OpenGL context" in err
    assert out.read_bytes() == b"precious"

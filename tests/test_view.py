"""`swarmjoco view`: playback timing, pause and step, the readings shown, the default camera's
framing of the arena at any aspect ratio, and the viewer itself under Xvfb (a screenshot of the
X display shows the arena and the text; Ctrl-C and SIGTERM close it with exit status 130)."""

from __future__ import annotations

import os
import select
import shutil
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np
import pytest

from swarmjoco import task as tk
from swarmjoco import viewer as vw
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

GENOTYPE = Path(__file__).parent / "data" / "long_seed1_gen89.json"


def test_playback_runs_at_speed_times_real_time():
    p = vw.Player(n_cycles=100, speed=1.0)
    assert not p.advance(10.0)  # the first call starts the clock
    p.advance(10.25)  # 0.25 s at 1x: two cycles of 0.1 s, 0.05 s carried over
    assert p.k == 2
    p.advance(10.3125)  # 0.05 + 0.0625 s: the third, 0.0125 s carried over
    assert p.k == 3
    p.speed = 4.0
    p.advance(10.5625)  # 0.25 s at 4x: 1.0 s of simulated time, ten cycles
    assert p.k == 13
    p.advance(100.0)  # never past the last cycle
    assert p.k == 99 and p.at_end


def test_pause_step_back_and_speed_keys():
    p = vw.Player(n_cycles=10)
    p.advance(0.0)
    p.key(vw.KEY_SPACE)
    assert p.paused
    p.advance(5.0)
    assert p.k == 0  # paused: no time passes for the trial
    p.key(vw.KEY_RIGHT)
    p.key(vw.KEY_RIGHT)
    assert p.k == 2 and p.paused
    p.key(vw.KEY_LEFT)
    assert p.k == 1
    for _ in range(5):
        p.key(vw.KEY_LEFT)
    assert p.k == 0  # not before the first cycle
    p.key(vw.KEY_SPACE)
    p.advance(5.25)  # resumed: only the 0.25 s since the last call count, not the pause
    assert p.k == 2
    p.key(vw.KEY_PLUS)
    assert p.speed == 2.0
    p.key(vw.KEY_MINUS)
    p.key(vw.KEY_MINUS)
    assert p.speed == 0.5


def test_overlay_shows_eta_light_and_centroid_of_the_row():
    genes = np.random.default_rng(1).uniform(size=84)
    log = trace_trial(genes, Trial(0, "L", 2, 0), tk.preset(cycles=15))
    k = 9
    r = vw.readings(log, k)
    centroid = log.pose[k, :, :2].mean(axis=0)
    assert r["centroid"] == pytest.approx(centroid.tolist(), abs=0)
    lx, ly = -0.65, -0.60  # Env. L's light (docs/model.md, Arena)
    assert r["distance"] == pytest.approx(np.hypot(centroid[0] - lx, centroid[1] - ly), rel=1e-12)
    assert r["cycle"] == 10 and r["time"] == pytest.approx(0.9)
    assert [x["eta_emitted"] for x in r["robots"]] == log.eta_emitted[k].tolist()
    assert r["robots"][0]["light"] is None  # R_IR carries no light sensor
    assert r["robots"][2]["light"] == log.light_of(2)[k].tolist()
    left, right = vw.overlay_texts(log, k, vw.Player(log.n_cycles))[0]
    assert left.count("\n") == right.count("\n")  # one value per name
    assert f"{log.eta_emitted[k, 1]:.2f}" in right and "robot2 R_AL" in left
    assert f"({centroid[0]:+.3f}, {centroid[1]:+.3f}) m" in right


def test_the_playback_ends_on_the_trials_end():
    # a trial whose last cycle collides: C is 3 before that cycle and 5 after it; the viewer's
    # last row is the state after the last cycle, with the trial's count and result
    genes = np.random.default_rng(9).uniform(size=84)
    log = trace_trial(genes, Trial(0, "L", 1), tk.preset(cycles=300))
    final = log.result["parts"]["collisions"]
    assert log.result["end"] == "collisions" and log.collisions[-1] < final
    player = vw.Player(n_cycles=log.n_snapshots)
    player.advance(0.0)
    player.advance(1e6)
    assert player.at_end and player.k == log.n_cycles  # past the last row: the end
    r = vw.readings(log, player.k)
    assert r["end"] and r["collisions"] == final
    assert r["time"] == pytest.approx(log.result["cycles"] * 0.1)
    centroid = log.end_pose[:, :2].mean(axis=0)
    assert r["centroid"] == centroid.tolist()
    assert r["distance"] == pytest.approx(log.result["final_distance"], rel=1e-12)
    left, right = vw.overlay_texts(log, player.k, player)[0]
    assert left.count("\n") == right.count("\n")
    rows = dict(zip(left.split("\n"), right.split("\n"), strict=True))
    assert rows["collisions C"] == str(final) and rows["cycle"].startswith("end")
    assert rows["result"].startswith("collisions, fitness")
    assert vw.readings(log, log.n_cycles - 1)["collisions"] == log.collisions[-1]


# ----------------------------------------------------------------------------------------------
# The default camera
def _scene(env: str):
    from swarmjoco.scene import make_scene

    m = make_scene(env, render=True).model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def _ndc(m, d, lookat, distance, aspect: float, points: np.ndarray) -> np.ndarray:
    """(n, 2) normalised viewport coordinates (x right, y up; [-1, 1] is in view) of world
    points, as MuJoCo's own free camera (mjv_updateScene) sees them."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = vw.AZIMUTH, vw.ELEVATION
    cam.lookat[:], cam.distance = lookat, distance
    scn = mujoco.MjvScene(m, 2000)
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    gl = mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1])
    forward, up = np.array(gl.forward, float), np.array(gl.up, float)
    rel = points - np.array(gl.pos, float)
    z = rel @ forward
    assert (z > gl.frustum_near).all(), "a point behind the camera"
    half = (gl.frustum_top - gl.frustum_bottom) / 2.0
    mid = (gl.frustum_top + gl.frustum_bottom) / 2.0
    assert gl.frustum_width == 0  # the width follows the viewport's aspect ratio
    x = (rel @ np.cross(forward, up)) * gl.frustum_near / z - gl.frustum_center
    y = (rel @ up) * gl.frustum_near / z - mid
    return np.stack([x / (half * aspect), y / half], axis=-1)


ASPECTS = [0.5, 1.25, 853 / 683, 16 / 9, 3.0]


@pytest.mark.parametrize("env", ["L", "R"])
def test_the_default_camera_frames_the_whole_arena_at_any_aspect_ratio(env):
    m, d = _scene(env)
    points = vw.arena_points(m, d)  # the walls' and the block's corners, the bulb
    bulb = d.geom_xpos[m.geom("bulb").id]
    assert points[:, 0].min() == pytest.approx(-0.93) and points[:, 0].max() == pytest.approx(0.93)
    assert points[:, 1].min() == pytest.approx(-0.83) and points[:, 1].max() == pytest.approx(0.28)
    assert points[:, 2].max() == pytest.approx(bulb[2] + 0.03)  # the bulb, over the walls
    fovy = float(m.vis.global_.fovy)
    for aspect in ASPECTS:
        lookat, distance = vw.frame_arena(points, aspect, fovy)
        ndc = _ndc(m, d, lookat, distance, aspect, np.vstack([points, bulb]))
        edge = 1.0 - vw.FRAME_MARGIN
        # (MuJoCo's GL camera is in float32: 1e-5)
        assert np.abs(ndc).max() <= edge + 1e-5, (aspect, np.abs(ndc).max(axis=0))
        # as close as it fits: the arena reaches the margin across or up and down
        assert np.abs(ndc).max(axis=0).max() >= edge - 1e-5, (aspect, np.abs(ndc).max(axis=0))
        assert lookat[2] == pytest.approx(0.0)  # on the floor, for the mouse to turn about
    # the camera of before (fixed, shifted left of the text) cut the east wall off at the
    # window Xvfb gives (853 x 683): the defect this framing fixes
    before = _ndc(m, d, [-0.5, -0.25, 0.0], 2.6, 853 / 683, points)
    assert before[:, 0].max() > 1.0


@pytest.mark.parametrize("aspect", ASPECTS)
def test_the_arena_is_framed_below_or_beside_the_readings(aspect):
    m, d = _scene("R")
    points = vw.arena_points(m, d)
    h = 700
    size = (round(h * aspect), h)
    box, keys = (430, 250), 40  # px: the readings at the top left, the keys along the bottom
    lookat, distance = vw.frame_clear_of_text(points, size, m.vis.global_.fovy, box, keys)
    ndc = _ndc(m, d, lookat, distance, size[0] / size[1], points)
    col = (ndc[:, 0] + 1.0) / 2.0 * size[0]  # pixels from the left
    row = (1.0 - ndc[:, 1]) / 2.0 * size[1]  # pixels from the top
    assert (np.abs(ndc) <= 1.0).all()
    assert (row <= size[1] - keys).all(), "the keys cover the arena"
    if box[0] <= vw.MAX_TEXT_SHARE * size[0] or box[1] <= vw.MAX_TEXT_SHARE * size[1]:
        assert (row >= box[1]).all() or (col >= box[0]).all(), "the readings cover the arena"


def test_bad_framing_requests_are_refused():
    points = np.zeros((8, 3))
    with pytest.raises(ValueError, match="aspect"):
        vw.frame_arena(points, 0.0, 45.0)
    with pytest.raises(ValueError, match="no room"):
        vw.frame_arena(points, 1.0, 45.0, top=0.6, bottom=0.4)


# ----------------------------------------------------------------------------------------------
# The viewer under Xvfb
def _xwd_rgb(data: bytes) -> np.ndarray:
    """An xwd screenshot (24/32-bit TrueColor, ZPixmap) as (height, width, 3) uint8."""
    h = struct.unpack(">25I", data[:100])
    header_size, depth, width, height = h[0], h[3], h[4], h[5]
    byte_order, bpp, bpl, ncolors = h[7], h[11], h[12], h[19]
    assert depth == 24 and bpp in (24, 32)
    off = header_size + 12 * ncolors
    px = np.frombuffer(data[off : off + bpl * height], dtype=np.uint8).reshape(height, bpl)
    px = px[:, : width * bpp // 8].reshape(height, width, bpp // 8)
    return px[..., [2, 1, 0]] if byte_order == 0 else px[..., [1, 2, 3]]


def _walls_and_text(shot: np.ndarray) -> tuple[int, int]:
    """Pixels of the walls (swarmjoco/models/arena.xml: rgba 0.42 0.30 0.22, lit: brown, red >
    green > blue) and white pixels of the text box at the top left."""
    r, gr, b = (shot[..., i].astype(int) for i in range(3))
    walls = (r > 50) & (r - gr > 15) & (gr - b > 10) & (r < 220)
    box = shot[:240, :420]
    return int(walls.sum()), int((box.min(axis=-1) > 200).sum())


@pytest.mark.skipif(
    not (shutil.which("Xvfb") and shutil.which("xwd")),
    reason="needs Xvfb and xwd (apt-get install xvfb x11-apps)",
)
@pytest.mark.slow
def test_the_viewer_shows_the_arena_and_the_readings_under_xvfb(tmp_path):
    display = f":{90 + os.getpid() % 100}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x800x24"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    env = {**os.environ, "DISPLAY": display}
    try:
        time.sleep(1.0)
        argv = [sys.executable, "-m", "swarmjoco", "view", str(GENOTYPE), "--env", "L",
                "--cycles", "200", "--speed", "2", "--close-at-end"]  # fmt: skip
        view = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        shot, walls, text = None, 0, 0
        for _ in range(120):  # the window comes up once the trial is simulated, then loads
            time.sleep(0.5)
            grab = subprocess.run(["xwd", "-root", "-silent", "-display", display],
                                  capture_output=True, check=True)  # fmt: skip
            shot = _xwd_rgb(grab.stdout)
            walls, text = _walls_and_text(shot)
            if walls > 5000 and text > 500 or view.poll() is not None:
                break
        out, err = view.communicate(timeout=60)
        assert view.returncode == 0, err.decode()[-2000:]
    finally:
        xvfb.terminate()
        xvfb.wait()
    assert shot is not None
    import matplotlib.pyplot as plt

    plt.imsave(tmp_path / "view.png", shot)  # the screenshot, for a look by hand
    assert walls > 5000, "no arena walls in the frame"
    assert text > 500, "no readings written over the view"
    assert b"playing at 2x real time" in out


def test_no_display_is_one_line_before_any_simulation(monkeypatch, capsys):
    from swarmjoco.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(GENOTYPE), "--env", "L", "--cycles", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no display" in err and "Xvfb" in err
    assert main(["view", str(GENOTYPE), "--env", "L", "--speed", "0"]) == 2
    assert "--speed must be in (0, 1000]" in capsys.readouterr().err


@contextmanager
def _xvfb(screen: str) -> Iterator[str]:
    """An Xvfb server on a display number it picks free itself (-displayfd); its DISPLAY."""
    read, write = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", screen],
                            pass_fds=(write,), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(write)
    try:
        number = b""
        while not number.endswith(b"\n") and select.select([read], [], [], 30)[0]:
            chunk = os.read(read, 16)  # written once it accepts connections
            if not chunk:
                break
            number += chunk
        assert number.strip().isdigit(), f"Xvfb did not start ({number!r})"
        yield f":{int(number)}"
    finally:
        os.close(read)
        xvfb.terminate()
        xvfb.wait()


def _wait_for_output(proc: subprocess.Popen, text: bytes, timeout: float) -> bytes:
    """Read `proc`'s stdout until `text` appears (or it ends, or `timeout` s pass)."""
    out, deadline = b"", time.monotonic() + timeout
    while text not in out and time.monotonic() < deadline and proc.poll() is None:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            out += os.read(proc.stdout.fileno(), 4096)
    return out


@pytest.mark.skipif(not shutil.which("Xvfb"), reason="needs Xvfb (apt-get install xvfb)")
@pytest.mark.slow
def test_ctrl_c_and_sigterm_close_the_viewer_with_status_130_under_xvfb():
    """Before, Ctrl-C printed "interrupted", then "X Error ... GLXBadDrawable", and hung in
    glfw.terminate (4 times in 7) or crashed (rc 139). Now the window closes as by its close
    button, and the exit status is 130 within seconds, each time."""
    argv = [sys.executable, "-m", "swarmjoco", "view", str(GENOTYPE), "--env", "R",
            "--cycles", "300"]  # fmt: skip
    results = []
    with _xvfb("1280x1024x24") as display:
        env = {**os.environ, "DISPLAY": display, "PYTHONUNBUFFERED": "1"}
        for sig in (signal.SIGINT, signal.SIGINT, signal.SIGTERM):
            view = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            try:
                out = _wait_for_output(view, b"playing at", timeout=120)
                assert b"playing at" in out, view.stderr.read().decode()[-2000:]
                _wait_for_window(display, view)
                view.send_signal(sig)
                t0 = time.monotonic()
                _, err = view.communicate(timeout=30)
                results.append((sig, view.returncode, time.monotonic() - t0, err.decode()))
            finally:
                if view.poll() is None:  # hung: the defect
                    view.kill()
                    view.wait()
    for sig, rc, took, err in results:
        assert rc == 130, (sig, rc, err[-2000:])
        assert "X Error" not in err and "Traceback" not in err, err[-2000:]
        assert "swarmjoco view: interrupted" in err
        assert took < 10.0, took


def _wait_for_window(display: str, view: subprocess.Popen) -> None:
    """Until the viewer draws the arena (where xwd can take screenshots), else a few seconds."""
    if not shutil.which("xwd"):
        time.sleep(5.0)  # the window comes up and loads
        return
    for _ in range(60):
        grab = subprocess.run(["xwd", "-root", "-silent", "-display", display],
                              capture_output=True, check=True)  # fmt: skip
        if _walls_and_text(_xwd_rgb(grab.stdout))[0] > 5000 or view.poll() is not None:
            return
        time.sleep(0.5)

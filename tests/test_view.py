"""`swarmjoco view`: playback timing, pause and step, the readings shown, and the viewer itself
under Xvfb (a screenshot of the X display shows the arena and the text)."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import task as tk
from swarmjoco import viewer as vw
from swarmjoco.engine import Trial
from swarmjoco.trace import trace_trial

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

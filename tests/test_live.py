"""Live streaming to Foxglove: a real WebSocket client on loopback receives and decodes the
channels of a recording, and the server binds to loopback unless told otherwise; the
subprotocols it accepts (as the README says), the arena a client joining mid-trial gets at once,
and `swarmjoco live`'s exit status on SIGINT and SIGTERM."""

from __future__ import annotations

import asyncio
import base64
import json
import math
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import geometry as g
from swarmjoco import live
from swarmjoco import recording as rc
from swarmjoco import task as tk
from swarmjoco.cli import build_parser
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

CYCLES = 12
TOPICS = {"/state", "/trial", "/tf", "/scene/arena", "/scene/robots"}
ROOT = Path(__file__).parent.parent
GENOTYPE = ROOT / "tests" / "data" / "long_seed1_gen89.json"


@pytest.fixture(scope="module")
def trace():
    genes = np.random.default_rng(3).uniform(size=84)
    return trace_trial(genes, Trial(0, "R", 5, 2), tk.preset(cycles=CYCLES, noise=False))


async def _subscribe_all(ws) -> dict[int, dict]:
    """Wait for the server's channels and subscribe to every one; {subscription id: channel}."""
    channels: dict[int, dict] = {}
    while not channels:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
        if msg["op"] == "advertise":
            channels = {c["id"]: c for c in msg["channels"]}
    subs = dict(enumerate(channels.values()))
    ops = [{"id": i, "channelId": c["id"]} for i, c in subs.items()]
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": ops}))
    return subs


async def _watch(url: str, start_playing) -> tuple[dict, list[tuple[str, int, dict]]]:
    """Connect as Foxglove does, subscribe to every channel, then let the trial play; returns
    the advertised channels and every message received, decoded with its advertised schema."""
    async with websockets.connect(url, subprotocols=[live.SUBPROTOCOL]) as ws:
        subs = await _subscribe_all(ws)
        channels = {c["id"]: c for c in subs.values()}
        await asyncio.sleep(0.3)  # the subscription reaches the server before the first message
        player = start_playing()
        received = []
        try:
            while True:
                data = await asyncio.wait_for(ws.recv(), 3)
                if isinstance(data, str):
                    continue
                assert data[0] == 1  # opcode: message data
                sub, log_time = struct.unpack("<IQ", data[1:13])
                c = subs[sub]
                if c["encoding"] == "json":
                    obj = json.loads(data[13:])
                else:
                    assert c["encoding"] == "protobuf" and c["schemaEncoding"] == "protobuf"
                    cls = rc._proto_class(c["schemaName"], base64.b64decode(c["schema"]))
                    obj = rc.proto_dict(cls.FromString(data[13:]))
                received.append((c["topic"], log_time, obj))
        except TimeoutError:
            pass
        player.join()
    return channels, received


def test_a_websocket_client_receives_and_decodes_every_channel(trace):
    with live.LiveServer(port=0, n_robots=trace.n_robots) as server:
        assert server.url.startswith("ws://127.0.0.1:")

        def start():
            t = threading.Thread(target=server.play, args=(trace, 50.0))
            t.start()
            return t

        channels, got = asyncio.run(_watch(server.url, start))
    advertised = {c["topic"]: c["schemaName"] for c in channels.values()}
    assert advertised == {
        "/state": "swarmjoco.State",
        "/trial": "swarmjoco.Trial",
        "/tf": "foxglove.FrameTransform",
        "/scene/arena": "foxglove.SceneUpdate",
        "/scene/robots": "foxglove.SceneUpdate",
    }  # the channels of an MCAP recording
    counts = {t: sum(1 for topic, _, _ in got if topic == t) for t in TOPICS}
    n = trace.n_snapshots  # the cycles and the end
    assert n == trace.n_cycles + 1
    assert counts == {"/state": n, "/tf": 3 * n, "/scene/robots": n, "/scene/arena": 1, "/trial": 1}
    states = [o for t, _, o in got if t == "/state"]
    assert [s["cycle"] for s in states] == list(range(1, n + 1))
    assert [s.get("end", False) for s in states] == [False] * (n - 1) + [True]
    for k, s in enumerate(states):  # the trial's own poses and eta, as recorded
        snap = trace.snapshot(k)
        assert [r["x"] for r in s["robots"]] == snap.pose[:, 0].tolist()
        assert [r["eta_heard"] for r in s["robots"]] == snap.eta.tolist()
        assert s["collisions"] == snap.collisions
    assert states[-1]["collisions"] == trace.result["parts"]["collisions"]  # the trial's end
    tfs = [(t_ns, o) for t, t_ns, o in got if t == "/tf"]
    for j, (t_ns, tf) in enumerate(tfs):
        k, i = divmod(j, 3)
        assert tf["child_frame_id"] == f"robot{i}" and tf["parent_frame_id"] == "world"
        assert tf["timestamp"]["sec"] * 10**9 + tf["timestamp"]["nsec"] == t_ns  # stamp = log
        q = tf["rotation"]
        yaw = 2 * math.atan2(q["z"], q["w"])
        assert abs(math.remainder(yaw - trace.snapshot(k).pose[i, 2], 2 * math.pi)) < 1e-12
    arena = next(o for t, _, o in got if t == "/scene/arena")
    light = next(e for e in arena["entities"] if e["id"] == "light")
    pos = light["spheres"][0]["pose"]["position"]
    assert (pos["x"], pos["y"]) == g.LIGHT_POSITIONS["R"]
    trial = next(o for t, _, o in got if t == "/trial")
    assert trial["env"] == "R" and trial["seed"] == 5 and trial["start"] == "P3"
    # paced: 12 cycles at 50x real time take about 12 * 0.1 / 50 = 0.024 s, in order
    times = [t_ns for t, t_ns, _ in got if t == "/state"]
    assert times == sorted(times)


def test_the_server_binds_loopback_unless_told_and_warns_for_any_other_address():
    assert live.LOOPBACK == "127.0.0.1"
    args = build_parser().parse_args(["live", "g.json", "--env", "L"])
    assert args.host == "127.0.0.1" and args.port == "8765"
    args = build_parser().parse_args(["evolve", "--live"])
    assert args.live_host == "127.0.0.1"
    for host in ("127.0.0.1", "127.0.0.2", "::1", "localhost", "[::1]"):
        assert live.is_loopback(host) and live.exposure_warning(host, 1) is None
    for host in ("0.0.0.0", "192.168.1.5", "::", "example.org"):
        warning = live.exposure_warning(host, 8765)
        assert warning and "anyone who can reach" in warning and f"{host}:8765" in warning


def test_a_busy_port_is_one_line(capsys):
    from swarmjoco.cli import main

    with live.LiveServer(port=0) as server:
        port = server.port
        argv = ["live", "tests/data/long_seed1_gen89.json", "--env", "L", "--cycles", "2"]
        assert main([*argv, "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err
    assert f"cannot serve on 127.0.0.1:{port}" in err and "in use" in err
    assert main([*argv, "--port", "70000"]) == 2
    assert "--port must be <= 65535" in capsys.readouterr().err


def test_evolve_live_streams_and_finishes(tmp_path, capsys):
    from swarmjoco.cli import main

    argv = ["evolve", "--out", str(tmp_path / "ev"), "--population", "2", "--generations", "2",
            "--cycles", "10", "--workers", "1", "--validation-interval", "0", "--quiet",
            "--live", "--live-port", "0"]  # fmt: skip
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "streaming each generation's best to Foxglove at ws://127.0.0.1:" in err
    assert "warning" not in err  # loopback: nothing to warn about


async def _handshake(url: str, offered: list[str]) -> str:
    """The subprotocol the server chose for a client offering `offered`, or how it refused."""
    try:
        async with websockets.connect(url, subprotocols=offered) as ws:
            return f"accepted {ws.subprotocol}"
    except websockets.exceptions.InvalidStatus as exc:
        return f"refused {exc.response.status_code}"


def test_the_subprotocols_accepted_are_the_ones_the_readme_names():
    # The foxglove-sdk's server accepts only foxglove.sdk.v1 and has no option for the older
    # foxglove.websocket.v1 (the same protocol under its former name), which older Foxglove
    # builds and Lichtblick before its fix offer alone: the README says which clients connect.
    # Should a later SDK accept both, this fails: then say so in the README and here.
    with live.LiveServer(port=0) as server:
        got = {
            offered: asyncio.run(_handshake(server.url, list(offered)))
            for offered in [
                ("foxglove.sdk.v1",),
                ("foxglove.websocket.v1", "foxglove.sdk.v1"),  # what a fixed Lichtblick offers
                ("foxglove.websocket.v1",),
            ]
        }
    assert got == {
        ("foxglove.sdk.v1",): "accepted foxglove.sdk.v1",
        ("foxglove.websocket.v1", "foxglove.sdk.v1"): "accepted foxglove.sdk.v1",
        ("foxglove.websocket.v1",): "refused 400",
    }
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("`swarmjoco live ") :]
    section = section[: section.index("\n|")]
    assert "foxglove.sdk.v1" in section and "foxglove.websocket.v1" in section
    assert "Lichtblick" in section


def test_a_client_that_connects_mid_trial_gets_the_arena_within_a_second():
    genes = np.random.default_rng(3).uniform(size=84)
    log = trace_trial(genes, Trial(0, "L", 2, 0), tk.preset(cycles=200, noise=False))
    assert log.n_cycles > 60, "the trial must outlast the connection"
    stop = threading.Event()

    async def join_late(url: str) -> dict[str, float]:
        async with websockets.connect(url, subprotocols=[live.SUBPROTOCOL]) as ws:
            subs = await _subscribe_all(ws)
            t0, first = time.monotonic(), {}
            while time.monotonic() - t0 < 1.0:
                try:
                    data = await asyncio.wait_for(ws.recv(), 1.0)
                except TimeoutError:
                    break
                if isinstance(data, bytes):
                    topic = subs[struct.unpack("<I", data[1:5])[0]]["topic"]
                    first.setdefault(topic, time.monotonic() - t0)
            return first

    with live.LiveServer(port=0, n_robots=log.n_robots) as server:
        player = threading.Thread(target=server.play, args=(log, 1.0, stop))
        player.start()
        try:
            time.sleep(2.0)  # cycle 20 of a trial played in real time: the arena went out at 0
            first = asyncio.run(join_late(server.url))
        finally:
            stop.set()
            player.join()
    # the static scene at once, not at cycle 100 (10 s later) or the next loop
    assert "/scene/arena" in first and first["/scene/arena"] < 1.0, first
    assert "/trial" in first, first
    assert "/state" in first  # and the trial goes on


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_live_stops_with_status_130_on_sigint_and_sigterm(sig):
    argv = [sys.executable, "-m", "swarmjoco", "live", str(GENOTYPE), "--env", "L",
            "--cycles", "30", "--port", "0", "--speed", "5"]  # fmt: skip
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        line = proc.stdout.readline().decode()  # "serving ws://127.0.0.1:PORT: ..."
        assert line.startswith("serving ws://127.0.0.1:"), line + proc.stderr.read().decode()
        time.sleep(0.5)  # playing
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err.decode()[-2000:]
    assert "swarmjoco live: stopped" in err.decode()

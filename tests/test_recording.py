"""MCAP recordings: read-back equals the simulation, messages are self-consistent, replay plots."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from swarmjoco import figures
from swarmjoco import geometry as g
from swarmjoco import recording as rc
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco.cli import main
from swarmjoco.engine import Engine
from swarmjoco.scene import cached_scene
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial

CYCLES = 50
ENV, SEED = "L", 1


def moving_genes() -> np.ndarray:
    """A fixed genotype whose robots move, turn, touch and vary their eta within 50 cycles."""
    return np.random.default_rng(9).uniform(size=84)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "trial.mcap"
    config = tk.preset(cycles=CYCLES, noise=False)
    log = trace_trial(moving_genes(), Trial(0, ENV, SEED), config)
    rc.write_mcap(log, path)
    return log, path, rc.read_mcap(path)


def observe_engine(genes, env, seed, config, start=None):
    """An independent observer run of the engine: info arrays per cycle, and the results."""
    rows = []

    def observer(cycle, info):
        rows.append((cycle, {k: np.array(v[0]) for k, v in info.items() if k != "trials"}))

    results = Engine().run(genes[None], [Trial(0, env, seed, start)], config, observer=observer)
    return rows, results


def test_values_read_back_equal_simulated(recorded):
    log, _, rec = recorded
    rows, results = observe_engine(moving_genes(), ENV, SEED, log.config)
    assert len(rec.states) == len(rows) == log.n_cycles
    assert np.ptp(rec.pose[:, :, :2], axis=0).max() > 0.01, "robots should move"
    assert np.ptp(rec.array("eta_heard"), axis=0).min() > 0.01, "eta should vary"
    for state, (cycle, info) in zip(rec.states, rows, strict=True):
        assert state["cycle"] == cycle
        assert state["time"] == pytest.approx((cycle - 1) * g.CONTROL_DT, abs=1e-12)
        for i, robot in enumerate(state["robots"]):
            assert robot["name"] == g.ROBOT_NAMES[i]
            assert robot["kind"] == g.ROBOT_KINDS[i]
            assert [robot["x"], robot["y"], robot["heading"]] == info["pose"][i].tolist()
            assert robot["eta_heard"] == info["eta_heard"][i]
            for key in ("sound", "sound_self", "sound_nonself", "inputs", "neurons", "wheels"):
                assert robot[key] == info[key][i].tolist(), key
            if robot["kind"] == "IR":
                assert robot["ir"] == info["ir"][g.IR_ROBOTS.index(i)].tolist()
                assert robot["light"] is None
            else:
                assert robot["light"] == info["light"].tolist()
                assert robot["ir"] is None
    # the eta a message heard is the eta emitted the cycle before (silence before the first)
    assert rec.array("eta_heard")[0].tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(
        rec.array("eta_heard")[1:], np.stack([r[1]["eta"] for r in rows])[:-1]
    )
    expected = results.record(0)
    trial = rec.trial
    for key in ("fitness", "parts", "end", "cycles", "final_distance"):
        assert trial[key] == expected[key], key
    assert trial["env"] == ENV and trial["seed"] == SEED and trial["start"] == "random"
    assert trial["light"] == list(g.LIGHT_POSITIONS[ENV])
    assert trial["genes"] == moving_genes().tolist()
    assert trial["success"] is False
    assert trial["config"]["noise"] is False and trial["config"]["cycles"] == CYCLES


def test_messages_are_self_consistent(recorded):
    """With noise off, readings recomputed from a message's own poses and eta equal its own."""
    _, _, rec = recorded
    sc = cached_scene(ENV)
    data = mujoco.MjData(sc.model)
    light_xy = np.array(rec.trial["light"])
    seen_ir = seen_nonself = 0.0
    for state in rec.states:
        robots = state["robots"]
        pose = np.array([[r["x"], r["y"], r["heading"]] for r in robots])
        eta = np.array([r["eta_heard"] for r in robots])
        s_self, s_non = sn.sound_components(pose, eta)
        sound = sn.sound_readings(s_self, s_non)
        np.testing.assert_allclose([r["sound"] for r in robots], sound, rtol=0, atol=1e-12)
        np.testing.assert_allclose([r["sound_self"] for r in robots], s_self, rtol=0, atol=1e-12)
        np.testing.assert_allclose([r["sound_nonself"] for r in robots], s_non, rtol=0, atol=1e-12)
        al = robots[g.AL_ROBOT]
        np.testing.assert_allclose(
            al["light"], sn.light_readings(pose[g.AL_ROBOT], light_xy), rtol=0, atol=1e-12
        )
        data.qpos[:] = 0.0
        data.qpos[sc.qpos_adr] = pose
        mujoco.mj_forward(sc.model, data)
        ir = sn.ir_reading(sn.ir_distance(data.sensordata[sc.ir_adr]))
        np.testing.assert_allclose([robots[i]["ir"] for i in g.IR_ROBOTS], ir, rtol=0, atol=1e-9)
        seen_ir = max(seen_ir, ir.max())
        seen_nonself = max(seen_nonself, s_non.max())
    assert seen_ir > 0.0 and seen_nonself > 0.0, "the test trial should exercise IR and sound"


def test_noisy_readings_stay_within_ten_percent_of_the_clean_ones():
    log = trace_trial(moving_genes(), Trial(0, "R", 4), tk.preset(cycles=20))
    clean = sn.sound_readings(log.sound_self, log.sound_nonself)
    assert not np.array_equal(log.sound, clean)
    assert np.all(np.abs(log.sound - clean) <= 0.1 * clean + 1e-12)


def test_collisions_are_the_engines_count_before_each_cycle():
    """C of the message of cycle t equals the engine's C after t - 1 cycles."""
    genes = moving_genes()
    log = trace_trial(genes, Trial(0, ENV, SEED), tk.preset(cycles=CYCLES, noise=False))
    assert log.collisions[0] == 0 and log.collisions[-1] > 0, "the test trial should collide"
    ks = sorted({int(k) for k in np.flatnonzero(np.diff(log.collisions))} | {log.n_cycles - 1})
    engine = Engine()
    # a trial of k cycles (same seed) is the first k cycles of the longer one
    for k in ks:
        config = tk.TaskConfig(cycles=k, noise=False)
        res = engine.run(genes[None], [Trial(0, ENV, SEED)], config)
        assert int(res.collisions[0]) == log.collisions[k], k


def test_the_recording_ends_on_the_trials_end(tmp_path):
    """A trial whose last cycle collides: its last row's C (counted before that cycle) is 3, the
    trial's 5; the end /state, logged with /trial, holds the poses and C after the last cycle."""
    genes = moving_genes()
    config = tk.preset(cycles=300)
    log = trace_trial(genes, Trial(0, ENV, SEED), config)
    rows, results = observe_engine(genes, ENV, SEED, config)
    final = int(results.collisions[0])
    assert log.result["end"] == "collisions" and log.collisions[-1] < final, "a collision last"
    # the trace: the engine's state after the last cycle
    assert log.has_end and log.end_collisions == final == log.result["parts"]["collisions"]
    np.testing.assert_array_equal(log.end_pose, rows[-1][1]["pose_after"])
    snap = log.snapshot(log.n_cycles)
    assert snap.end and snap.collisions == final and snap.cycle == log.n_cycles + 1
    assert snap.time == pytest.approx(log.result["cycles"] * g.CONTROL_DT)
    np.testing.assert_array_equal(snap.eta, rows[-1][1]["eta"])  # emitted in the last cycle
    with pytest.raises(IndexError):
        log.snapshot(log.n_cycles + 1)
    # the recording: the last /state is the end, at the log time of /trial
    path = tmp_path / "end.mcap"
    rc.write_mcap(log, path)
    _, msgs = _messages(path)
    states = [(t, o) for topic, t, o in msgs if topic == "/state"]
    (trial_ns, trial), *_ = [(t, o) for topic, t, o in msgs if topic == "/trial"]
    end_ns, end = states[-1]
    assert end["end"] is True and end_ns == trial_ns == log.result["cycles"] * 100_000_000
    assert end["collisions"] == trial["parts"]["collisions"] == final
    assert states[-2][1]["collisions"] == log.collisions[-1] and "end" not in states[-2][1]
    assert [[r["x"], r["y"], r["heading"]] for r in end["robots"]] == log.end_pose.tolist()
    assert all(r["inputs"] is None and r["wheels"] is None for r in end["robots"])
    last_tf = [o for topic, t, o in msgs if topic == "/tf" and t == end_ns]
    assert [tf["translation"]["x"] for tf in last_tf] == log.end_pose[:, 0].tolist()
    # read back: the cycles as before, and the end
    rec = rc.read_mcap(path)
    assert len(rec.states) == log.n_cycles and rec.end == end
    back = rec.trace()
    assert back.end_collisions == final
    np.testing.assert_array_equal(back.end_pose, log.end_pose)
    np.testing.assert_array_equal(back.eta_emitted, log.eta_emitted)  # the last one too


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        msgs = [
            (ch.topic, m.log_time, rc.decode_message(sc, ch, m.data))
            for sc, ch, m in reader.iter_messages()
        ]
    return summary, msgs


def test_channels_schemas_and_log_time(recorded):
    log, path, rec = recorded
    summary, msgs = _messages(path)
    channels = {c.topic: c for c in summary.channels.values()}
    schemas = {c.topic: summary.schemas[c.schema_id] for c in channels.values()}
    expected = {
        "/state": "swarmjoco.State",
        "/trial": "swarmjoco.Trial",
        "/tf": "foxglove.FrameTransform",
        "/scene/arena": "foxglove.SceneUpdate",
        "/scene/robots": "foxglove.SceneUpdate",
    }
    assert {t: s.name for t, s in schemas.items()} == expected
    from foxglove import messages as fm

    for topic, schema in schemas.items():
        if topic in ("/state", "/trial"):
            assert schema.encoding == "jsonschema"
            assert channels[topic].message_encoding == "json"
            assert json.loads(schema.data)["title"] == expected[topic]
        else:  # Foxglove's own schemas, as the SDK has them
            assert schema.encoding == "protobuf" and channels[topic].message_encoding == "protobuf"
            sdk = getattr(fm, expected[topic].removeprefix("foxglove.")).get_schema()
            assert (schema.name, schema.data) == (sdk.name, bytes(sdk.data))
    n = log.n_cycles
    assert rec.topics == {
        "/state": n + 1,  # and the end
        "/tf": 3 * (n + 1),
        "/scene/robots": n + 1,
        "/scene/arena": -(-n // rc.ARENA_PERIOD),  # at 0 s, 10 s, ...
        "/trial": 1,
    }
    for topic, t_ns, obj in msgs:
        if topic == "/state":
            assert t_ns == (obj["cycle"] - 1) * 100_000_000
            assert t_ns == round(obj["time"] * 1e9)
        elif topic == "/trial":
            assert t_ns == obj["cycles"] * 100_000_000
        elif topic in ("/tf", "/scene/robots", "/scene/arena"):
            stamp = obj["timestamp"] if topic == "/tf" else obj["entities"][0]["timestamp"]
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == t_ns


def test_foxglove_messages_follow_the_state(recorded):
    log, path, _ = recorded
    _, msgs = _messages(path)
    tfs = [(t, o) for topic, t, o in msgs if topic == "/tf"]
    for t_ns, tf in tfs:
        k = t_ns // 100_000_000  # the end's at T * 0.1 s: snapshot T
        i = g.ROBOT_NAMES.index(tf["child_frame_id"])
        assert tf["parent_frame_id"] == "world"
        x, y, yaw = log.snapshot(k).pose[i]
        assert (tf["translation"]["x"], tf["translation"]["y"]) == (x, y)
        q = tf["rotation"]
        assert q["x"] == q["y"] == 0.0
        assert abs(math.remainder(2 * math.atan2(q["z"], q["w"]) - yaw, 2 * math.pi)) < 1e-9
    arena = next(o for topic, _, o in msgs if topic == "/scene/arena")
    walls = next(e for e in arena["entities"] if e["id"] == "walls")
    assert len(walls["cubes"]) == 5  # four outer walls and the block between the legs
    light = next(e for e in arena["entities"] if e["id"] == "light")
    pos = light["spheres"][0]["pose"]["position"]
    assert (pos["x"], pos["y"]) == g.LIGHT_POSITIONS[ENV]
    robots = [o for topic, _, o in msgs if topic == "/scene/robots"]
    for k, upd in enumerate(robots):
        for i, ent in enumerate(upd["entities"]):
            assert ent["frame_id"] == g.ROBOT_NAMES[i] and ent["frame_locked"] is True
            assert len(ent["cylinders"]) == 2 and len(ent["arrows"]) == 1
            speaker = ent["cylinders"][1]
            eta = log.snapshot(k).eta[i]
            assert speaker["color"]["r"] == pytest.approx(figures.eta_rgba(eta)[0])
    body_colors = {tuple(e["cylinders"][0]["color"].values()) for e in robots[0]["entities"]}
    assert len(body_colors) == 2, "R_IR and R_AL must look different"


def test_replay_draws_pngs_from_the_log(recorded, tmp_path):
    _, path, _ = recorded
    out = tmp_path / "plots"
    assert main(["replay", str(path), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"trajectory.png", "sound.png", "ir.png", "light.png", "eta.png", "wheels.png"}
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


# ----------------------------------------------------------------------------------------------
# Bad input: one line on stderr, exit status 2, nothing already written destroyed
@pytest.fixture
def genotype_file(tmp_path):
    path = tmp_path / "genotype.json"
    path.write_text(json.dumps({"genes": moving_genes().tolist()}))
    return path


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "error" in err and "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "content, flags, words",
    [
        (None, [], "no such file"),
        ("{not json", [], "not valid JSON"),
        ('{"genes": [0.5, 0.5]}', [], "84 genes"),
        ("ok", ["--env", "X"], "--env must be L or R"),
        ("ok", ["--cycles", "ten"], "--cycles"),
        ("ok", ["--cycles", "0"], "--cycles"),
        ("ok", ["--noise", "maybe"], "--noise"),
        ("ok", ["--start", "P13"], "P1..P12"),
        ("ok", ["--seed", "-1"], "--seed"),
        ("ok", ["--mode", "race"], "--mode"),
    ],
)
def test_record_bad_input(tmp_path, capsys, content, flags, words):
    genotype = tmp_path / "g.json"
    if content is not None:
        genotype.write_text(json.dumps({"genes": [0.5] * 84}) if content == "ok" else content)
    out = tmp_path / "old.mcap"
    out.write_bytes(b"precious")
    argv = ["record", str(genotype), "--env", "L", "--out", str(out), "--cycles", "5", *flags]
    assert main(argv) == 2
    assert words in _one_line_error(capsys)
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["old.mcap"] + (["g.json"] if content is not None else [])
    )


@pytest.mark.parametrize(
    "data",
    [b"", b"\x89MCAP0\r\n" + b"\x00" * 40, b"this is not an mcap file at all" * 10, "truncated"],
)
def test_replay_bad_input(tmp_path, capsys, data, recorded):
    bad = tmp_path / "bad.mcap"
    if data == "truncated":
        data = recorded[1].read_bytes()[:200]
    bad.write_bytes(data)
    out = tmp_path / "plots"
    out.mkdir()
    (out / "trajectory.png").write_bytes(b"old plot")
    assert main(["replay", str(bad), "--out", str(out)]) == 2
    assert "bad.mcap" in _one_line_error(capsys)
    assert [p.name for p in out.iterdir()] == ["trajectory.png"]
    assert (out / "trajectory.png").read_bytes() == b"old plot"


def test_replay_missing_file_and_foreign_mcap(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in _one_line_error(capsys)
    foreign = tmp_path / "foreign.mcap"
    from mcap.writer import Writer

    with open(foreign, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        ch = w.register_channel("/other", "json", sid)
        w.add_message(ch, log_time=0, data=b"{}", publish_time=0)
        w.finish()
    assert main(["replay", str(foreign), "--out", str(tmp_path / "o")]) == 2
    assert "/state" in _one_line_error(capsys)
    assert not (tmp_path / "o").exists()


def test_record_cli_writes_a_readable_file(genotype_file, tmp_path, capsys):
    out = tmp_path / "sub" / "t.mcap"
    argv = ["record", str(genotype_file), "--env", "R", "--out", str(out)]
    assert main([*argv, "--cycles", "8", "--noise", "off", "--start", "P3", "--seed", "5"]) == 0
    assert "wrote" in capsys.readouterr().out
    rec = rc.read_mcap(out)
    assert len(rec.states) == 8
    assert rec.trial["start"] == "P3" and rec.trial["env"] == "R" and rec.trial["seed"] == 5
    assert [p.name for p in out.parent.iterdir()] == ["t.mcap"]  # no temporary file left


def test_a_heuristic_trial_declares_its_own_state_and_parameter_sizes(tmp_path):
    # the heuristic keeps 4 numbers per robot (side, burst, cycles run, memory of S1 + S2) and
    # has 9 parameters: the schemas say so, where a CTRNN's say 14 neurons and 84 genes
    from swarmjoco.controllers.heuristic import HEURISTIC_DEFAULTS

    config = tk.preset(cycles=20, noise=False, controller="heuristic")
    log = trace_trial(HEURISTIC_DEFAULTS, Trial(0, ENV, SEED), config)
    path = rc.write_mcap(log, tmp_path / "heuristic.mcap")
    summary, msgs = _messages(path)
    schemas = {c.topic: json.loads(summary.schemas[c.schema_id].data)
               for c in summary.channels.values() if c.topic in ("/state", "/trial")}  # fmt: skip
    robot = schemas["/state"]["properties"]["robots"]["items"]["properties"]
    assert robot["neurons"]["minItems"] == robot["neurons"]["maxItems"] == 4
    genes = schemas["/trial"]["properties"]["genes"]
    assert genes["minItems"] == genes["maxItems"] == 9
    states = [obj for topic, _, obj in msgs if topic == "/state" and not obj.get("end")]
    assert all(len(r["neurons"]) == 4 for s in states for r in s["robots"])
    (trial,) = [obj for topic, _, obj in msgs if topic == "/trial"]
    assert trial["genes"] == pytest.approx(list(HEURISTIC_DEFAULTS))

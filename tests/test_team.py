"""Teams of N robots, their hardware and role changes (docs/model.md, Teams and hardware).

Expected values are derived by hand from placed robots, not from the code's own output.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from swarmjoco import cli
from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco import team as tm
from swarmjoco.scene import make_scene
from swarmjoco.trials import Trial

R = g.ROBOT_RADIUS
GENOTYPE = Path(__file__).parent / "data" / "long_seed1_gen89.json"
GENES = np.array(json.loads(GENOTYPE.read_text())["genes"])


def test_paper_task_dict_is_todays():
    """The paper's TaskConfig.to_dict() (part of every run's fingerprint) is exactly the dict
    it was before teams and hardware became parameters."""
    assert tk.EVOLUTION.to_dict() == {
        "mode": "evolution",
        "cycles": 4000,
        "noise": True,
        "noise_mode": "multiplicative",
        "dispersal": "inverse",
        "early_end": True,
        "collisions_allowed": 0,
    }
    assert tk.postevaluation_config().to_dict() == {
        "mode": "postevaluation",
        "cycles": 10000,
        "noise": True,
        "noise_mode": "multiplicative",
        "dispersal": "inverse",
        "early_end": True,
        "collisions_allowed": 0,
    }
    other = tk.TaskConfig(team="IR,IR,IR,AL", mic_angles=(90, -90)).to_dict()
    assert other["team"] == "IR,IR,IR,AL" and other["mic_angles"] == [90.0, -90.0]
    assert tk.TaskConfig(**other) == tk.TaskConfig(
        team=("IR", "IR", "IR", "AL"), mic_angles=(90, -90)
    )


def test_paper_layout_is_the_former_literal_one():
    p = tm.PAPER
    assert p.collision_pairs == (
        ("robot0", "walls"),
        ("robot1", "walls"),
        ("robot2", "walls"),
        ("robot0", "robot1"),
        ("robot0", "robot2"),
        ("robot1", "robot2"),
    )
    assert p.receiver.tolist() == [0, 0, 1, 1, 2, 2]
    assert p.emitter.tolist() == [1, 2, 0, 2, 0, 1]
    s = p.noise_slices
    assert [(s[k].start, s[k].stop) for k in ("ir", "light", "sound", "wheel", "displacement")] == [
        (0, 24),
        (24, 26),
        (26, 32),
        (32, 38),
        (38, 47),
    ]
    # four robots, three R_IR: 36 IR, 2 light, 8 sound, 8 wheel, 12 displacement draws
    s4 = tm.Layout(("IR", "IR", "IR", "AL")).noise_slices
    assert [s4[k].stop - s4[k].start for k in s4] == [36, 2, 8, 8, 12]


def test_mst_dispersal_is_the_median_rule_for_three_and_hand_value_for_four():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, size=(200, 3, 2))
    np.testing.assert_array_equal(
        tk.mst_longest_edge(xy), np.median(sn.pairwise_distances(xy), axis=-1)
    )
    # (0,0), (0.3,0), (0.3,0.4), (1.0,0.4): MST edges 0.3, 0.4, 0.7 -> S = 0.7 - rho
    four = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.4], [1.0, 0.4]])
    assert tk.mst_longest_edge(four) == pytest.approx(0.7)
    assert tk.dispersal(four) == pytest.approx(0.7 - 0.246)
    # the order of the robots does not matter; a close pair does not hide a far robot
    assert tk.dispersal(four[[3, 1, 0, 2]]) == pytest.approx(0.454)
    two = np.array([[0.0, 0.0], [0.5, 0.0]])
    assert tk.dispersal(two) == pytest.approx(0.5 - 0.246)


def _hand_gain(mic, src, centre):
    """(R/delta_sen)^2 psi of Eq. 1, psi from the chord of the receiver's disc cut by the line
    from the source to the microphone (0 if the microphone faces the source, 2R at most)."""
    mic, src, centre = map(np.asarray, (mic, src, centre))
    d_sen = np.linalg.norm(src - mic)
    u = (mic - src) / d_sen  # along the line, from the source
    b = np.dot(centre - src, u)
    h2 = np.dot(centre - src, centre - src) - b * b
    chord = 0.0
    if h2 < R * R:
        half = np.sqrt(R * R - h2)
        enter, leave = b - half, b + half
        chord = max(0.0, min(d_sen, leave) - max(0.0, enter))
    return (R / d_sen) ** 2 * (1 - 0.45 * chord / R)


def test_sound_of_four_robots_by_hand():
    """Receiver 0 at the origin facing +x; emitters 1 (eta 1) in front, 2 (eta 0.5) behind, 3
    silent: each microphone hears the sum of the two loud ones."""
    pose = np.array([[0, 0, 0], [0.5, 0, 0], [-0.4, 0.1, 1.0], [0, 0.6, 2.0]], dtype=float)
    eta = np.array([0.2, 1.0, 0.5, 0.0])
    lay = tm.Layout(("IR", "IR", "IR", "AL"))
    self_part, nonself = sn.sound_components(pose, eta, layout=lay)
    assert self_part[0].tolist() == [0.2, 0.2]
    for m, ang in enumerate((np.pi / 4, -np.pi / 4)):
        mic = R * np.array([np.cos(ang), np.sin(ang)])
        want = 1.0 * _hand_gain(mic, [0.5, 0], [0, 0]) + 0.5 * _hand_gain(mic, [-0.4, 0.1], [0, 0])
        assert nonself[0, m] == pytest.approx(want, rel=1e-12)


def test_microphones_at_90_degrees_and_psi_by_geometry():
    """Mics at +-90 deg; a source 0.5 m to the left: the left mic faces it (psi 1), the right
    one hears it through the whole body (delta_sh = 2R, psi = 0.1)."""
    lay = tm.Layout(("IR", "AL"), mic_deg=(90.0, -90.0))
    pose = np.array([[0, 0, 0], [0, 0.5, 0]], dtype=float)
    _, nonself = sn.sound_components(pose, np.array([0.0, 1.0]), layout=lay)
    assert nonself[0, 0] == pytest.approx((R / (0.5 - R)) ** 2)
    assert nonself[0, 1] == pytest.approx(0.1 * (R / (0.5 + R)) ** 2)


def test_collisions_of_four_placed_robots():
    """Robots 0 and 1 touching, robot 3 against the top wall, robot 2 free: one robot-robot and
    one robot-wall onset, C = 1 + 2 x 1 = 3."""
    lay = tm.Layout(("IR", "IR", "IR", "AL"))
    sc = make_scene("L", layout=lay)
    assert len(sc.contact_adr) == 4 + 6
    d = mujoco.MjData(sc.model)
    pose = np.array([[-0.5, 0, 0], [-0.5 + 2 * R, 0, 0], [0.5, -0.05, 0], [0.0, 0.25 - R, 0]])
    with sn.sensor_callback_suspended():
        sc.set_pose(d, pose)
        mujoco.mj_forward(sc.model, d)
    contact = d.sensordata[sc.contact_adr] > 0
    wall, robot = tk.collision_onsets(contact, np.zeros_like(contact), lay.n)
    assert contact.tolist() == [False, False, False, True, True] + [False] * 5
    assert (wall, robot, wall + 2 * robot) == (1, 1, 3)


@pytest.mark.parametrize("team", ["IR,AL", "IR,IR,AL", "IR,IR,IR,AL", "IR,AL,IR,AL,IR"])
def test_teams_step_1000_cycles_without_warnings(team):
    cfg = tk.TaskConfig(team=team, cycles=1000, early_end=False)
    trials = [Trial(0, "L", 3), Trial(0, "R", 4, start=2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = en.Engine().run(GENES[None], trials, cfg)
    n = len(team.split(","))
    assert res.cycles.tolist() == [1000, 1000]
    assert res.eta_emitted_mean.shape == (2, n)
    assert np.isfinite(res.fitness).all() and (res.gain_sum > 0).all()


def test_random_starts_of_five_do_not_overlap_on_the_grown_circle():
    lay = tm.Layout(("IR", "AL", "IR", "AL", "IR"))
    # 5 robots fill more than 90% of the 0.12 m circle: it grows to where they fill 90%
    d = 2 * R + g.MIN_START_GAP
    assert lay.radius == pytest.approx(d / (2 * np.sin(0.9 * np.pi / 5)))
    rng = np.random.default_rng(1)
    for _ in range(200):
        pose = tk.random_start(rng, lay)
        assert np.hypot(pose[:, 0], pose[:, 1]) == pytest.approx(np.full(5, lay.radius))
        assert sn.pairwise_distances(pose[:, :2]).min() >= d - 1e-12


def test_postevaluation_starts_of_four_are_a_square_with_r_al_on_each_vertex():
    lay = tm.Layout(("IR", "IR", "IR", "AL"))
    assert lay.n_starts == 16
    assert tk.start_angles(0, lay).tolist() == [180.0, 270.0, 0.0, 90.0]  # N: R_AL at 90
    assert tk.start_angles(1, lay).tolist() == [90.0, 270.0, 0.0, 180.0]
    assert tk.start_angles(4, lay).tolist() == [90.0, 180.0, 270.0, 0.0]  # E: R_AL at 0
    # the paper's P1..P12 are unchanged: P1 has R_AL (robot 2) at the N vertex
    assert tk.start_angles(0).tolist() == [210.0, 330.0, 90.0]


def test_reassignment_changes_the_inputs_exactly_from_cycle_k():
    """Robot 0 (R_IR) and robot 2 (R_AL) swap roles at cycle k = 40: up to cycle 39 the inputs
    equal those of the same trial with the swap after its end; at cycle 40 robot 0's N1..N4
    are its light readings (N1 = N2 = AL1, N3 = N4 = AL2) and robot 2's are IR means."""
    k, cycles = 40, 60
    seen = {}

    def observe(key):
        def fn(t, info):
            seen.setdefault(key, []).append((info["inputs"][0].copy(), info["light"][0].copy()))

        return fn

    for key, cycle in (("swap", k), ("never", cycles + 1)):
        cfg = tk.postevaluation_config(
            cycles, early_end=False, reassign_cycle=cycle, reassign_team="AL,IR,IR"
        )
        en.Engine().run(GENES[None], [Trial(0, "L", 7, start=0)], cfg, observer=observe(key))
    swap, never = seen["swap"], seen["never"]
    for t in range(k - 1):
        np.testing.assert_array_equal(swap[t][0], never[t][0])
    a, b = swap[k - 1][0], never[k - 1][0]
    assert not np.array_equal(a[0, :4], b[0, :4])
    np.testing.assert_array_equal(a[1], b[1])  # robot 1 stays R_IR
    np.testing.assert_array_equal(a[:, 4:], b[:, 4:])  # sound inputs untouched
    light = swap[k - 1][1]  # (2 light-sensing robots: 0 and 2, 2)
    assert a[0, :4].tolist() == [light[0, 0], light[0, 0], light[0, 1], light[0, 1]]
    assert b[2, :4].tolist() == [light[1, 0], light[1, 0], light[1, 1], light[1, 1]]


@pytest.mark.parametrize(
    "team, words",
    [
        ("IR", "at least 2 robots"),
        ("IR,XY,AL", "unknown robot type"),
        ("IR,IR,IR,IR,IR,IR,IR,AL", "corridor holds"),
    ],
)
def test_bad_teams_are_one_line_and_exit_non_zero(team, words, capsys):
    rc = cli.main(["evaluate", str(GENOTYPE), "--team", team, "--trials", "1", "--cycles", "5"])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and len(err.splitlines()) == 1 and words in err


def test_a_start_circle_too_small_for_the_team_is_refused():
    with pytest.raises(ValueError, match="cannot hold 4 robots"):
        tk.TaskConfig(team="IR,IR,IR,AL", start_radius=0.09)


def test_analyze_reassign_writes_both_conditions(tmp_path, capsys):
    out = tmp_path / "re"
    argv = f"analyze reassign {GENOTYPE} --out {out} --at 20 --to AL,IR,IR --repeats 1 "
    argv += "--cycles 40 --env L --workers 1 --quiet"
    assert cli.main(argv.split()) == 0
    report = json.loads((out / "reassign.json").read_text())
    assert report["settings"]["team_after"] == "AL,IR,IR" and report["settings"]["starts"] == 12
    assert [r["condition"] for r in report["conditions"]] == ["reassigned", "control"]
    assert all(r["trials"] == 12 for r in report["conditions"])
    # a change at a cycle after the trial's end is refused with one line
    rc = cli.main(f"analyze reassign {GENOTYPE} --out {out} --at 50 --cycles 40".split())
    assert rc != 0 and len(capsys.readouterr().err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------------------------
# record, render and analyze sound/trajectory/disrupt with a team of four
FOUR = "IR,IR,IR,AL"
NAMES4 = ["robot0", "robot1", "robot2", "robot3"]


def test_record_of_four_holds_the_engines_poses(tmp_path, capsys):
    """The MCAP of a 4-robot trial holds four robots' poses, equal to what the engine's own
    observer reports for the same seed (not through trace_trial or the recorder)."""
    from swarmjoco.recording import read_mcap

    path = tmp_path / "four.mcap"
    argv = f"record {GENOTYPE} --env L --out {path} --seed 3 --cycles 300 --team {FOUR}"
    assert cli.main([*argv.split(), "--mics", "60,-60"]) == 0
    assert "team IR,IR,IR,AL" in capsys.readouterr().out
    rec = read_mcap(path)
    assert [r["name"] for r in rec.states[0]["robots"]] == NAMES4
    assert [r["kind"] for r in rec.states[0]["robots"]] == ["IR", "IR", "IR", "AL"]
    t = len(rec.states)
    assert rec.end is not None and len(rec.end["robots"]) == 4  # the end, after the t cycles
    assert rec.topics["/tf"] == 4 * (t + 1) and rec.topics["/scene/robots"] == t + 1
    robots = rec.states[0]["robots"]
    assert [r["ir"] is None for r in robots] == [False, False, False, True]
    assert [r["light"] is None for r in robots] == [True, True, True, False]

    config = tk.preset("evolution", cycles=300, team=FOUR, mic_angles=(60, -60))
    poses, light = [], []

    def observer(cycle, info):
        poses.append(info["pose"][0].copy())
        light.append(info["light"][0, 0].copy())

    en.Engine().run(GENES[None], [Trial(0, "L", 3)], config, observer=observer)
    np.testing.assert_array_equal(rec.pose, np.stack(poses))
    trace = rec.trace()
    assert trace.config == config and trace.pose.shape == (t, 4, 3)
    np.testing.assert_array_equal(trace.light_of(3), np.stack(light))
    assert trace.ir.shape == (t, 3, 12) and trace.light_of(0) is None


def test_render_of_four_names_four_robots(tmp_path, capsys):
    from swarmjoco import rendering as rd

    if rd.gl_backend() is None:
        pytest.skip("no OpenGL backend for offscreen rendering (egl, osmesa) on this machine")
    import imageio_ffmpeg

    from swarmjoco.trace import trace_trial

    out = tmp_path / "four.mp4"
    argv = f"render {GENOTYPE} --env L --out {out} --cycles 20 --width 160 --height 120 "
    assert cli.main([*argv.split(), "--team", FOUR]) == 0
    frames = imageio_ffmpeg.read_frames(str(out))
    assert next(frames)["size"] == (160, 120) and len(list(frames)) == 21  # and the end
    log = trace_trial(GENES, Trial(0, "L", 0), tk.preset(cycles=20, team=FOUR))
    text = "".join(
        seg for line in rd.frame_lines(log, 5, 640, 4) if not isinstance(line, str)
        for seg, _ in line
    )  # fmt: skip
    assert all(f"{n} R_{k}" in text for n, k in zip(NAMES4, FOUR.split(","), strict=True))


def test_analyses_of_four_write_four_robots(tmp_path, capsys):
    out = tmp_path / "a"
    common = f"{GENOTYPE} --env L --out {out} --team {FOUR} --allow-failure --attempts 1"
    assert cli.main(f"analyze sound {common} --cycles 200".split()) == 0
    sound = json.loads((out / "sound_L.json").read_text())
    assert list(sound["robots"]) == NAMES4 and sound["team"]["team"] == FOUR
    assert list(sound["self_share"]["per_robot"]) == NAMES4
    header = (out / "sound_L_timeseries.csv").read_text().splitlines()[0]
    assert "robot3_S2_reading" in header and "robot4" not in header
    assert cli.main(f"analyze trajectory {common} --cycles 200".split()) == 0
    traj = json.loads((out / "trajectory_L.json").read_text())
    assert [r["name"] for r in traj["robots"]] == NAMES4
    rows = (out / "trajectory_L.csv").read_text().splitlines()[1:]
    assert {r.split(",")[2] for r in rows} == set(NAMES4)
    argv = f"analyze disrupt {GENOTYPE} --test A --env L --levels 90 --repeats 1 --cycles 60 "
    argv += f"--out {out} --team {FOUR} --workers 1 --quiet"
    assert cli.main(argv.split()) == 0
    report = json.loads((out / "disrupt_A.json").read_text())
    assert report["settings"]["team"]["team"] == FOUR and report["settings"]["starts"] == 16
    assert all(r["trials"] == 16 for r in report["conditions"] + report["baseline"])


@pytest.mark.parametrize(
    "words",
    [
        "record {g} --env L --out {o}/x.mcap --cycles 5",
        "render {g} --env L --out {o}/x.mp4 --cycles 5",
        "analyze sound {g} --env L --out {o}/a --cycles 5",
        "analyze trajectory {g} --env L --out {o}/a --cycles 5",
        "analyze disrupt {g} --test A --out {o}/a --cycles 5",
    ],
)
@pytest.mark.parametrize("bad", ["--team IR", "--team IR,XY", "--mics 90", "--ir-range -1"])
def test_bad_teams_in_record_render_analyze_are_one_line(words, bad, tmp_path, capsys):
    argv = words.format(g=GENOTYPE, o=tmp_path).split() + bad.split()
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert rc != 0 and len(err.splitlines()) == 1 and bad.split()[0] in err
    assert list(tmp_path.iterdir()) == []


def test_evolve_maps_the_hardware_flags_into_the_task_and_its_command_line(tmp_path, capsys):
    from swarmjoco.commands import evolve as ev
    from swarmjoco.commands import options as op
    from swarmjoco.evolution import build_settings

    argv = f"evolve --out {tmp_path}/r --team {FOUR} --mics 90,-90 --light-angles 60,-60 "
    argv += "--ir-range 0.2 --generations 1"
    args = cli.parse_args(cli.build_parser(), argv.split())
    line = ev.command_line(args)
    assert "--mics 90,-90 --light-angles 60,-60 --ir-range 0.2" in line
    task = build_settings(None, op.world_values(args)).params.task
    assert task.team == tuple(FOUR.split(","))
    assert (task.mic_angles, task.light_angles, task.ir_range) == ((90, -90), (60, -60), 0.2)
    rc = cli.main(f"evolve --out {tmp_path}/r --generations 1 --mics 90".split())
    err = capsys.readouterr().err.strip()
    assert rc != 0 and len(err.splitlines()) == 1 and "--mics" in err
    assert not (tmp_path / "r").exists()

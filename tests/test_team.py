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
    trials = [en.Trial(0, "L", 3), en.Trial(0, "R", 4, start=2)]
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
        en.Engine().run(GENES[None], [en.Trial(0, "L", 7, start=0)], cfg, observer=observe(key))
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

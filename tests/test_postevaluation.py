"""Postevaluation (docs/model.md, Postevaluation): intervals, P1..P12, seeds, outputs, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import beta, binomtest

from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import postevaluation as pe
from swarmjoco import postevaluation_figures as pf
from swarmjoco import task as tk
from swarmjoco.analysis.disruption import Disruption
from swarmjoco.argv import error_line
from swarmjoco.cli import main
from swarmjoco.controllers import ctrnn
from swarmjoco.parallel import TrialJob, run_trial_jobs
from swarmjoco.runspec import RunSpec
from swarmjoco.trials import Results, Trial


def spinner_genes() -> np.ndarray:
    """A controller that turns on the spot counter-clockwise whatever it senses.

    Sensory->inter weights are 0 (gene 0.5), so the inputs never reach the network. The
    interneurons excite each other with +10 (gene 1) and have bias +5 (gene 1): from y = 0 their
    firing rates are sigma(5) ~ 0.993 and their potentials climb to ~ +50, so the rates stay ~ 1.
    All inter->N12 weights are -10 (gene 0) and all inter->N13 weights +10 (gene 1): with tau =
    0.1 = dt, y12 ~ -50 and y13 ~ +50 from the first cycle, so left = -0.065 + 0.13 sigma(-50)
    ~ -0.065 m/s and right ~ +0.065 m/s: rotation in place at 0.13 / 0.08 = 1.625 rad/s.
    Decay genes 0 give tau = 0.1 s (fast interneurons); eta = sigma(0) = 0.5.
    """
    genes = np.full(ctrnn.N_GENES, 0.5)
    genes[ctrnn.GENES_INTER_INTER] = 1.0
    genes[ctrnn.GENES_INTER_BIAS] = 1.0
    w = np.full((5, 3), 0.5)  # [inter j, output k]: gene 55 + 3 j + k
    w[:, 0], w[:, 1] = 0.0, 1.0
    genes[ctrnn.GENES_INTER_OUTPUT] = w.ravel()
    genes[ctrnn.GENES_TAU] = 0.0
    return genes


def random_genes(seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(size=ctrnn.N_GENES)


# ----------------------------------------------------------------------------------------------
# Intervals
@pytest.mark.parametrize("k,n", [(0, 10), (10, 10), (3, 10), (0, 1200), (1111, 1200), (600, 1200)])
def test_clopper_pearson_equals_scipy_and_beta_quantiles(k, n):
    low, high = pe.clopper_pearson(k, n)
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert (low, high) == (ci.low, ci.high)
    # the textbook definition, independently: beta quantiles
    ref_low = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    ref_high = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    assert low == pytest.approx(ref_low, abs=1e-9)
    assert high == pytest.approx(ref_high, abs=1e-9)


def test_clopper_pearson_hand_cases():
    # 0/10: the upper end solves (1 - p)^10 = 0.025, p = 1 - 0.025^(1/10) = 0.3085
    assert pe.clopper_pearson(0, 10) == pytest.approx([0.0, 0.3085], abs=5e-5)
    assert pe.clopper_pearson(10, 10) == pytest.approx([0.6915, 1.0], abs=5e-5)
    with pytest.raises(ValueError):
        pe.clopper_pearson(0, 0)


# ----------------------------------------------------------------------------------------------
# Starts and seeds
def test_p1_p12_geometry():
    rng = np.random.default_rng(0)
    al_angles = []
    side = g.START_RADIUS * np.sqrt(3.0)
    for i in range(tk.N_POSTEVALUATION_STARTS):
        pose = tk.postevaluation_start(i, rng)
        xy = pose[:, :2]
        np.testing.assert_allclose(np.linalg.norm(xy, axis=1), g.START_RADIUS, atol=1e-12)
        d = [np.linalg.norm(xy[a] - xy[b]) for a, b in ((0, 1), (0, 2), (1, 2))]
        np.testing.assert_allclose(d, side, atol=1e-12)  # equilateral, inscribed in 0.12 m
        angles = np.rad2deg(np.arctan2(xy[:, 1], xy[:, 0])) % 360.0
        # one vertex points N, E, S or W (arrangement i // 3)
        point = (90.0, 0.0, 270.0, 180.0)[i // 3]
        assert np.any(np.isclose((angles - point + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9))
        al_angles.append(round(float(angles[g.AL_ROBOT]), 6) % 360.0)
        # headings: towards the centroid (the origin) within +-30 deg
        to_c = np.arctan2(-xy[:, 1], -xy[:, 0])
        off = (pose[:, 2] - to_c + np.pi) % (2 * np.pi) - np.pi
        assert np.all(np.abs(off) <= np.pi / 6 + 1e-12)
    assert sorted(al_angles) == [float(a) for a in range(0, 360, 30)]  # each clock position once


def test_trials_cover_every_start_once_per_repeat_and_seeds_are_stable():
    trials, keys = pe.postevaluation_trials(2, ["L", "R"], 3, seed=7)
    assert len(trials) == 2 * 2 * 3 * 12
    for gi in range(2):
        for env in "LR":
            for rep in range(3):
                starts = [t.start for t, k in zip(trials, keys, strict=True)
                          if k.genotype == gi and k.env == env and k.repeat == rep]  # fmt: skip
                assert sorted(starts) == list(range(12))
    seeds = [t.seed for t in trials]
    assert len(set(seeds)) == len(seeds)
    again, _ = pe.postevaluation_trials(2, ["L", "R"], 3, seed=7)
    assert [t.seed for t in again] == seeds
    other, _ = pe.postevaluation_trials(2, ["L", "R"], 3, seed=8)
    assert not set(t.seed for t in other) & set(seeds)
    # a trial's seed does not depend on which other trials are run
    only_r, _ = pe.postevaluation_trials(1, ["R"], 1, seed=7)
    assert only_r[5].seed == pe.trial_seed(7, 0, "R", 5, 0) == trials[12 * 3 + 5].seed


def test_results_do_not_depend_on_chunking_or_workers():
    genes = random_genes()[None]
    trials, _ = pe.postevaluation_trials(1, ["L", "R"], 1, seed=1)
    cfg = tk.postevaluation_config(60)
    jobs = [TrialJob(tuple(trials))]
    (a,) = run_trial_jobs(genes, jobs, cfg)
    (b,) = run_trial_jobs(genes, jobs, cfg, chunk_size=5)
    (c,) = run_trial_jobs(genes, jobs, cfg, workers=2, chunk_size=7)
    for field in Results.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        np.testing.assert_array_equal(getattr(a, field), getattr(c, field))


def test_dask_scheduler_gives_the_same_results():
    distributed = pytest.importorskip("dask.distributed")
    genes = random_genes()[None]
    trials, _ = pe.postevaluation_trials(1, ["L"], 1, seed=1)
    cfg = tk.postevaluation_config(40)
    jobs = [TrialJob(tuple(trials))]
    (a,) = run_trial_jobs(genes, jobs, cfg)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        (b,) = run_trial_jobs(genes, jobs, cfg, scheduler=cluster.scheduler_address, chunk_size=5)
    np.testing.assert_array_equal(a.end, b.end)
    np.testing.assert_array_equal(a.final_distance, b.final_distance)


# ----------------------------------------------------------------------------------------------
# The constructed spinner
def test_spinner_times_out_without_collision():
    genes = spinner_genes()
    wheels = []
    trials, _ = pe.postevaluation_trials(1, ["L", "R"], 1, seed=0)
    res = en.Engine().run(
        genes[None],
        trials,
        tk.postevaluation_config(200),
        observer=lambda t, info: wheels.append(info["wheels"].copy()),
    )
    assert np.all(res.end == tk.TIMEOUT)
    assert np.all(res.collisions == 0)
    assert np.all(res.cycles == 200)
    w = np.stack(wheels)  # (T, n, 3, 2): commands before noise
    np.testing.assert_allclose(w[..., 0], -g.MAX_WHEEL_SPEED, atol=1e-9)
    np.testing.assert_allclose(w[..., 1], g.MAX_WHEEL_SPEED, atol=1e-9)

    report, _ = pe.postevaluate(
        [pe.Genotype(genes, "spinner")], tk.postevaluation_config(200), RunSpec(repeats=1, seed=0)
    )
    for env in "LR":
        e = report["genotypes"][0]["envs"][env]
        assert e["successes"] == 0
        assert e["failures"] == {"robot_robot": 0, "robot_wall": 0, "timeout": 12}
        assert e["ci95"] == pytest.approx(pe.clopper_pearson(0, 12))
        # spinning in place: the centroid stays near the start, 0.885 m from the light
        assert e["final_distance"]["mean"] == pytest.approx(0.885, abs=0.01)


def test_the_rules_come_from_the_config_and_the_trials_from_the_spec():
    """The spinner never collides nor reaches the light: every trial times out at the config's
    3 cycles; the spec's 2 repetitions of P1..P12 in Env. R are 24 trials, seeded from seed 5."""
    config = tk.postevaluation_config(3, collisions_allowed=2, noise=False)
    spec = RunSpec(repeats=2, seed=5, envs=("R",))
    report, rows = pe.postevaluate([pe.Genotype(spinner_genes(), "s")], config, spec)
    s = report["settings"]
    assert {k: s[k] for k in ("envs", "repeats", "starts", "cycles", "collisions_allowed",
                              "seed", "noise")} == {  # fmt: skip
        "envs": ["R"], "repeats": 2, "starts": 12, "cycles": 3, "collisions_allowed": 2,
        "seed": 5, "noise": False,
    }  # fmt: skip
    assert s["config"] == config.to_dict()
    assert [(r["env"], r["end"], r["cycles"]) for r in rows] == [("R", "timeout", 3)] * 24
    assert [r["seed"] for r in rows] == [
        pe.trial_seed(5, 0, "R", start, rep) for rep in range(2) for start in range(12)
    ]


@pytest.mark.parametrize(
    ("config", "said"),
    [
        (tk.EVOLUTION, "config has mode 'evolution': these trials run under the postevaluation's"),
        ({"cycles": 3}, "config must be a task.TaskConfig (task.postevaluation_config(...)), not "
                        "dict"),
    ],
)  # fmt: skip
def test_postevaluate_refuses_other_rules_than_the_postevaluations(config, said):
    with pytest.raises(ValueError) as refused:
        pe.postevaluate([pe.Genotype(spinner_genes(), "s")], config)
    assert str(refused.value).startswith(said) and "\n" not in str(refused.value)


# ----------------------------------------------------------------------------------------------
# Disruptions
def _run(genes, trials, cfg, disruption=None, observe=False):
    """Results and, per cycle, the active trials' ids and network inputs."""
    seen = []

    def obs(t, info):
        seen.append((info["trials"].copy(), info["inputs"].copy()))

    res = en.Engine().run(
        genes[None], trials, cfg, perturbation=disruption, observer=obs if observe else None
    )
    return res, seen


def _same(a, b) -> bool:
    if len(a) != len(b):
        return False
    pairs = zip(a, b, strict=True)
    return all(np.array_equal(ia, ib) and np.array_equal(xa, xb) for (ia, xa), (ib, xb) in pairs)


def test_zero_disruption_is_bit_identical_to_none():
    genes = random_genes()
    trials, _ = pe.postevaluation_trials(1, ["L"], 1, seed=2)
    cfg = tk.postevaluation_config(140)  # past cycle 101, noise on
    ref, ref_in = _run(genes, trials, cfg, observe=True)
    for d in (
        Disruption("A", alpha_deg=0.0),
        Disruption("B", alpha_deg=0.0),
        Disruption("iid", robot_type="AL", mic=0, reduction=0.0),
        Disruption("iid", robot_type="IR", mic=1, reduction=0.0),
    ):
        res, inputs = _run(genes, trials, cfg, d, observe=True)
        for field in Results.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(res, field), getattr(ref, field))
        assert _same(inputs, ref_in)
    # a real disruption does change something (the test above is not vacuous)
    res, inputs = _run(genes, trials, cfg, Disruption("A", alpha_deg=90.0), observe=True)
    assert not _same(inputs, ref_in)


@pytest.mark.parametrize("robot_type,mic", [("AL", 0), ("AL", 1), ("IR", 0), ("IR", 1)])
def test_full_iid_reduction_makes_the_ears_equal_after_cycle_100(robot_type, mic):
    genes = random_genes()
    trials, _ = pe.postevaluation_trials(1, ["R"], 1, seed=4)
    trials = trials[:6]
    # noise off makes "unchanged" exact; no early end keeps every trial in the observer's rows
    cfg = tk.TaskConfig(mode="postevaluation", cycles=130, noise=False, early_end=False)
    ref = np.stack([x for _, x in _run(genes, trials, cfg, observe=True)[1]])
    d = Disruption("iid", robot_type=robot_type, mic=mic, reduction=1.0)
    dis = np.stack([x for _, x in _run(genes, trials, cfg, d, observe=True)[1]])
    robots = [g.AL_ROBOT] if robot_type == "AL" else list(g.IR_ROBOTS)
    # inputs N5 = S2, N6 = S1 (row t - 1 is cycle t)
    np.testing.assert_array_equal(dis[:100], ref[:100])
    after = dis[100:][:, :, robots]
    np.testing.assert_array_equal(after[..., 4], after[..., 5])
    # ... which they were not without the disruption
    ref_after = ref[100:][:, :, robots]
    assert np.any(ref_after[..., 4] != ref_after[..., 5])


def test_failure_summary_adds_up():
    res = Results(
        *(np.zeros(6) for _ in range(7)),
        end=np.array([tk.SUCCESS, tk.TIMEOUT, tk.ROBOT_WALL, tk.ROBOT_WALL, tk.ROBOT_ROBOT, 4]),
        cycles=np.ones(6, dtype=int),
        final_distance=np.arange(6.0),
        eta_emitted_mean=np.zeros((6, 3)),
        first_leg=np.full(6, tk.NO_LEG),
        cohesive_share=np.zeros(6),
        al_ahead=np.zeros(6),
    )
    s = pe.failure_summary(res)
    assert s["failures"] == {"robot_robot": 1, "robot_wall": 2, "timeout": 1}
    assert s["failure_pct"]["total"] == pytest.approx(100.0 * 4 / 6)
    o = pe.outcome_summary(res)
    assert o["successes"] == 2 and o["trials"] == 6
    assert o["collision_failure_pct"] == pytest.approx(50.0)
    assert o["collision_share_of_failures"] == pytest.approx(0.75)
    assert o["final_distance"]["mean"] == pytest.approx(2.5)
    assert o["final_distance"]["std"] == pytest.approx(np.std(np.arange(6.0), ddof=1))


def test_validation_and_postevaluation_count_the_same_hand_made_trials_alike():
    from swarmjoco.evolution import validation as vl

    # four trials in Env. L (success, robot-wall, success, timeout) and two in Env. R
    # (robot-robot, success): L 2/4 = 0.5, R 1/2 = 0.5
    end = np.array([tk.SUCCESS, tk.ROBOT_WALL, tk.SUCCESS, tk.TIMEOUT, tk.ROBOT_ROBOT, tk.SUCCESS])
    res = Results(
        fitness=np.array([3.0, 1.0, 2.0, 0.0, 0.0, 6.0]),
        gain_sum=np.zeros(6), P=np.ones(6), K=np.ones(6),
        collisions=np.array([0, 1, 0, 0, 2, 0]), robot_wall=np.zeros(6), robot_robot=np.zeros(6),
        end=end, cycles=np.full(6, 10), final_distance=np.zeros(6),
        eta_emitted_mean=np.full((6, 3), 0.5), first_leg=np.full(6, tk.NO_LEG),
        cohesive_share=np.zeros(6), al_ahead=np.zeros(6),
    )  # fmt: skip
    trials = [Trial(0, e, 1, 0) for e in "LLLLRR"]
    s = vl.summarise("c", res, trials)
    assert s["success"] == {"L": 0.5, "R": 0.5} and s["worse_success"] == 0.5
    assert s["failures"]["L"] == {"robot_robot": 0, "robot_wall": 1, "timeout": 1}
    assert s["failures"]["R"] == {"robot_robot": 1, "robot_wall": 0, "timeout": 0}
    assert s["mean_fitness"] == 2.0 and s["trial_cycles"] == 60
    in_l = pe.outcome_summary(res, np.arange(4))
    assert in_l["successes"] == 2 and in_l["failures"] == s["failures"]["L"]


# ----------------------------------------------------------------------------------------------
# Outputs and the command line
def test_table1_lists_each_starts_success_in_start_order():
    """Two groups, starts P1, P2 and P10 with 4 trials each: the by-start table gives k/4 as
    a percentage, P10 after P2, and a dash for a start a group has no trials of."""

    def start(k: int) -> dict:
        return {"trials": 4, "successes": k, "success_rate": k / 4}

    env = {"success_rate": 0.5, "collision_failure_pct": 25.0,
           "final_distance": {"mean": 0.1, "std": 0.02}}  # fmt: skip
    report = {
        "settings": {"starts": 3, "repeats": 4, "cycles": 100, "collisions_allowed": 0,
                     "seed": 0},  # fmt: skip
        "genotypes": [
            {"index": 0, "label": "a",
             "envs": {"L": {**env, "per_start": {"P10": start(1), "P1": start(4),
                                                 "P2": start(0)}}}},
            {"index": 1, "label": "b", "envs": {"R": {**env, "per_start": {"P2": start(3)}}}},
        ],
    }  # fmt: skip
    text = pf.table1_markdown(report)
    by_start = text[text.index("## Success by start") :].splitlines()
    assert "| Group | Env. | P1 | P2 | P10 |" in by_start
    assert "| n. 1 | L | 100.0 | 0.0 | 25.0 |" in by_start
    assert "| n. 2 | R | – | 75.0 | – |" in by_start
    assert "4 trials per start and environment." in by_start
    # Table 1 itself is unchanged: 9 columns, the success and distances of each group
    assert "| n. 1 (a) | 50.0 | – | 25.0 | – | 10.0 | – | 2.0 | – |" in text


def test_table1_counts_one_repetition_in_the_singular():
    env = {"success_rate": 1.0, "collision_failure_pct": 0.0,
           "final_distance": {"mean": 0.05, "std": 0.0},
           "per_start": {"P1": {"trials": 1, "successes": 1, "success_rate": 1.0}}}  # fmt: skip
    settings = {"starts": 12, "cycles": 100, "collisions_allowed": 0, "seed": 0}
    genotypes = [{"index": 0, "label": "a", "envs": {"L": env}}]
    one = pf.table1_markdown({"settings": {**settings, "repeats": 1}, "genotypes": genotypes})
    assert "12 starts x 1 repetition per environment," in one
    assert "1 trial per start and environment." in one
    assert "repetitions" not in one and "1 trials" not in one
    two = pf.table1_markdown({"settings": {**settings, "repeats": 2}, "genotypes": genotypes})
    assert "12 starts x 2 repetitions per environment," in two
    assert "2 trials per start and environment." in two


@pytest.fixture
def genotype_files(tmp_path):
    a, b = tmp_path / "spin.json", tmp_path / "rand.json"
    ctrnn.save_genotype(a, spinner_genes())
    ctrnn.save_genotype(b, random_genes())
    return a, b


def test_postevaluate_cli_writes_json_table_figure(tmp_path, genotype_files, capsys):
    out = tmp_path / "out"
    argv = ["postevaluate", *map(str, genotype_files), "--out", str(out), "--repeats", "1",
            "--cycles", "40", "--quiet", "--seed", "5", "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    report = json.loads((out / "postevaluation.json").read_text())
    assert report["settings"]["repeats"] == 1 and report["settings"]["cycles"] == 40
    assert [g["label"] for g in report["genotypes"]] == ["spin", "rand"]
    for gen in report["genotypes"]:
        assert set(gen["envs"]) == {"L", "R"}
        for e in gen["envs"].values():
            for key in ("trials", "successes", "success_rate", "ci95", "failures",
                        "final_distance", "per_start"):  # fmt: skip
                assert key in e
            assert e["trials"] == 12
            assert e["successes"] + sum(e["failures"].values()) == e["trials"]
            assert set(e["failures"]) == {"robot_robot", "robot_wall", "timeout"}
            assert sorted(e["per_start"]) == sorted(f"P{i}" for i in range(1, 13))
            assert sum(s["trials"] for s in e["per_start"].values()) == 12
            assert set(e["final_distance"]) == {"mean", "std"}
            lo, hi = e["ci95"]
            assert 0.0 <= lo <= e["success_rate"] <= hi <= 1.0
    table1, by_start = (out / "table1.md").read_text().split("## Success by start")
    rows = [r for r in table1.splitlines() if r.startswith("| n.")]
    assert len(rows) == 2 and all(r.count("|") == 10 for r in rows)  # 9 columns
    # then a row per group and environment: its success from each of P1..P12 (1 trial each)
    rows = [r.split(" | ") for r in by_start.splitlines() if r.startswith("| n.")]
    assert [r[:2] for r in rows] == [["| n. 1", "L"], ["| n. 1", "R"], ["| n. 2", "L"],
                                     ["| n. 2", "R"]]  # fmt: skip
    assert all(len(r) == 14 and set(r[2:-1]) <= {"0.0", "100.0"} for r in rows)
    assert (out / "success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len((out / "trials.csv").read_text().splitlines()) == 1 + 48
    assert "n. 1 spin Env. L: success 0.0%" in capsys.readouterr().out


def test_postevaluate_cli_single_env_and_relaxed_rule(tmp_path, genotype_files):
    out = tmp_path / "out"
    argv = ["postevaluate", str(genotype_files[1]), "--out", str(out), "--repeats", "1",
            "--cycles", "30", "--quiet", "--env", "R", "--collisions-allowed", "4",
            "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    report = json.loads((out / "postevaluation.json").read_text())
    assert report["settings"]["envs"] == ["R"]
    assert report["settings"]["collisions_allowed"] == 4
    assert set(report["genotypes"][0]["envs"]) == {"R"}
    assert "| – |" in (out / "table1.md").read_text()


def _bad(tmp_path, argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err and len(err.splitlines()) == 1, err
    return err


def test_postevaluate_bad_inputs_fail_cleanly_and_keep_old_outputs(
    tmp_path, genotype_files, capsys
):
    out = tmp_path / "out"
    out.mkdir()
    old = out / "postevaluation.json"
    old.write_text('{"old": true}\n')
    good = str(genotype_files[0])
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"genes": [0.5] * 10}))
    base = ["--out", str(out), "--cycles", "10", "--quiet"]
    cases = {
        "no such file": ["postevaluate", str(tmp_path / "missing.json"), *base],
        "not valid JSON": ["postevaluate", str(bad_json), *base],
        "expected 84 genes": ["postevaluate", good, str(short), *base],
        "--repeats must be >= 1": ["postevaluate", good, *base, "--repeats", "0"],
        "--repeats must be an integer": ["postevaluate", good, *base, "--repeats", "many"],
        "--cycles must be >= 1": ["postevaluate", good, "--out", str(out), "--cycles", "-5"],
        "--env must be L, R or both": ["postevaluate", good, *base, "--env", "X"],
        "--workers must be >= 1": ["postevaluate", good, *base, "--workers", "0"],
        "--collisions-allowed must be >= 0": [
            "postevaluate",
            good,
            *base,
            "--collisions-allowed",
            "-1",
        ],  # fmt: skip
        "not a folder": ["postevaluate", good, "--out", str(old), "--cycles", "10"],
    }
    for needle, argv in cases.items():
        err = _bad(tmp_path, argv, capsys)
        assert needle in err, (needle, err)
    assert old.read_text() == '{"old": true}\n'
    assert sorted(p.name for p in out.iterdir()) == ["postevaluation.json"]


def test_thin_script_exists():
    text = Path(__file__).parents[1].joinpath("scripts", "postevaluate.py").read_text()
    assert 'main(["postevaluate"' in text


def _report(rates: dict[str, float], labels=("best",)) -> dict:
    """A postevaluation report by hand: one genotype per label, the given success rates."""
    envs = {e: {"success_rate": r, "ci95": pe.clopper_pearson(round(12 * r), 12)}
            for e, r in rates.items()}  # fmt: skip
    return {
        "settings": {"envs": list(rates), "repeats": 1, "starts": 12, "cycles": 40},
        "genotypes": [{"index": i, "label": lab, "envs": envs} for i, lab in enumerate(labels)],
    }


def test_success_figure_names_groups_shows_zero_bars_and_explains_error_bars():
    fig = pf.success_figure(_report({"L": 0.0, "R": 0.5}, labels=("best", "run-03")))
    ax = fig.axes[0]
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks == ["n. 1\nbest", "n. 2\nrun-03"]
    values = sorted(t.get_text() for t in ax.texts)
    assert values == ["0", "0", "50", "50"]  # every bar, the 0% ones too, carries its value
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["Env. L", "Env. R", "95% interval (Clopper-Pearson)"]
    # error bars are black, as their legend entry (not grey on one environment)
    colours = {tuple(c.get_color()[0]) for c in ax.collections}
    assert colours == {(0.0, 0.0, 0.0, 1.0)}
    assert ax.get_ylim()[0] < 0  # the zero line and a 0% bar's outline sit inside the axes


def test_long_group_names_are_wrapped_and_never_run_into_each_other():
    """A plan's groups are named after their runs ("mirror-ga-s0-cycles2000 gen 649"): each
    name is wrapped to lines of at most pf.LABEL_CHARS, and no two tick labels overlap."""
    from test_compare import assert_readable

    labels = [f"mirror-ga-s{i}-cycles2000 gen {100 * i + 49}" for i in range(10)]
    fig = pf.success_figure(_report({"L": 0.9, "R": 0.5}, labels=labels))
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert ticks[0] == "n. 1\nmirror-ga-s0-\ncycles2000 gen\n49"
    assert all(len(line) <= pf.LABEL_CHARS for t in ticks for line in t.splitlines())
    assert_readable(fig)


def test_postevaluate_labels(tmp_path, genotype_files, capsys):
    out = tmp_path / "out"
    argv = ["postevaluate", *map(str, genotype_files), "--out", str(out), "--repeats", "1",
            "--cycles", "5", "--quiet", "--workers", "1", "--env", "L"]  # fmt: skip
    assert main([*argv, "--label", "spinner", "--label", "random"]) == 0
    report = json.loads((out / "postevaluation.json").read_text())
    assert [g["label"] for g in report["genotypes"]] == ["spinner", "random"]
    assert main([*argv, "--label", "one", "--force"]) == 2
    assert "--label given 1 times for 2 genotype files" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# Resuming an interrupted postevaluation in chunks
class _Interrupt:
    """engine.run_trials that counts its calls and raises KeyboardInterrupt (Ctrl-C) at call
    number `at` (never if None)."""

    def __init__(self, at: int | None):
        self.at, self.calls, self.trials = at, 0, 0
        self.real = en.run_trials

    def __call__(self, genes, trials, config, perturbation=None):
        self.calls += 1
        if self.at is not None and self.calls == self.at:
            raise KeyboardInterrupt
        self.trials += len(trials)
        return self.real(genes, trials, config, perturbation)


def test_an_interrupted_postevaluation_continues_where_it_stopped(tmp_path, monkeypatch):
    genotypes = [pe.Genotype(random_genes(), "r"), pe.Genotype(spinner_genes(), "s")]
    kw = {"config": tk.postevaluation_config(40), "chunk_size": 5}
    kw["spec"] = RunSpec(repeats=1, envs=("L",), workers=1)
    report, rows = pe.postevaluate(genotypes, **kw)  # uninterrupted, nothing kept
    out = tmp_path / "pe"
    # 24 trials in chunks of 5: Ctrl-C in the third chunk keeps the first two (10 trials)
    cut = _Interrupt(at=3)
    monkeypatch.setattr(en, "run_trials", cut)
    with pytest.raises(KeyboardInterrupt):
        pe.postevaluate(genotypes, resume=out, **kw)
    kept = sorted(p.name for p in (out / pe.PARTIAL_DIR).glob("*.npz"))
    assert kept == ["0-5.npz", "5-10.npz"]
    again = _Interrupt(at=None)
    monkeypatch.setattr(en, "run_trials", again)
    report2, rows2 = pe.postevaluate(genotypes, resume=out, **kw)
    assert again.trials == 24 - 10  # only what was not done: 14 trials, in chunks of 5, 5, 4
    assert again.calls == 3
    assert rows2 == rows  # trial by trial, as the uninterrupted run
    for key in ("genotypes", "trial_cycles", "settings"):
        assert report2[key] == report[key]
    pe.discard_partial(out)
    assert not (out / pe.PARTIAL_DIR).exists()


def test_kept_chunks_of_other_settings_are_refused_unless_restarted(tmp_path, monkeypatch):
    genotypes = [pe.Genotype(random_genes(), "r")]
    kw = {"config": tk.postevaluation_config(20), "chunk_size": 4}
    seed0, seed1 = (RunSpec(repeats=1, seed=s, envs=("L",), workers=1) for s in (0, 1))
    out = tmp_path / "pe"
    monkeypatch.setattr(en, "run_trials", _Interrupt(at=2))
    with pytest.raises(KeyboardInterrupt):
        pe.postevaluate(genotypes, spec=seed0, resume=out, **kw)
    monkeypatch.setattr(en, "run_trials", _Interrupt(at=None))
    with pytest.raises(ValueError, match="other genotypes or settings.*restart=True") as refused:
        pe.postevaluate(genotypes, spec=seed1, resume=out, **kw)
    # the library names its parameter; the command (postevaluate --force) its flag
    assert error_line(refused.value).endswith("or pass --force to discard it")
    assert len(list((out / pe.PARTIAL_DIR).glob("*.npz"))) == 1  # destroyed nothing
    fresh = _Interrupt(at=None)
    monkeypatch.setattr(en, "run_trials", fresh)
    _, rows = pe.postevaluate(genotypes, spec=seed1, resume=out, restart=True, **kw)
    assert fresh.trials == 12 and {r["seed"] for r in rows} == {
        pe.trial_seed(1, 0, "L", s, 0) for s in range(12)
    }


def test_postevaluate_ctrl_c_says_what_is_kept(tmp_path, monkeypatch, capsys, genotype_files):
    monkeypatch.setattr(en, "run_trials", _Interrupt(at=1))
    argv = ["postevaluate", str(genotype_files[0]), "--out", str(tmp_path / "pe"), "--repeats",
            "1", "--cycles", "5", "--env", "L", "--workers", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 130
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "interrupted" in err and "nothing to continue from" in err


# ----------------------------------------------------------------------------------------------
# Combining postevaluations (Fig. 6 and Table 1 of groups postevaluated apart)
def _postevaluate_apart(tmp_path, genotype_files, seeds=(5, 5)) -> list:
    outs = []
    for path, seed in zip(genotype_files, seeds, strict=True):
        out = tmp_path / path.stem
        argv = ["postevaluate", str(path), "--out", str(out), "--repeats", "1", "--cycles",
                "30", "--quiet", "--seed", str(seed), "--workers", "1"]  # fmt: skip
        assert main(argv) == 0
        outs.append(out)
    return outs


def test_combine_puts_groups_postevaluated_apart_in_one_table(tmp_path, genotype_files, capsys):
    a, b = _postevaluate_apart(tmp_path, genotype_files)
    out = tmp_path / "fig6"
    argv = ["postevaluate", "--combine", str(a), str(b), "--out", str(out), "--label", "one"]
    assert main([*argv, "--label", "two"]) == 0
    combined = json.loads((out / "postevaluation.json").read_text())
    apart = [json.loads((d / "postevaluation.json").read_text()) for d in (a, b)]
    # group n. k is the k-th folder's, with its own figures, trials and seeds
    assert [g["index"] for g in combined["genotypes"]] == [0, 1]
    assert [g["label"] for g in combined["genotypes"]] == ["one", "two"]
    for group, r in zip(combined["genotypes"], apart, strict=True):
        assert group["envs"] == r["genotypes"][0]["envs"]
    assert combined["settings"] == apart[0]["settings"]
    assert combined["combined_from"] == [str(a), str(b)]
    rows = (out / "trials.csv").read_text().splitlines()
    rows_b = (b / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 24 and rows[0] == rows_b[0]
    # the second folder's trials, renumbered and renamed, with their seeds unchanged
    assert [r.split(",")[5] for r in rows[25:]] == [r.split(",")[5] for r in rows_b[1:]]
    assert {r.split(",")[:2][0] + r.split(",")[1] for r in rows[25:]} == {"1two"}
    table1 = (out / "table1.md").read_text().split("## Success by start")[0]
    table = [r for r in table1.splitlines() if r.startswith("| n.")]
    assert len(table) == 2 and "one" in table[0] and "two" in table[1]
    assert (out / "success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "n. 2 two: Env. L 0.0%, Env. R 0.0%" in capsys.readouterr().out
    # outputs there are refused unless --force; a label per group
    assert main(argv + ["--label", "two"]) == 2
    assert "already holds" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--label given 1 times for 2 groups" in err, err


def test_combine_refuses_other_settings_and_run_flags(tmp_path, genotype_files, capsys):
    a, b = _postevaluate_apart(tmp_path, genotype_files, seeds=(5, 6))
    out = tmp_path / "fig6"
    for extra, message in (
        ([], f"{b} was postevaluated with seed = 6, {a} with 5: only postevaluations of the "
             "same settings combine"),
        (["--repeats", "2"], "--combine runs no trial: drop --repeats"),
        (["--workers", "2"], "--combine runs no trial: drop --workers"),
        ([str(genotype_files[0])], "--combine takes postevaluation folders, not genotype files"),
    ):  # fmt: skip
        capsys.readouterr()
        assert main(["postevaluate", *extra, "--combine", str(a), str(b), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    (tmp_path / "empty").mkdir()
    assert main(["postevaluate", "--combine", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no postevaluation there" in capsys.readouterr().err
    assert not out.exists()

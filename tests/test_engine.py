"""The batched engine: batch invariance, seeding, early ends, and the evaluate command."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from swarmjoco import controllers as cs
from swarmjoco import engine as en
from swarmjoco import task as tk
from swarmjoco.controllers.ctrnn import save_genotype
from swarmjoco.controllers.heuristic import HEURISTIC_DEFAULTS
from swarmjoco.trials import PerturbationRun, Results, Trial

CFG = tk.TaskConfig(cycles=120)


@pytest.fixture(scope="module")
def genotypes():
    return np.random.default_rng(7).uniform(size=(8, 84))


def fields(r: Results, i: int) -> tuple:
    return tuple(np.asarray(getattr(r, k)[i]).tobytes() for k in Results.__dataclass_fields__)


def test_a_trial_alone_and_in_a_batch_of_64_is_bit_identical(genotypes):
    target = Trial(genotype=3, env="R", seed=12345)
    rng = np.random.default_rng(0)
    others = [
        Trial(
            int(rng.integers(8)),
            "LR"[int(rng.integers(2))],
            int(rng.integers(1 << 30)),
            None if k % 3 else int(rng.integers(12)),
        )
        for k in range(64)
    ]
    alone = en.Engine().run(genotypes, [target], CFG)
    batch = others[:20] + [target] + others[20:]
    together = en.Engine().run(genotypes, batch, CFG)
    assert fields(alone, 0) == fields(together, 20)
    threads = en.Engine(nthread=2).run(genotypes, batch[::-1], CFG)
    assert fields(alone, 0) == fields(threads, 64 - 20)


def test_noise_free_results_are_also_batch_invariant(genotypes):
    cfg = tk.TaskConfig(cycles=120, noise=False)
    t = Trial(1, "L", 99, start=4)
    alone = en.Engine().run(genotypes, [t], cfg)
    batch = en.Engine().run(genotypes, [Trial(2, "R", 5), t, Trial(0, "L", 6)], cfg)
    assert fields(alone, 0) == fields(batch, 1)


def test_seeds_make_a_difference_and_repeat_exactly(genotypes):
    trials = [Trial(g, "L", s) for g in range(8) for s in (1, 2)]
    a = en.Engine().run(genotypes, trials, CFG)
    b = en.Engine().run(genotypes, trials, CFG)
    for k in Results.__dataclass_fields__:
        assert np.array_equal(getattr(a, k), getattr(b, k))
    # the same genotype with two seeds: different starts and noise, different outcomes
    assert np.any(a.final_distance[0::2] != a.final_distance[1::2])


def test_trials_end_early_and_leave_the_batch(genotypes):
    # Random genotypes collide often: with early ends, some trials stop before the limit.
    trials = en.genotype_trials(8, [11, 12, 13, 14])
    res = en.Engine().run(genotypes, trials, tk.TaskConfig(cycles=400))
    assert set(np.unique(res.end)) <= {tk.LIGHT, tk.LOST, tk.COLLISIONS, tk.TIME}
    early = res.end != tk.TIME
    assert early.any() and np.all(res.cycles[early] < 400) and np.all(res.cycles[~early] == 400)
    collided = res.end == tk.COLLISIONS
    assert np.all(res.collisions[collided] > 4) and np.all(res.fitness[collided] == 0.0)
    assert np.allclose(res.fitness, res.K * res.P * res.gain_sum)
    assert np.array_equal(res.collisions, res.robot_wall + 2 * res.robot_robot)


def test_genotype_trials_layout():
    trials = en.genotype_trials(3, list(range(12)))
    assert len(trials) == 36
    assert [t.env for t in trials[:12]] == ["L"] * 6 + ["R"] * 6
    assert [t.seed for t in trials[12:24]] == list(range(12))


def test_evaluate_command_prints_the_same_json_twice(tmp_path, genotypes):
    path = tmp_path / "g.json"
    save_genotype(path, genotypes[2])
    cmd = [
        sys.executable,
        "-m",
        "swarmjoco",
        "evaluate",
        str(path),
        "--trials",
        "4",
        "--cycles",
        "80",
        "--seed",
        "5",
    ]
    out1 = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    out2 = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    assert out1 == out2
    doc = json.loads(out1)
    assert len(doc["trials"]) == 4 and [t["env"] for t in doc["trials"]] == ["L", "L", "R", "R"]
    mean = np.mean([t["fitness"] for t in doc["trials"]])
    assert doc["mean_fitness"] == pytest.approx(mean)
    for t in doc["trials"]:
        p = t["parts"]
        assert t["fitness"] == pytest.approx(p["K"] * p["P"] * p["gain_sum"])
        assert t["end"] in ("light", "lost", "collisions", "time")


def test_evaluate_command_rejects_bad_input(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"genes": [0.1, 0.2]}')
    r = subprocess.run(
        [sys.executable, "-m", "swarmjoco", "evaluate", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "expected 84 genes" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "swarmjoco", "evaluate", str(bad), "--env", "X"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_mean_emitted_eta_of_a_constant_speaker():
    # every weight 0 (genes 0.5): y14 stays 0 and each robot emits sigma(beta14) every cycle;
    # gene 82 = 0.7 puts beta14 at -5 + 10 * 0.7 = 2
    genes = np.full((1, 84), 0.5)
    genes[0, 82] = 0.7
    res = en.Engine().run(genes, [Trial(0, "L", 7), Trial(0, "R", 8)], CFG)
    np.testing.assert_allclose(res.eta_emitted_mean, 1.0 / (1.0 + np.exp(-2.0)), rtol=1e-12)
    assert res.eta_emitted_mean.shape == (2, 3)


# ----------------------------------------------------------------------------------------------
# Perturbations: hooks the engine calls where it computes the sound (trials.Perturbation)
def _observed(genes, trials, cfg, perturbation=None):
    seen = []
    en.Engine().run(genes, trials, cfg, perturbation, observer=lambda t, info: seen.append(info))
    return seen


def _nonself_by_hand(pose, eta, sources):
    """Eq. 1-2 written out: the non-self sound at each microphone (N, 2) of robots at `pose`
    (N, 3), emitters of intensities eta (N,) heard by receiver i at sources[i][j] (m)."""
    r = 0.058
    out = np.zeros((3, 2))
    for i in range(3):
        for s, mic_deg in enumerate((45.0, -45.0)):  # S1 left, S2 right
            a = pose[i, 2] + np.deg2rad(mic_deg)
            mic = pose[i, :2] + r * np.array([np.cos(a), np.sin(a)])
            for j in range(3):
                if j == i:
                    continue
                delta = np.linalg.norm(sources[i][j] - pose[i, :2])
                delta_sen = np.linalg.norm(sources[i][j] - mic)
                big_a = (delta**2 - r**2) / delta_sen**2
                shadow = 0.0 if big_a >= 1 else delta_sen * (1 - big_a)
                out[i, s] += eta[j] * (r / delta_sen) ** 2 * (1 - 0.45 * shadow / r)
    return out


def test_test_a_rotation_hook_moves_the_sound_as_computed_by_hand(genotypes):
    from swarmjoco.analysis.disruption import Disruption

    cfg = tk.TaskConfig(mode="postevaluation", cycles=3, noise=False, early_end=False)
    trials = [Trial(0, "L", 11, start=4)]
    # test A at 180 deg from cycle 1: R_AL (robot 2) hears each R_IR at its own centre minus
    # the R_IR's offset (either sign of the rotation); the R_IR hear everyone where they are
    seen = _observed(genotypes, trials, cfg, Disruption("A", alpha_deg=180.0, from_cycle=1))
    plain = _observed(genotypes, trials, cfg)
    for info, ref in zip(seen[1:], plain[1:], strict=True):  # cycle 1's eta heard is 0
        pose, eta = info["pose"][0], info["eta_heard"][0]
        c = pose[:, :2]
        sources = [[c[j] for j in range(3)] for _ in range(3)]
        sources[2][0], sources[2][1] = 2 * c[2] - c[0], 2 * c[2] - c[1]
        want = _nonself_by_hand(pose, eta, sources)
        np.testing.assert_allclose(info["sound_nonself"][0], want, rtol=1e-9, atol=1e-15)
        # ... which is not what R_AL hears undisturbed (at these same poses: cycle 2 is the
        # first disturbed reading, before the disruption has moved anyone)
        if info is seen[1]:
            assert not np.allclose(ref["sound_nonself"][0][2], want[2])
            np.testing.assert_array_equal(ref["sound_nonself"][0][:2], info["sound_nonself"][0][:2])


class _Fixed(PerturbationRun):
    """Every microphone reads `level` from cycle 2 on; counts the compactions."""

    def __init__(self, level):
        self.level, self.kept = level, []

    def sound(self, t, sound):
        return np.full_like(sound, self.level) if t >= 2 else sound

    def keep(self, mask):
        self.kept.append(int(mask.sum()))


class FixedSound:
    def __init__(self, level):
        self.level, self.runs = level, []

    def start(self, rngs, layout):
        self.runs.append(_Fixed(self.level))
        return self.runs[-1]


def test_a_readings_hook_sets_what_the_networks_hear(genotypes):
    cfg = tk.TaskConfig(mode="postevaluation", cycles=4, early_end=False)
    trials = [Trial(0, "L", 3), Trial(1, "R", 4)]
    hook = FixedSound(0.25)
    seen = _observed(genotypes, trials, cfg, hook)
    plain = _observed(genotypes, trials, cfg)
    # cycle 1 as undisturbed; from cycle 2 the inputs N5 = S2 and N6 = S1 are the hook's 0.25
    np.testing.assert_array_equal(seen[0]["inputs"], plain[0]["inputs"])
    for info in seen[1:]:
        assert np.all(info["inputs"][..., 4:6] == 0.25)
    # both trials end at cycle 4: the hook is told to keep none of them
    assert hook.runs[0].kept == [0]


def test_the_engine_makes_its_batch_with_the_factory_it_is_given(genotypes):
    made = []

    def factory(model, nsim, nthread):
        from mujoco import batch

        made.append((nsim, nthread))
        return batch.Batch(model, nsim=nsim, nthread=nthread)

    trials = [Trial(0, "L", 7), Trial(1, "R", 8), Trial(2, "L", 9)]
    res = en.Engine(batch_factory=factory).run(genotypes, trials, CFG)
    assert made == [(3, 1)]
    ref = en.Engine().run(genotypes, trials, CFG)
    assert [fields(res, i) for i in range(3)] == [fields(ref, i) for i in range(3)]


def _stepped(genotypes, trials, cfg, name="ctrnn", observer=None) -> Results:
    """`trials` stepped cycle by cycle (Engine.start), each robot's commands computed outside
    the engine by the controller `name` from the inputs it hands out."""
    controller = cs.get(name)
    stepping = en.Engine().start(trials, cfg, observer=observer)
    params = controller.decode(genotypes).take(np.array([t.genotype for t in trials]))
    state = controller.initial_state(len(trials), cfg.layout.n)
    while not stepping.done:
        rows = stepping.trials
        state[rows], wheels, eta = controller.step(
            state[rows], stepping.inputs, params.take(rows), cfg.layout.kinds_at(stepping.cycle)
        )
        report = stepping.step(wheels, eta)
        assert np.array_equal(report.trials, rows)
    with pytest.raises(RuntimeError, match="every trial has ended"):
        stepping.step(wheels, eta)
    return stepping.results()


def test_trials_stepped_with_the_commands_from_outside_are_the_trials_run(genotypes):
    # Random genotypes collide: trials end early, leave the batch, and the others go on
    cfg = tk.TaskConfig(cycles=250)
    trials = en.genotype_trials(4, [21, 22, 23])
    ref = en.Engine(kernels=False).run(genotypes[:4], trials, cfg)
    got = _stepped(genotypes[:4], trials, cfg)
    assert len(set(ref.cycles)) > 1
    assert [fields(got, i) for i in range(12)] == [fields(ref, i) for i in range(12)]
    # another team, a role change and the heuristic's rules: the numpy path's other branches
    team = tk.postevaluation_config(
        cycles=150, team="IR,AL,IR,IR", reassign_cycle=60, reassign_team="IR,IR,AL,IR"
    )
    params = np.tile(HEURISTIC_DEFAULTS, (2, 1))
    trials = [Trial(0, "L", 5, start=3), Trial(1, "R", 6)]
    heuristic = replace(team, controller="heuristic")
    ref = en.Engine().run(params, trials, heuristic)
    got = _stepped(params, trials, team, name="heuristic")
    assert [fields(got, i) for i in range(2)] == [fields(ref, i) for i in range(2)]


def test_a_stepped_trial_reports_its_fitness_so_far_and_the_next_inputs(genotypes):
    cfg = tk.TaskConfig(cycles=30)
    trial = Trial(2, "L", 31)
    seen: list[dict] = []
    _stepped(genotypes, [trial], cfg, observer=lambda t, info: seen.append(info))
    stepping = en.Engine().start([trial], cfg)
    ctrnn = cs.get("ctrnn")
    net = ctrnn.decode(genotypes[2:3])
    y = ctrnn.initial_state(1, 3)
    for info in seen:
        np.testing.assert_array_equal(stepping.inputs, info["inputs"])
        np.testing.assert_array_equal(stepping.pose, info["pose"])
        y, wheels, eta = ctrnn.step(y, stepping.inputs, net, ("IR", "IR", "AL"))
        report = stepping.step(wheels, eta)
        np.testing.assert_array_equal(report.pose, info["pose_after"])
        np.testing.assert_array_equal(report.collisions, info["collisions"])
        np.testing.assert_array_equal(report.end, info["end"])
        np.testing.assert_array_equal(report.fitness, report.K * report.P * report.gain_sum)
    res = stepping.results()
    assert stepping.done and res.cycles[0] == len(seen) and report.end[0] == res.end[0] >= 0
    assert report.fitness[0] == res.fitness[0]

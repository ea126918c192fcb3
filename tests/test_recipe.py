"""Search recipes (swarmjoco.evolution.recipe, recipe_run): the file's checks, the rules and
metrics against hand-derived numbers, the release coordinates' CMA-ES, and a whole tiny run:
resumed after SIGKILL and with 2 workers, it ends with the same files as an uninterrupted run
on 1."""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from swarmjoco import cli, seeds
from swarmjoco import symmetry as sym
from swarmjoco.evolution import optimisers as opt
from swarmjoco.evolution import params as prm
from swarmjoco.evolution import recipe as rc
from swarmjoco.evolution import recipe_metrics as rm
from swarmjoco.evolution import recipe_run as rr
from swarmjoco.evolution import run as evrun

# A recipe small enough for the suite: 6 genotypes on 30-cycle trials, validation of 24 trials of
# 40 cycles about every other generation, every champion postevaluated on 24 trials of 100
# cycles; the explore stage ends on its budget (about 4 generations), the local one on its rule
# or budget, then the release.
TINY = """\
[recipe]
cpu_hours = 0.01
goal = 0.5
postevaluate_at = 0.0
postevaluation_repeats = 1
postevaluation_cycles = 100
validation_interval = 0.07
validation_repeats = 1
validation_cycles = 40

[[stage]]
name = "explore"
cpu_hours = 0.00003
on_budget = "next"
[stage.evolve]
algorithm = "ga"
symmetry = "mirror"
population = 6
[stage.evolve.task]
cycles = 30

[[stage]]
name = "local"
cpu_hours = 0.00003
on_budget = "goal"
rules = [{ when = "postevaluated >= 0.9", then = "goal" }]
[stage.evolve]
algorithm = "cmaes"
symmetry = "mirror"
population = 6
cmaes_sigma = 0.05
cmaes_restarts = "none"
[stage.evolve.task]
cycles = 30

[release]
cpu_hours = 0.00002
[release.evolve]
algorithm = "cmaes"
symmetry = "release"
population = 6
cmaes_sigma = "previous"
cmaes_restarts = "none"
[release.evolve.task]
cycles = 30
"""


def _recipe(text: str = TINY, name: str = "tiny") -> rc.Recipe:
    return rc.parse_recipe(name, text.encode())


# ----------------------------------------------------------------------------------------------
# The file
def test_the_packaged_recipe_loads_and_its_digest_is_the_files_sha256():
    assert "goal" in rc.packaged_recipes()
    r = rc.load_recipe("goal")
    data = (Path(rc.__file__).parents[1] / "recipes" / "goal.toml").read_bytes()
    assert r.digest == hashlib.sha256(data).hexdigest()
    assert [s.name for s in r.stages] == ["explore", "local", "strict"]
    assert r.stages[0].start == "random" and r.stages[1].start == "previous"
    assert r.release is not None and r.release.evolve["symmetry"] == "release"
    assert r.selection_seed != r.held_apart_seed


@pytest.mark.parametrize(
    "change, message",
    [
        (("cpu_hours = 0.00003\non_budget", "cpu_hours = 0.00003\nbudget = 1\non_budget"),
         "unknown key 'budget'"),
        (("postevaluated >= 0.9", "fitness >= 0.9"), "names no metric"),
        (("postevaluated >= 0.9", "postevaluated = 0.9"), "is not METRIC >= NUMBER"),
        (('then = "goal" }', 'then = "stop" }'), "then must be one of"),
        (('name = "explore"\ncpu_hours = 0.00003\n', 'name = "explore"\n'), "no budget"),
        (("cmaes_sigma = 0.05", "cmaes_sigma = 0.05\nseed = 4"), "seed is set by the recipe"),
        (("population = 6\n[stage.evolve.task]", "populaton = 6\n[stage.evolve.task]"),
         "unknown key 'populaton'"),
        (("cycles = 30\n\n[[stage]]", "cycles = 0\n\n[[stage]]"), "cycles"),
        (("goal = 0.5", "goal = 0.5\nheld_apart_seed = 0"), "held_apart_seed must differ"),
        (("[recipe]", "[recipe]\nbudget = 3"), "[recipe]: unknown key 'budget'"),
        (('algorithm = "cmaes"\nsymmetry = "release"', 'algorithm = "ga"\nsymmetry = "release"'),
         "symmetry release needs algorithm cmaes"),
        (('on_budget = "goal"\nrules', 'on_budget = "next"\nrules'), "no next stage"),
        (('on_budget = "goal"\nrules = [{ when = "postevaluated >= 0.9", then = "goal" }]',
          'on_budget = "restart"'), "no rule leads to the goal"),
    ],
)  # fmt: skip
def test_a_bad_recipe_is_one_line_naming_what_is_wrong(change, message):
    text = TINY.replace(*change)
    assert text != TINY
    with pytest.raises((rc.RecipeError, ValueError)) as err:
        rc.parse_recipe("tiny", text.encode())
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_sigma_from_previous_needs_a_cmaes_stage_before():
    text = TINY.replace("cmaes_sigma = 0.05", 'cmaes_sigma = "previous"')
    with pytest.raises(rc.RecipeError, match="previous stage of algorithm cmaes"):
        rc.parse_recipe("tiny", text.encode())


def test_an_unknown_recipe_name_lists_the_packaged_ones(tmp_path):
    with pytest.raises(rc.RecipeError, match="no recipe named 'gaol'; the package has goal"):
        rc.load_recipe("gaol")
    with pytest.raises(rc.RecipeError, match="no such recipe file"):
        rc.load_recipe(str(tmp_path / "none.toml"))


def test_a_rule_holds_at_its_bound_for_ge_and_above_it_for_gt():
    ge = rc.Rule("validated", ">=", 0.6, "next")
    gt = rc.Rule("validated", ">", 0.6, "next")
    m = {"validated": 0.6, "postevaluated": 0.0, "stalled": 0.0, "spent": 0.0}
    assert ge.holds(m) and not gt.holds(m)
    assert not ge.holds({**m, "validated": 0.59})
    assert gt.holds({**m, "validated": 0.61})
    assert ge.text == "validated >= 0.6 -> next"


# ----------------------------------------------------------------------------------------------
# Metrics and seeds
def test_stage_metrics_from_a_stages_validations_and_postevaluations(tmp_path):
    # three validations: the champion's worse-environment success 0.1, 0.1 (no rise), 0.25
    points = [
        {"champion": {"success": {"L": 0.1, "R": 0.2}}, "trial_cycles": 1000},
        {"champion": {"success": {"L": 0.3, "R": 0.1}}, "trial_cycles": 2000},
        {"champion": {"success": {"L": 0.3, "R": 0.25}}, "trial_cycles": 5000},
    ]
    state = SimpleNamespace(
        champion={"validation": {"success": {"L": 0.3, "R": 0.25}}},
        trial_cycles=9000,
        validation_trial_cycles=600,
    )
    folder = SimpleNamespace(state=state, points=points)
    for generation, (rate_l, rate_r, cycles) in {3: (0.5, 0.4, 200), 7: (0.8, 0.85, 300)}.items():
        out = tmp_path / "postevaluation" / f"gen-{generation:05d}"
        out.mkdir(parents=True)
        envs = {"L": {"success_rate": rate_l}, "R": {"success_rate": rate_r}}
        report = {"genotypes": [{"envs": envs}], "trial_cycles": cycles, "elapsed_s": 1.5}
        (out / "postevaluation.json").write_text(json.dumps(report))
    m = rm.stage_metrics(folder, tmp_path)
    hour = prm.NOMINAL_TRIAL_CYCLE_SECONDS / 3600.0  # CPU-h of one trial-cycle
    assert m["validated"] == 0.25
    assert m["postevaluated"] == 0.8  # generation 7's worse environment
    assert m["stalled"] == pytest.approx((9000 - 5000) * hour, rel=1e-12)
    assert m["spent"] == pytest.approx((9000 + 600 + 200 + 300) * hour, rel=1e-12)
    measured = rm.stage_measured(
        SimpleNamespace(state=SimpleNamespace(cpu=10.0, validation_cpu=2.0)), tmp_path
    )
    assert measured == {
        "evaluation_cpu_seconds": 10.0,
        "validation_cpu_seconds": 2.0,
        "postevaluation_wall_seconds": 3.0,
    }


def test_a_stages_group_is_its_best_postevaluated_champion_else_its_champion(tmp_path):
    from swarmjoco.controllers import ctrnn

    for generation, rates in {3: (0.85, 0.9), 7: (0.95, 0.8)}.items():
        out = tmp_path / "postevaluation" / f"gen-{generation:05d}"
        out.mkdir(parents=True)
        envs = {"L": {"success_rate": rates[0]}, "R": {"success_rate": rates[1]}}
        (out / "postevaluation.json").write_text(json.dumps({"genotypes": [{"envs": envs}]}))
        validation = {"success": {"L": 0.9, "R": 0.9}}
        ctrnn.save_genotype(out / rr.KEPT, np.full(84, generation / 10), validation=validation)
    # the current champion (generation 9) validated higher, never postevaluated: not the group
    champion = {"generation": 9, "validation": {"success": {"L": 1.0, "R": 1.0}}}
    folder = SimpleNamespace(state=SimpleNamespace(champion=champion))
    group = rr.stage_group(folder, tmp_path)
    assert group == {
        "generation": 3,  # worse environment 0.85 against generation 7's 0.8
        "validated": {"L": 0.9, "R": 0.9},
        "postevaluated": {"L": 0.85, "R": 0.9},
    }
    genes, _ = rr.group_genes(tmp_path, 3)
    assert np.all(genes == 0.3)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert rr.stage_group(folder, empty)["generation"] == 9
    assert rr.stage_group(SimpleNamespace(state=SimpleNamespace(champion=None)), empty) is None


def test_a_stage_with_no_validation_yet_has_zero_metrics(tmp_path):
    state = SimpleNamespace(champion=None, trial_cycles=0, validation_trial_cycles=0)
    m = rm.stage_metrics(SimpleNamespace(state=state, points=[]), tmp_path)
    assert m == {"validated": 0.0, "postevaluated": 0.0, "stalled": 0.0, "spent": 0.0}


def test_stage_seeds_are_the_seed_sequences_own_and_all_differ():
    s = seeds.recipe_stage_seed(7, 1, 2)
    ss = np.random.SeedSequence(7, spawn_key=(seeds.RECIPE_STAGES, 1, 2))
    assert s == int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    got = {seeds.recipe_stage_seed(7, a, k) for a in range(4) for k in range(4)}
    assert len(got) == 16 and all(0 <= x < 2**63 for x in got)
    assert seeds.recipe_stage_seed(8, 1, 2) != s


def test_the_best_group_ranks_by_selection_postevaluation_then_validation():
    def end(name, validated, post):
        c = {"generation": 1, "validated": validated, "postevaluated": post}
        return {"folder": name, "champion": c}

    ends = [
        end("a", {"L": 0.9, "R": 0.9}, None),
        end("b", {"L": 0.8, "R": 0.7}, {"L": 0.6, "R": 0.65}),
        end("c", {"L": 0.95, "R": 0.9}, {"L": 0.6, "R": 0.7}),
        {"folder": "d", "champion": None},
    ]
    assert rm.best_group(ends)["folder"] == "c"  # 0.6 postevaluated both; c validated higher
    assert rm.best_group(ends[:1])["folder"] == "a"
    assert rm.best_group([ends[3]]) is None


# ----------------------------------------------------------------------------------------------
# The release coordinates
def test_release_coordinates_of_a_pair_and_of_a_symmetric_genotype():
    g = np.full(84, 0.4)
    k, m = int(sym.PAIR_LOW[0]), int(sym.PAIR_HIGH[0])
    g[k], g[m] = 0.7, 0.3  # mean 0.5, half-difference 0.2
    y = sym.release_coordinates(g)
    assert y[sym.N_FREE] == pytest.approx(0.7)
    assert y[int(np.flatnonzero(sym.FREE_GENES == k)[0])] == pytest.approx(0.5)
    np.testing.assert_allclose(sym.from_release_coordinates(y), g, atol=1e-15)
    symmetric = sym.expand(np.random.default_rng(1).uniform(size=sym.N_FREE))
    ys = sym.release_coordinates(symmetric)
    assert np.array_equal(ys[sym.N_FREE :], np.full(38, 0.5))
    assert np.array_equal(sym.from_release_coordinates(ys), symmetric)
    assert sym.N_FREE + sym.N_ANTISYMMETRIC == 84


def test_release_cmaes_steps_release_ratio_times_less_where_the_symmetry_breaks():
    start = sym.expand(np.full(sym.N_FREE, 0.5))  # well inside the bounds
    p = prm.EvolutionParams(
        algorithm="cmaes",
        symmetry="release",
        release_ratio=0.1,
        cmaes_sigma=0.02,
        population=400,
        initial_genotype=tuple(start),
    )
    algo = opt.make_algorithm(p)
    genes, _ = algo.ask(algo.init(5))
    half = 0.5 * (genes[:, sym.PAIR_LOW] - genes[:, sym.PAIR_HIGH])  # antisymmetric part
    mean = sym.contract(genes)  # symmetric part
    assert np.std(mean) == pytest.approx(0.02, rel=0.05)  # sigma
    assert np.std(half) == pytest.approx(0.002, rel=0.05)  # sigma x release_ratio
    with pytest.raises(prm.EvolutionError, match="symmetry release needs algorithm cmaes"):
        prm.EvolutionParams(algorithm="ga", symmetry="release")


def test_the_release_ratio_is_part_of_a_release_runs_identity_only():
    a = prm.EvolutionParams(algorithm="cmaes", symmetry="release", release_ratio=0.1)
    b = prm.EvolutionParams(algorithm="cmaes", symmetry="release", release_ratio=0.2)
    assert a.identity(0) != b.identity(0)
    c = prm.EvolutionParams(algorithm="cmaes", symmetry="mirror", release_ratio=0.2)
    assert "release_ratio" not in c.identity(0)
    assert "release_ratio" not in prm.Settings(params=c).to_dict()


# ----------------------------------------------------------------------------------------------
# The command line: refusals before any work
def _evolve(capsys, *argv) -> tuple[int, str]:
    rc_ = cli.main(["evolve", *map(str, argv), "--quiet"])
    return rc_, capsys.readouterr().err.strip()


def test_evolve_refuses_a_bad_recipe_and_other_flags_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("postevaluated >= 0.9", "fitness >= 0.9"))
    out = tmp_path / "out"
    code, err = _evolve(capsys, "--recipe", bad, "--out", out)
    assert code == 2 and "names no metric" in err and len(err.splitlines()) == 1
    assert not out.exists()
    good = tmp_path / "tiny.toml"
    good.write_text(TINY)
    code, err = _evolve(capsys, "--recipe", good, "--out", out, "--algorithm", "cmaes")
    assert code == 2 and "--algorithm is set by the recipe" in err and not out.exists()
    code, err = _evolve(capsys, "--recipe", good, "--out", out, "--team", "IR,AL")
    assert code == 2 and "--team is set by the recipe" in err and not out.exists()
    code, err = _evolve(capsys, "--out", out, "--cpu-hours", "2")
    assert code == 2 and "--cpu-hours is a recipe run's budget" in err and not out.exists()
    code, err = _evolve(capsys, "--recipe", good, "--out", out, "--cpu-hours", "0")
    assert code == 2 and "--cpu-hours must be > 0" in err and not out.exists()


def test_a_folder_of_another_recipe_or_seed_or_no_run_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / EVENTS_NAME).write_text(
        json.dumps({"event": "run", "recipe": "tiny", "digest": "0" * 64, "seed": 3}) + "\n"
    )
    before = (out / EVENTS_NAME).read_bytes()
    good = tmp_path / "tiny.toml"
    good.write_text(TINY)
    code, err = _evolve(capsys, "--recipe", good, "--out", out, "--seed", "3")
    assert code == 2 and "was made by another recipe" in err
    assert (out / EVENTS_NAME).read_bytes() == before and sorted(out.iterdir()) == [
        out / EVENTS_NAME
    ]
    digest = _recipe().digest
    (out / EVENTS_NAME).write_text(
        json.dumps({"event": "run", "recipe": "tiny", "digest": digest, "seed": 4}) + "\n"
    )
    code, err = _evolve(capsys, "--recipe", good, "--out", out, "--seed", "3")
    assert code == 2 and "is the run of seed 4, not 3" in err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    code, err = _evolve(capsys, "--recipe", good, "--out", other)
    assert code == 2 and "not a recipe run" in err
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


EVENTS_NAME = rr.EVENTS


# ----------------------------------------------------------------------------------------------
# A whole run: SIGKILL and resume, 2 workers, the same files
def _cmd(recipe: Path, out: Path, workers: int) -> list[str]:
    return [
        sys.executable, "-m", "swarmjoco", "evolve", "--recipe", str(recipe), "--seed", "3",
        "--out", str(out), "--workers", str(workers), "--quiet",
    ]  # fmt: skip


def _events_without_timing(out: Path) -> list[dict]:
    events = rr._read_events(out / rr.EVENTS)
    return [{k: v for k, v in e.items() if k != rr.MEASURED} for e in events]


def _logs(out: Path) -> dict:
    found = {}
    for log in sorted((out / rr.STAGES).glob(f"*/run-00/{evrun.LOG}")):
        lines = []
        for d in evrun.read_log(log):
            d = {k: v for k, v in d.items() if k not in evrun.TIMING_KEYS}
            if "validation" in d:
                d["validation"] = {k: v for k, v in d["validation"].items() if k != "cpu_seconds"}
            lines.append(d)
        found[str(log.relative_to(out))] = lines
    return found


def _postevaluations(out: Path) -> dict:
    found = {}
    for path in sorted(out.rglob("postevaluation.json")):
        report = json.loads(path.read_text())
        report.pop("elapsed_s")
        found[str(path.relative_to(out))] = report
    for path in sorted(out.rglob("trials.csv")):
        found[str(path.relative_to(out))] = path.read_text()
    return found


def _report(out: Path) -> dict:
    r = json.loads((out / rr.REPORT).read_text())
    for s in r["stages"]:
        s.pop(rr.MEASURED)
    for h in [r["reported"], *r["held_apart"]]:
        h.pop(rr.MEASURED)
    r["cpu_hours"] = {k: v for k, v in r["cpu_hours"].items() if not k.startswith("measured")}
    return r


def _generation_count(out: Path) -> int:
    total = 0
    for ckpt in (out / rr.STAGES).glob(f"*/run-00/{evrun.CHECKPOINT}"):
        try:
            total += int(rr.read_meta(ckpt)["generation"])
        except Exception:  # being replaced
            pass
    return total


@pytest.mark.slow
def test_a_recipe_run_killed_and_resumed_on_two_workers_equals_an_uninterrupted_one(
    tmp_path, capsys
):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY)
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert cli.main(_cmd(recipe, ref, 1)[3:]) == 0  # uninterrupted, in this process
    events = _events_without_timing(ref)
    kinds = [e["event"] for e in events]
    assert kinds[0] == "run" and kinds[-1] == "done"
    assert [e["name"] for e in events if e["event"] == "stage"] == ["explore", "local", "release"]
    assert all(e["recipe_digest"] == _recipe().digest for e in events)
    # every champion postevaluated with the selection seed (0), the groups with seed 1 apart
    selection = sorted(ref.glob("stages/*/postevaluation/gen-*/postevaluation.json"))
    assert selection and all(json.loads(p.read_text())["settings"]["seed"] == 0 for p in selection)
    held = sorted(ref.glob("held-apart/*/postevaluation.json"))
    assert len(held) == 2  # the goal's group and the release's
    assert all(json.loads(p.read_text())["settings"]["seed"] == 1 for p in held)
    assert (ref / rr.CHAMPION).exists() and (ref / rr.LINEAGE).read_bytes()[:4] == b"\x89PNG"
    # killed twice, at two instants, then resumed on 2 workers
    for at in (2, 7):
        proc = subprocess.Popen(_cmd(recipe, cut, 1), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)  # fmt: skip
        deadline = time.monotonic() + 120
        while _generation_count(cut) < at and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    subprocess.run(_cmd(recipe, cut, 2), check=True, capture_output=True)
    assert _events_without_timing(cut) == events
    assert _logs(cut) == _logs(ref)
    assert _postevaluations(cut) == _postevaluations(ref)
    assert _report(cut) == _report(ref)
    assert (cut / rr.CHAMPION).read_bytes() == (ref / rr.CHAMPION).read_bytes()
    # compare reads the run as one lineage: every search stage's validations, in order
    from swarmjoco.evolution import compare as cp

    series = cp.load_run(ref)
    n_validations = sum(
        1
        for e in events
        if e["event"] == "end" and e["name"] != "release"
        for d in evrun.read_log(ref / e["folder"] / "run-00" / evrun.LOG)[: e["generations"]]
        if "validation" in d
    )
    assert series.setting.startswith("recipe tiny") and len(series.points) == n_validations
    assert np.all(np.diff([p["cpu_seconds"] for p in series.points]) > 0)
    # a complete run is left as it is
    before = {p: p.read_bytes() for p in ref.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert cli.main(_cmd(recipe, ref, 1)[3:]) == 0
    assert "already complete" in capsys.readouterr().out
    assert {p: p.read_bytes() for p in ref.rglob("*") if p.is_file()} == before

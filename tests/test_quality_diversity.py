"""cma-mae (pyribs) and nsga2 (DEAP): determinism over workers and SIGKILL + resume, genes in
[0, 1], the elite archive's rules and the diversity objective by hand, bad settings refused,
and the earlier algorithms' run identities unchanged by the new keys."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_evolution import (
    TINY_VALIDATION,
    _generation,
    _kill_when,
    _main,
    assert_same_run,
)

from swarmjoco import evolution as evo
from swarmjoco.evolution.optimisers import cma_mae, nsga2

# small and fast: 8 genotypes, 40 cycles; cma-mae with 2 emitters of 4 and 4 re-evaluations
SMALL = {
    "cma-mae": dict(population=8, mae_emitters=2, mae_resamples=4),
    "nsga2": dict(population=8),
}


def small(algorithm: str, **kw) -> evo.Settings:
    base = dict(cycles=40, generations=3, seed=7, algorithm=algorithm, **TINY_VALIDATION)
    return evo.build_settings(None, {**base, **SMALL[algorithm], **kw})


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["cma-mae", "nsga2"])
def test_same_run_with_1_and_2_workers(tmp_path, algorithm):
    evo.evolve(tmp_path / "one", small(algorithm, generations=4), progress=False)
    with evo.evaluation_map(workers=2) as m:
        evo.evolve(tmp_path / "two", small(algorithm, generations=4), map=m, progress=False)
    assert_same_run(tmp_path / "one" / "run-00", tmp_path / "two" / "run-00")
    st = evo.load_checkpoint(tmp_path / "one" / "run-00" / evo.CHECKPOINT)
    assert st.evaluated.min() >= 0.0 and st.evaluated.max() <= 1.0
    lines = evo.read_log(tmp_path / "one" / "run-00" / evo.LOG)
    assert all(0.0 <= g <= 1.0 for d in lines for g in d["genes"])
    for d in lines:  # the best genotype's descriptors are logged every generation
        b = d["best_descriptors"]
        assert -1.0 <= b["turn_contingency"] <= 1.0 and 0.0 <= b["cohesive_share"] <= 1.0
        assert sum(b["first_leg"]["L"].values()) == 6 and sum(b["first_leg"]["R"].values()) == 6
    if algorithm == "cma-mae":
        assert (tmp_path / "one" / "run-00" / evo.ARCHIVE_PLOT).read_bytes()[:4] == b"\x89PNG"
        # the whole ribs state is arrays and JSON: nothing in the checkpoint is a pickle
        arrays = st.optimiser.arrays
        assert all(v.dtype != object for v in arrays.values())
        assert "ribs_state" in st.optimiser.meta and not any("pickle" in k for k in arrays)
        labels = {
            c["label"] for d in lines if "validation" in d for c in d["validation"]["candidates"]
        }
        assert {"top1"} <= labels
    else:
        assert st.optimiser.population.shape == (8, 84)
        assert all(d["front_size"] >= 1 for d in lines)


def _cli(out: Path, generations: int, algorithm: str, config: Path) -> list[str]:
    return [
        sys.executable, "-m", "swarmjoco", "evolve", "--out", str(out), "--config", str(config),
        "--algorithm", algorithm, "--cycles", "40", "--generations", str(generations),
        "--validation-interval", "0.07", "--validation-repeats", "1", "--validation-cycles", "40",
        "--seed", "3", "--workers", "1", "--quiet",
    ]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["cma-mae"])  # NSGA-II's state is DEAP's, as the GA's
def test_sigkill_then_resume_equals_uninterrupted(tmp_path, algorithm):
    config = tmp_path / "c.toml"
    config.write_text("".join(f"{k} = {v}\n" for k, v in SMALL[algorithm].items()))
    n = 5
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    subprocess.run(_cli(ref, n, algorithm, config), check=True, capture_output=True)
    run = cut / "run-00"
    g1 = _kill_when(_cli(cut, n, algorithm, config), run, 2)
    assert 1 <= g1 < n
    subprocess.run(_cli(cut, n, algorithm, config), check=True, capture_output=True)
    assert _generation(run) == n
    assert_same_run(ref / "run-00", run)


# ----------------------------------------------------------------------------------------------
# The rules, by hand
def test_archive_bins_centre_the_turn_contingency_values():
    p = evo.EvolutionParams(algorithm="cma-mae")
    dims, ranges = cma_mae.mae_grid(p)
    assert dims == (13, 10)  # c = j/6, j = -6..6; eta in 10 bins of 0.1
    (lo, hi), eta = ranges
    width = (hi - lo) / dims[0]
    assert width == pytest.approx(1 / 6)
    centres = lo + width * (np.arange(13) + 0.5)
    np.testing.assert_allclose(centres, np.arange(-6, 7) / 6, atol=1e-12)
    assert eta == (0.0, 1.0)
    dims, _ = cma_mae.mae_grid(evo.EvolutionParams(algorithm="cma-mae", trials=4))
    assert dims == (5, 10)  # c = j/2


def test_reflection_keeps_genes_in_the_unit_interval():
    x = np.array([-0.25, 0.0, 0.3, 1.0, 1.2, 2.1, -1.7])
    np.testing.assert_allclose(cma_mae.reflect_to_unit(x), [0.25, 0.0, 0.3, 1.0, 0.8, 0.1, 0.3])


def _mae(**kw):
    p = evo.EvolutionParams(algorithm="cma-mae", population=8, mae_emitters=2, **kw)
    algo = cma_mae.CMAMAE(p)
    return algo, algo.init(0)


def _row(genes, n, mean_f, c, eta):
    return {
        "genes": np.full(84, genes),
        "n": np.array(n),
        "fsum": np.array(n * mean_f),
        "msum": np.array([n * c, n * eta]),
        "csum": np.array(n * c),
        "esum": np.array(n * eta),
    }


def test_a_lucky_challenger_waits_for_as_many_evaluations():
    algo, st = _mae(mae_max_evaluations=8)
    archive, _, _ = algo._build(st)
    elites = {f: np.array(st.arrays[f"elite_{f}"]) for f in cma_mae.ELITE_FIELDS}
    queue: list = []
    algo._place(archive, elites, queue, _row(0.1, 3, 80.0, 0.0, 0.55))
    cell = int(archive.index_of(np.array([[0.0, 0.55]]))[0])
    assert elites["n"][cell] == 3
    algo._place(archive, elites, queue, _row(0.2, 1, 120.0, 0.0, 0.55))  # one lucky score
    assert elites["genes"][cell][0] == 0.1 and len(queue) == 1
    algo._place(archive, elites, queue, _row(0.3, 3, 70.0, 0.0, 0.55))  # worse over 3
    assert elites["genes"][cell][0] == 0.1 and len(queue) == 1
    algo._place(archive, elites, queue, _row(0.4, 3, 90.0, 0.0, 0.55))  # better over 3
    assert elites["genes"][cell][0] == 0.4 and elites["n"][cell] == 3
    # an elite whose mean descriptors moved lands in the cell they name
    algo._place(archive, elites, queue, _row(0.5, 2, 10.0, 1.0, 0.05))
    moved = int(archive.index_of(np.array([[1.0, 0.05]]))[0])
    assert elites["genes"][moved][0] == 0.5


def test_candidates_are_the_best_confident_elites_and_the_best_turners():
    algo, st = _mae()
    archive, _, _ = algo._build(st)
    a = st.arrays
    # (genes, evaluations, mean fitness, c, eta)
    for g, n, f, c, eta in [(0.1, 1, 150.0, 0.0, 0.05), (0.2, 3, 100.0, 0.0, 0.15),
                            (0.3, 4, 90.0, 0.0, 0.25), (0.4, 3, 80.0, 0.0, 0.35),
                            (0.5, 1, 40.0, 2 / 3, 0.45), (0.6, 2, 30.0, 1.0, 0.55),
                            (0.7, 5, 20.0, 0.5, 0.65), (0.8, 5, 60.0, 1 / 3, 0.75)]:  # fmt: skip
        cell = int(archive.index_of(np.array([[c, eta]]))[0])
        row = _row(g, n, f, c, eta)
        for k in cma_mae.ELITE_FIELDS:
            a[f"elite_{k}"][cell] = row[k]
    cands = algo.candidates(st, np.zeros((0, 84)), np.zeros(0))
    got = [(label, round(float(genes[0]), 3)) for label, genes in cands]
    # confident: >= 3 evaluations (the lucky 150 cm once is not); turners: mean c >= 0.5
    assert got == [("top1", 0.2), ("top2", 0.3), ("turner1", 0.5), ("turner2", 0.6)]


def test_knn_diversity_by_hand():
    b = np.array([[0.0], [1.0], [3.0]])
    np.testing.assert_allclose(nsga2.knn_diversity(b, np.zeros((0, 1)), 1), [1.0, 1.0, 2.0])
    # with an archive point at 10 and k = 2: 0 -> (1 + 3) / 2, 1 -> (1 + 2) / 2, 3 -> (2 + 3) / 2
    np.testing.assert_allclose(nsga2.knn_diversity(b, np.array([[10.0]]), 2), [2.0, 1.5, 2.5])
    # more neighbours asked than there are: all of them
    np.testing.assert_allclose(nsga2.knn_diversity(b, np.zeros((0, 1)), 5), [2.0, 1.5, 2.5])


def test_earlier_run_identities_have_no_new_keys():
    new = {k for k in evo.EvolutionParams().__dataclass_fields__ if k.startswith(("mae_", "nsga2"))}
    for algorithm in ("ga", "cmaes", "openai-es"):
        identity = evo.EvolutionParams(algorithm=algorithm).identity(0)
        assert not new & set(identity)
    ga = evo.EvolutionParams().identity(0)
    assert sorted(ga) == ["algorithm", "checkpoint_version", "crossover", "elitism",
                          "mutation_indpb", "mutation_sigma", "population", "seed", "task",
                          "trials"]  # fmt: skip


@pytest.mark.parametrize(
    "config, message",
    [
        ("algorithm = 'nsga2'\npopulation = 12\n", "multiple of 8"),
        ("algorithm = 'cma-mae'\npopulation = 12\nmae_emitters = 5\n", "multiple of mae_emitters"),
        ("algorithm = 'cma-mae'\nmae_measures = ['turn_contingency']\n", "mae_measures"),
        ("algorithm = 'cma-mae'\nmae_measures = ['eta_emitted', 'speed']\n", "mae_measures"),
        ("algorithm = 'cma-mae'\nmae_measures = ['eta_IR', 'eta_IR']\n", "two different"),
        ("algorithm = 'cma-mae'\nmae_learning_rate = 0\n", "mae_learning_rate"),
        ("algorithm = 'cma-mae'\nmae_emitters = 0\n", "mae_emitters"),
        ("algorithm = 'cma-mae'\nmae_resamples = -1\n", "mae_resamples"),
        ("algorithm = 'nsga2'\nnsga2_k = 0\n", "nsga2_k"),
        ("algorithm = 'nsga2'\nnsga2_archive_add = 'all'\n", "nsga2_archive_add"),
    ],
)
def test_bad_settings_are_refused_with_one_line(tmp_path, capsys, config, message):
    (tmp_path / "c.toml").write_text(config)
    out = tmp_path / "out"
    rc, err = _main(capsys, "--out", out, "--config", tmp_path / "c.toml")
    assert rc == 2 and message in err and "\n" not in err and not out.exists(), err


def test_a_generation_that_scores_zero_everywhere_goes_on():
    # flat scores make ribs's CMA-ES restart its emitters from an elite of the archive: there
    # must be one (an archive that admits only positive scores would be empty here)
    from swarmjoco.evolution.generation import Evaluation

    algo, st = _mae(mae_resamples=2)
    for _ in range(3):
        genes, st = algo.ask(st)
        n = len(genes)
        z = np.zeros((n, 12))
        ev = Evaluation(
            np.zeros(n), z.astype(int), np.zeros((n, 12, 3)), 0, 0.0, 0.0, [],
            env_fitness=np.zeros((n, 2)), first_leg=z.astype(int), cohesive_share=z,
            al_ahead=z,
        )  # fmt: skip
        st, extra = algo.tell(st, genes, np.zeros(n), ev)
        assert 0.0 <= genes.min() and genes.max() <= 1.0
    assert extra["emitter_restarts"] >= 1 and extra["archive_elites"] == 1

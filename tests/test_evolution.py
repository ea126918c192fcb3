"""Evolution: the GA's DEAP operators, determinism of every optimiser over workers, backends and
SIGKILL + resume, validation and its seeds, refusals."""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from deap import tools

from swarmjoco import cli
from swarmjoco import evolution as evo
from swarmjoco import task as tk
from swarmjoco.controllers import ctrnn

# validation every ~4,100 trial-cycles (about every other generation), 24 trials of 40 cycles
TINY_VALIDATION = dict(validation_interval=0.07, validation_repeats=1, validation_cycles=40)
TINY = dict(population=6, cycles=30, generations=3, seed=7, **TINY_VALIDATION)
CLI_VALIDATION = [
    "--validation-interval",
    "0.07",
    "--validation-repeats",
    "1",
    "--validation-cycles",
    "40",
]


def tiny(**kw) -> evo.Settings:
    return evo.build_settings(None, {**TINY, **kw})


def log_without_timing(run_dir: Path) -> list[dict]:
    lines = evo.read_log(Path(run_dir) / evo.LOG)
    out = []
    for d in lines:
        d = {k: v for k, v in d.items() if k not in evo.TIMING_KEYS}
        if "validation" in d:
            d["validation"] = {k: v for k, v in d["validation"].items() if k != "cpu_seconds"}
        out.append(d)
    return out


def _cma_distribution(opt) -> list | None:
    es = getattr(opt, "strategy", None)
    if es is None:
        return None
    return [es.mean.tolist(), float(es.sigma), np.asarray(es.C).tolist(), es.countiter]


def checkpoint_arrays(run_dir: Path) -> dict:
    st = evo.load_checkpoint(Path(run_dir) / evo.CHECKPOINT)
    opt = st.optimiser
    population, np_legacy, algo_meta, algo_arrays = opt.record()
    legacy = None if np_legacy is None else np_legacy["state"]["key"].tolist()
    return {
        "generation": st.generation,
        "population": population,
        "py": getattr(opt, "py_random", None),  # the GA's and NSGA-II's
        "rng": opt.rng,
        "legacy": legacy,
        "best": st.best_fitness,
        # pycma's pickle carries its timers: compare its distribution instead of its bytes
        "algo_meta": {k: v for k, v in algo_meta.items() if k != "cma_sha256"},
        "algo_arrays": {k: v.tolist() for k, v in algo_arrays.items() if k != "cma"},
        "cma": _cma_distribution(opt),
        "trial_cycles": st.trial_cycles,
        "champion": st.champion and {k: v for k, v in st.champion.items() if k != "cpu_seconds"},
    }


VALIDATION_FIELDS = ("validation", "validation_cpu_seconds")


def assert_same_evolution(a: Path, b: Path) -> None:
    """The same search (the validations, which never steer it, may differ)."""
    la, lb = log_without_timing(a), log_without_timing(b)
    strip = [{k: v for k, v in d.items() if k not in VALIDATION_FIELDS} for d in la + lb]
    assert strip[: len(la)] == strip[len(la) :]
    ca, cb = checkpoint_arrays(a), checkpoint_arrays(b)
    np.testing.assert_array_equal(ca.pop("population"), cb.pop("population"))
    ca.pop("champion"), cb.pop("champion")
    assert ca == cb


def assert_same_run(a: Path, b: Path) -> None:
    assert log_without_timing(a) == log_without_timing(b)
    ca, cb = checkpoint_arrays(a), checkpoint_arrays(b)
    np.testing.assert_array_equal(ca.pop("population"), cb.pop("population"))
    assert ca == cb
    ga, ma = ctrnn.load_genotype(Path(a) / evo.BEST)
    gb, mb = ctrnn.load_genotype(Path(b) / evo.BEST)
    np.testing.assert_array_equal(ga, gb)
    assert (ma["fitness"], ma["generation"]) == (mb["fitness"], mb["generation"])
    if (Path(a) / evo.CHAMPION).exists() or (Path(b) / evo.CHAMPION).exists():
        ga, ma = ctrnn.load_genotype(Path(a) / evo.CHAMPION)
        gb, mb = ctrnn.load_genotype(Path(b) / evo.CHAMPION)
        np.testing.assert_array_equal(ga, gb)
        assert ma["validation"] == mb["validation"]


# ----------------------------------------------------------------------------------------------
# Operators
def _population(n, rng, fitness=None):
    genes = rng.uniform(size=(n, ctrnn.N_GENES))
    fit = rng.uniform(0, 10, size=n) if fitness is None else np.asarray(fitness, dtype=float)
    return genes, fit


class _Holder:
    def __init__(self, seed):
        self.py_random = random.Random(seed).getstate()


def _breed(genes, fit, params, seed=0):
    holder = _Holder(seed)
    with evo.python_random(holder):
        return evo.breed(evo.make_toolbox(params), genes, fit, params)


def test_toolbox_is_deaps_operators_with_spec_parameters():
    p = evo.EvolutionParams()
    assert (p.population, p.elitism, p.crossover, p.trials) == (80, 3, 0.3, 12)
    tb = evo.make_toolbox(p)
    assert tb.mate.func is tools.cxOnePoint
    assert tb.elite.func is tools.selBest
    assert tb.mutate.func.__wrapped__ is tools.mutGaussian
    assert tb.mutate.keywords == {"mu": 0.0, "sigma": 0.1, "indpb": 0.15}
    assert tb.select.func is evo.select_roulette


def test_elite_survives_unchanged_and_genes_stay_in_unit_interval():
    rng = np.random.default_rng(1)
    p = evo.EvolutionParams(mutation_sigma=3.0)  # huge steps: clipping must act
    genes, fit = _population(80, rng)
    new = _breed(genes, fit, p)
    assert new.shape == (80, ctrnn.N_GENES)
    top = np.argsort(-fit, kind="stable")[:3]
    np.testing.assert_array_equal(new[:3], genes[top])
    assert new.min() >= 0.0 and new.max() <= 1.0
    assert np.any(new[3:] == 0.0) and np.any(new[3:] == 1.0)


def test_mutation_rate_is_per_gene_probability():
    p = evo.EvolutionParams(population=1000, elitism=0, crossover=0.0)
    genes = np.full((1000, ctrnn.N_GENES), 0.5)
    new = _breed(genes, np.ones(1000), p, seed=3)
    rate = np.mean(new != 0.5)
    assert abs(rate - 0.15) < 0.01
    steps = (new - 0.5)[new != 0.5]
    assert abs(np.std(steps) - 0.1) < 0.01  # sigma 0.1 (rarely clipped from 0.5)


def test_crossover_rate_is_per_pair_probability():
    n = 2000
    p = evo.EvolutionParams(population=n, elitism=0, mutation_indpb=0.0)
    genes = np.repeat(np.arange(n, dtype=float)[:, None] / n, ctrnn.N_GENES, axis=1)
    new = _breed(genes, np.ones(n), p, seed=4)
    mixed = np.array([len(set(row)) > 1 for row in new])
    # both children of a crossed pair are mixed (one-point, cut in 1..83)
    assert abs(mixed.mean() - 0.3) < 0.04
    pairs = mixed[: n // 2 * 2].reshape(-1, 2)
    assert np.all(pairs[:, 0] == pairs[:, 1])


def test_roulette_is_fitness_proportional_and_uniform_when_all_zero():
    from deap import creator

    holder = _Holder(5)
    pop = [creator.SwarmjocoGenotype([float(i)] * 3) for i in range(4)]
    for ind, f in zip(pop, [0.0, 1.0, 3.0, 0.0], strict=True):
        ind.fitness.values = (f,)
    with evo.python_random(holder):
        chosen = evo.select_roulette(pop, 4000)
    counts = np.bincount([int(ind[0]) for ind in chosen], minlength=4)
    assert counts[0] == counts[3] == 0
    assert abs(counts[2] / 4000 - 0.75) < 0.03
    for ind in pop:
        ind.fitness.values = (0.0,)
    with evo.python_random(holder):
        chosen = evo.select_roulette(pop, 4000)
    assert len(chosen) == 4000
    counts = np.bincount([int(ind[0]) for ind in chosen], minlength=4)
    assert np.all(np.abs(counts / 4000 - 0.25) < 0.03)


def test_trial_seeds_per_generation():
    a = evo.trial_seeds(3, 0, 12)
    assert len(a) == 12 == len(set(a))
    assert a == evo.trial_seeds(3, 0, 12)
    assert a != evo.trial_seeds(3, 1, 12) and a != evo.trial_seeds(4, 0, 12)


# ----------------------------------------------------------------------------------------------
# Runs, outputs, determinism
def test_outputs_and_caller_random_state_untouched(tmp_path):
    random.seed(11)
    np.random.seed(11)  # noqa: NPY002 - checking that evolution leaves the globals alone
    py0, np0 = random.getstate(), np.random.get_state(legacy=False)  # noqa: NPY002
    res = evo.evolve(tmp_path, tiny(runs=2), progress=False, command="test")
    assert random.getstate() == py0
    legacy = np.random.get_state(legacy=False)  # noqa: NPY002
    assert np.array_equal(legacy["state"]["key"], np0["state"]["key"])
    assert [r.seed for r in res] == [7, 8] and all(r.generations == 3 for r in res)
    lines = evo.read_log(tmp_path / "run-00" / evo.LOG)
    assert [d["generation"] for d in lines] == [0, 1, 2]
    for d in lines:
        assert {
            "best",
            "mean",
            "std",
            "min",
            "elapsed_seconds",
            "cpu_seconds",
            "genes",
            "seeds",
        } <= set(d)
        assert d["best"] >= d["mean"] >= d["min"] >= 0 and len(d["genes"]) == ctrnn.N_GENES
    assert lines[0]["cpu_seconds"] > 0 and lines[2]["cpu_seconds"] > lines[0]["cpu_seconds"]
    genes, meta = ctrnn.load_genotype(tmp_path / "run-00" / evo.BEST)
    best = max(lines, key=lambda d: d["best"])
    assert meta["fitness"] == best["best"] and meta["generation"] == best["generation"]
    assert genes.tolist() == best["genes"]
    assert meta["seed"] == 7 and meta["command"] == "test" and meta["trial_seeds"] == best["seeds"]
    assert meta["config"]["population"] == 6 and meta["config"]["task"]["cycles"] == 30
    for png in (
        tmp_path / "run-00" / evo.PLOT,
        tmp_path / "run-01" / evo.PLOT,
        tmp_path / evo.PLOT,
    ):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # different seeds, different runs
    assert log_without_timing(tmp_path / "run-00") != log_without_timing(tmp_path / "run-01")


def test_same_seed_same_log_with_1_and_2_workers(tmp_path):
    s = tiny()
    evo.evolve(tmp_path / "one", s, progress=False)
    with evo.evaluation_map(workers=2) as m:
        assert isinstance(m, evo.ProcessMap)
        evo.evolve(tmp_path / "two", s, map=m, progress=False)
    assert_same_run(tmp_path / "one" / "run-00", tmp_path / "two" / "run-00")


def test_cpu_seconds_stops_and_extending_generations_resumes(tmp_path):
    res = evo.evolve(tmp_path, tiny(generations=None, cpu_seconds=1e-6), progress=False)
    assert res[0].generations == 1 and res[0].stopped == "cpu_seconds"
    res = evo.evolve(tmp_path, tiny(generations=3), progress=False)
    assert res[0].generations == 3
    evo.evolve(tmp_path / "ref", tiny(generations=3), progress=False)
    # the search is the same; the first session's end added a validation the other run lacks
    assert_same_evolution(tmp_path / "run-00", tmp_path / "ref" / "run-00")
    before = {p.name: p.read_bytes() for p in (tmp_path / "run-00").iterdir()}
    again = evo.evolve(tmp_path, tiny(generations=2), progress=False)
    assert again[0].stopped == "already complete" and again[0].generations == 3
    # a complete run's files stay untouched (best.json and champion.json keep generations 3)
    assert {p.name: p.read_bytes() for p in (tmp_path / "run-00").iterdir()} == before
    assert ctrnn.load_genotype(tmp_path / "run-00" / evo.BEST)[1]["config"]["generations"] == 3


def test_torn_log_and_stale_best_are_repaired_on_resume(tmp_path):
    evo.evolve(tmp_path / "ref", tiny(generations=4), progress=False)
    evo.evolve(tmp_path / "cut", tiny(generations=2), progress=False)
    run = tmp_path / "cut" / "run-00"
    # as if killed after logging generation 2 (and writing best.json) but before its checkpoint
    ref_lines = (tmp_path / "ref" / "run-00" / evo.LOG).read_bytes().split(b"\n")
    with open(run / evo.LOG, "ab") as fh:
        fh.write(ref_lines[2] + b"\n" + ref_lines[3][:25])
    ctrnn.save_genotype(run / evo.BEST, np.zeros(ctrnn.N_GENES), fitness=1e9)
    (run / ".checkpoint.npz.abc.tmp").write_bytes(b"half")
    evo.evolve(tmp_path / "cut", tiny(generations=4), progress=False)
    assert not (run / ".checkpoint.npz.abc.tmp").exists()
    assert_same_run(run, tmp_path / "ref" / "run-00")


def test_a_finished_runs_compressed_log_is_written_back_plain_when_it_goes_on(tmp_path):
    # results/ keeps a finished run lean (docs/repository.md): evolution.jsonl.gz, and the
    # checkpoint's members deflated. Complete, it stays as it is; extended, it goes on.
    evo.evolve(tmp_path / "ref", tiny(generations=4), progress=False)
    evo.evolve(tmp_path / "lean", tiny(generations=2), progress=False)
    run = tmp_path / "lean" / "run-00"
    log, packed = run / evo.LOG, run / (evo.LOG + ".gz")
    packed.write_bytes(gzip.compress(log.read_bytes()))
    log.unlink()
    ckpt = run / evo.CHECKPOINT
    with zipfile.ZipFile(ckpt) as z:
        members = [(m, z.read(m)) for m in z.infolist()]
    with zipfile.ZipFile(ckpt, "w") as z:
        for m, data in members:
            z.writestr(zipfile.ZipInfo(m.filename, m.date_time), data, zipfile.ZIP_DEFLATED)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert evo.evolve(tmp_path / "lean", tiny(generations=2), progress=False)[0].stopped == (
        "already complete"
    )
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    evo.evolve(tmp_path / "lean", tiny(generations=4), progress=False)
    assert log.is_file() and not packed.exists()
    assert_same_run(run, tmp_path / "ref" / "run-00")


@pytest.mark.parametrize("algorithm", ["cmaes", "openai-es"])
def test_optimiser_genes_in_bounds_and_resume_identical(tmp_path, algorithm):
    s2, s4 = tiny(algorithm=algorithm, generations=2), tiny(algorithm=algorithm, generations=4)
    evo.evolve(tmp_path / "a", s2, progress=False)
    evo.evolve(tmp_path / "a", s4, progress=False)
    evo.evolve(tmp_path / "b", s4, progress=False)
    assert_same_evolution(tmp_path / "a" / "run-00", tmp_path / "b" / "run-00")
    lines = evo.read_log(tmp_path / "a" / "run-00" / evo.LOG)
    assert all(0.0 <= g <= 1.0 for d in lines for g in d["genes"])
    st = evo.load_checkpoint(tmp_path / "a" / "run-00" / evo.CHECKPOINT)
    assert st.evaluated.min() >= 0 and st.evaluated.max() <= 1
    assert st.evaluated.shape == (6, 84)  # TINY population
    if algorithm == "cmaes":
        assert all(d["sigma"] > 0 and d["popsize"] == 6 for d in lines)
    else:
        c = st.optimiser.centre
        assert c.min() >= 0 and c.max() <= 1 and st.optimiser.adam_steps == 4


@pytest.mark.parametrize("algorithm", ["cmaes", "openai-es"])
def test_optimiser_same_log_with_1_and_2_workers(tmp_path, algorithm):
    s = tiny(algorithm=algorithm)
    evo.evolve(tmp_path / "one", s, progress=False)
    with evo.evaluation_map(workers=2) as m:
        evo.evolve(tmp_path / "two", s, map=m, progress=False)
    assert_same_run(tmp_path / "one" / "run-00", tmp_path / "two" / "run-00")


# ----------------------------------------------------------------------------------------------
# Dask
@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


class KillingDaskMap(evo.DaskMap):
    """Kills the process of a worker that is running a task of the `kill_at`-th map call."""

    def __init__(self, client, kill_at):
        super().__init__(client)
        self.calls, self.kill_at, self.killed = 0, kill_at, None

    def __call__(self, fn, *iterables):
        self.calls += 1
        futures = self.client.map(fn, *iterables, pure=False)
        # from the kill_at-th call on, until a kill: a call whose tasks all end before one is
        # seen computing (e.g. a short validation) passes the kill on to the next call
        if self.calls >= self.kill_at and self.killed is None:
            deadline = time.monotonic() + 30
            time.sleep(0.05)  # let the tasks start computing
            busy = []
            while not busy and time.monotonic() < deadline:
                if all(f.done() for f in futures):
                    break
                pending = {f.key for f in futures if f.status == "pending"}
                busy = [w for w, keys in self.client.processing().items() if pending & set(keys)]
                time.sleep(0.01)
            if busy:  # a worker is computing a task whose result is not back yet
                pid = self.client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                self.killed = pid
        try:
            return self.client.gather(futures)
        finally:
            self.client.cancel(futures)


def test_dask_local_cluster_gives_the_same_log(tmp_path, dask_client):
    s = tiny()
    evo.evolve(tmp_path / "serial", s, progress=False)
    m = evo.DaskMap(dask_client)
    assert m.parallelism == 2
    evo.evolve(tmp_path / "dask", s, map=m, progress=False)
    assert_same_run(tmp_path / "serial" / "run-00", tmp_path / "dask" / "run-00")


@pytest.mark.slow
def test_dask_worker_killed_mid_generation_changes_nothing(tmp_path, dask_client):
    s = tiny(cycles=1500)  # tasks of ~1 s, so that one is running when the worker dies
    evo.evolve(tmp_path / "serial", s, progress=False)
    m = KillingDaskMap(dask_client, kill_at=2)
    res = evo.evolve(tmp_path / "dask", s, map=m, progress=False)
    assert m.killed is not None, "no task was running to kill"
    assert res[0].generations == 3
    assert m.killed not in dask_client.run(os.getpid).values()  # it really died
    assert_same_run(tmp_path / "serial" / "run-00", tmp_path / "dask" / "run-00")
    dask_client.wait_for_workers(2, timeout=60)  # the nanny restarts the dead worker


# ----------------------------------------------------------------------------------------------
# SIGKILL at any instant, through the command line
def _cli(out: Path, generations: int, algorithm: str = "ga") -> list[str]:
    args = [
        "--out",
        str(out),
        "--algorithm",
        algorithm,
        "--population",
        "6",
        "--cycles",
        "60",
        "--generations",
        str(generations),
        *CLI_VALIDATION,
    ]
    return [
        sys.executable,
        "-m",
        "swarmjoco",
        "evolve",
        *args,
        "--seed",
        "3",
        "--workers",
        "1",
        "--quiet",
    ]


def _generation(run: Path) -> int:
    try:
        return evo.load_checkpoint(run / evo.CHECKPOINT).generation
    except (evo.EvolutionError, FileNotFoundError):
        return -1


def _kill_when(cmd, run: Path, generation: int) -> int:
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while _generation(run) < generation and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert proc.poll() is None, "the run ended before it could be killed"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return _generation(run)


# A kill at any instant leaves files a resume repairs: that is the files' business, the same for
# every optimiser. Each kind of optimiser state is killed here once: DEAP's (the GA; NSGA-II's is
# the same kind), pycma's pickled CMA-ES (test_quality_diversity: pyribs' CMA-MAE); OpenAI-ES's
# arrays and every optimiser's state round trip are tested in process (test_checkpoint_data).
@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["ga", "cmaes"])
def test_sigkill_twice_then_resume_equals_uninterrupted(tmp_path, algorithm):
    n = 8
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    subprocess.run(_cli(ref, n, algorithm), check=True, capture_output=True)
    run = cut / "run-00"
    g1 = _kill_when(_cli(cut, n, algorithm), run, 1)
    g2 = _kill_when(_cli(cut, n, algorithm), run, g1 + 2)
    assert 1 <= g1 < g2 < n
    subprocess.run(_cli(cut, n, algorithm), check=True, capture_output=True)
    assert_same_run(ref / "run-00", run)
    assert any("validation" in d for d in evo.read_log(run / evo.LOG))


# ----------------------------------------------------------------------------------------------
# Bad input: refused before any work, one line, exit 2, nothing overwritten
def _main(capsys, *argv) -> tuple[int, str]:
    rc = cli.main(["evolve", *map(str, argv), "--quiet", "--validation-interval", "0"])
    err = capsys.readouterr().err.strip()
    return rc, err


@pytest.mark.parametrize(
    "flags, config, message",
    [
        (["--population", "1"], None, "population"),
        (["--generations", "0"], None, "generations"),
        (["--cpu-seconds", "-5"], None, "--cpu-seconds"),  # the flag typed, not the field
        (["--workers", "0"], None, "workers"),
        (["--cycles", "0"], None, "cycles"),
        (["--seed", "-1"], None, "seed"),
        ([], "populaton = 8\n", "unknown key 'populaton'"),
        ([], "[task]\ncycels = 8\n", "unknown key 'cycels' in [task]"),
        ([], "crossover = 1.5\n", "crossover"),
        ([], "population = 4\nelitism = 4\n", "elitism"),
        ([], "trials = 5\n", "trials"),
        ([], "mutation_sigma = 'big'\n", "mutation_sigma"),
        ([], "[task]\nmode = 'postevaluation'\n", "task.mode"),
        ([], "[task]\nnoise_mode = 'loud'\n", "noise_mode"),
        ([], "[task]\nnoise = 'yes'\n", "task.noise"),
        ([], "population = [\n", "not valid TOML"),
    ],
)
def test_bad_parameters_are_refused_before_any_work(tmp_path, capsys, flags, config, message):
    out = tmp_path / "out"
    extra = []
    if config is not None:
        (tmp_path / "c.toml").write_text(config)
        extra = ["--config", tmp_path / "c.toml"]
    rc, err = _main(capsys, "--out", out, *flags, *extra)
    assert rc == 2 and message in err and err.startswith("swarmjoco evolve: error:")
    assert "\n" not in err
    assert not out.exists()


def test_config_file_sets_parameters_and_flags_override(tmp_path):
    (tmp_path / "c.toml").write_text(
        "population = 8\ngenerations = 9\nseed = 4\n[task]\ncycles = 20\n"
    )
    s = evo.build_settings(tmp_path / "c.toml", {"generations": 2})
    assert (s.params.population, s.generations, s.seed, s.params.task.cycles) == (8, 2, 4, 20)
    assert evo.build_settings(None, {"cpu_seconds": 10}).generations is None
    assert evo.build_settings(None, {}).generations == evo.DEFAULT_GENERATIONS


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_other_parameters_corrupt_or_foreign_checkpoints_are_refused(tmp_path, capsys):
    out = tmp_path / "out"
    base = [
        "--out",
        out,
        "--population",
        "6",
        "--cycles",
        "30",
        "--generations",
        "2",
        "--workers",
        "1",
    ]
    assert _main(capsys, *base)[0] == 0
    run = out / "run-00"
    before = _snapshot(run)
    rc, err = _main(capsys, *base[:-4], "--generations", "2", "--workers", "1", "--seed", "1")
    assert rc == 2 and "other parameters" in err and "seed: 0 there, 1 here" in err
    rc, err = _main(capsys, *base, "--algorithm", "cmaes")
    assert rc == 2 and "algorithm" in err
    assert _snapshot(run) == before

    # a log that is not this run's
    log = (run / evo.LOG).read_bytes()
    (run / evo.LOG).write_bytes(log.replace(b'"generation": 1', b'"generation": 5'))
    rc, err = _main(capsys, *base)
    assert rc == 2 and "does not match the checkpoint" in err
    (run / evo.LOG).write_bytes(log)

    ckpt = run / evo.CHECKPOINT
    good = ckpt.read_bytes()
    for bad, message in [
        (good[: len(good) // 2], "corrupt"),
        (b"not a zip file at all", "corrupt"),
        (good[:200] + bytes(b ^ 0xFF for b in good[200:260]) + good[260:], "corrupt"),
    ]:
        ckpt.write_bytes(bad)
        rc, err = _main(capsys, *base)
        assert rc == 2 and message in err and "left untouched" in err, err
        assert ckpt.read_bytes() == bad
    np.savez(ckpt.with_suffix(".tmp.npz"), meta=np.array(json.dumps({"format": "other"})))
    ckpt.with_suffix(".tmp.npz").replace(ckpt)
    foreign = ckpt.read_bytes()
    rc, err = _main(capsys, *base)
    assert rc == 2 and "not a swarmjoco evolution checkpoint" in err
    assert ckpt.read_bytes() == foreign


def test_folder_without_checkpoint_is_refused_and_no_run_starts(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "run-01").mkdir(parents=True)
    (out / "run-01" / "notes.txt").write_text("mine")
    rc, err = _main(capsys, "--out", out, "--runs", "2", "--population", "6", "--cycles", "30")
    assert rc == 2 and "no checkpoint.npz" in err
    assert not (out / "run-00").exists()
    (tmp_path / "file").write_text("x")
    rc, err = _main(capsys, "--out", tmp_path / "file", "--population", "6", "--cycles", "30")
    assert rc == 2 and "not a folder" in err


# ----------------------------------------------------------------------------------------------
# The optimisers' updates, by hand
def _es_state(centre: float, eps=None):
    from swarmjoco.evolution.checkpoint import OpenAIESState

    z = np.zeros(ctrnn.N_GENES)
    rng = np.random.default_rng(3).bit_generator.state
    c = np.full(ctrnn.N_GENES, centre)
    return OpenAIESState(rng=rng, centre=c, m=z.copy(), v=z.copy(), eps=eps)


def test_openai_es_first_adam_step_follows_the_centred_rank_gradient():
    from swarmjoco.evolution.optimisers.openai_es import OpenAIES

    algo = OpenAIES(evo.EvolutionParams(algorithm="openai-es", population=4, es_weight_decay=0))
    eps = np.random.default_rng(1).standard_normal((2, ctrnn.N_GENES))
    st = _es_state(0.5, eps)
    # fitness of +e0, -e0, +e1, -e1: ranks 3, 0, 1, 2 -> utilities 1/2, -1/2, -1/6, 1/6,
    # pair weights 1 and -1/3, gradient (e0 - e1 / 3) / 4; Adam's first step (m = 0.1 g,
    # v = 0.001 g^2, bias correction sqrt(0.001) / 0.1) is lr * sign(gradient) up to its epsilon
    st, _ = algo.tell(st, np.zeros((4, ctrnn.N_GENES)), np.array([4.0, 1.0, 2.0, 3.0]))
    grad = (eps[0] - eps[1] / 3.0) / 4.0
    step = 0.01 * np.sqrt(0.001) / 0.1 * (0.1 * grad) / (np.sqrt(0.001) * np.abs(grad) + 1e-8)
    np.testing.assert_allclose(st.centre, 0.5 + step, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.abs(step), 0.01, rtol=1e-3)
    assert st.adam_steps == 1 and st.eps is None and st.generation == 1


def test_openai_es_ties_give_no_gradient_and_weight_decay_pulls_to_the_middle():
    from swarmjoco.evolution.optimisers.openai_es import OpenAIES

    algo = OpenAIES(evo.EvolutionParams(algorithm="openai-es", population=4))
    st = _es_state(0.5, np.ones((2, ctrnn.N_GENES)))
    st, _ = algo.tell(st, np.zeros((4, ctrnn.N_GENES)), np.zeros(4))  # all tied: every weight 0
    np.testing.assert_array_equal(st.centre, np.full(ctrnn.N_GENES, 0.5))
    # g = 0.005 * (0.7 - 0.5): Adam's first step is about -lr
    st = _es_state(0.7, np.ones((2, ctrnn.N_GENES)))
    st, _ = algo.tell(st, np.zeros((4, ctrnn.N_GENES)), np.zeros(4))
    g = 0.005 * 0.2
    step = 0.01 * np.sqrt(0.001) / 0.1 * (0.1 * g) / (np.sqrt(0.001) * g + 1e-8)
    np.testing.assert_allclose(st.centre, 0.7 - step, rtol=0, atol=1e-15)
    assert abs(step - 0.01) < 1e-5


def test_openai_es_pairs_are_antithetic_about_the_centre():
    from swarmjoco.evolution.optimisers.openai_es import OpenAIES

    algo = OpenAIES(evo.EvolutionParams(algorithm="openai-es", population=6, es_sigma=0.02))
    genes, st = algo.ask(_es_state(0.5))
    np.testing.assert_allclose(genes[0::2] + genes[1::2], 1.0, atol=1e-15)
    np.testing.assert_allclose(genes[0::2] - 0.5, 0.02 * st.eps, atol=1e-15)


def test_cmaes_ipop_doubles_and_bipop_alternates_regimes():
    from swarmjoco.evolution.optimisers.cmaes import CMAES

    for mode, expected in (("ipop", [12, 24, 48]), ("bipop", [12, None, None])):
        algo = CMAES(evo.EvolutionParams(algorithm="cmaes", population=6, cmaes_restarts=mode))
        st = algo.init(seed=4)
        m = st.restarts
        sizes = []
        for _ in range(3):
            es = algo._restart(st)
            sizes.append(es.popsize)
            regime = "small" if m["regime"] == "small" else "large"
            m["evaluations"][regime] += 100 * es.popsize  # as if it ran 100 gens
        if mode == "ipop":
            assert sizes == expected and m["sigma0"] == 0.25
        else:
            # large (12), then small while it has used fewer evaluations than the large regime:
            # lambda_s = floor(6 * (12 / 12)^(u^2)) = 6, sigma_s = 0.25 * 10^(-2u) <= 0.25
            assert sizes[0] == 12 and sizes[1] == 6 and m["regime"] in ("small", "large")
            assert 0.0025 <= m["sigma0"] <= 0.25


def test_cmaes_default_population_is_pycmas():
    assert evo.EvolutionParams(algorithm="cmaes").population == 17  # 4 + floor(3 ln 84)
    assert evo.EvolutionParams(algorithm="ga").population == 80
    assert evo.EvolutionParams(algorithm="openai-es").population == 40


# ----------------------------------------------------------------------------------------------
# Validation
def test_validation_set_is_p1_to_p12_in_both_envs_with_seeds_evolution_never_uses():
    from swarmjoco import postevaluation as pe
    from swarmjoco.evolution import validation as vl

    trials = vl.validation_trials(4)
    assert len(trials) == 96
    assert [t.env for t in trials].count("L") == 48
    assert sorted({t.start for t in trials}) == list(range(12))
    seeds = {t.seed for t in trials}
    assert len(seeds) == 96
    assert seeds == {t.seed for t in vl.validation_trials(4, genotype=5)}  # fixed for everyone
    evolution = {
        s for run in range(10) for gen in range(1000) for s in evo.trial_seeds(run, gen, 12)
    }
    assert not seeds & evolution
    post = {
        pe.trial_seed(seed, gi, env, start, rep)
        for seed in range(3)
        for gi in range(3)
        for env in "LR"
        for start in range(12)
        for rep in range(100)
    }
    assert not seeds & post


def test_validation_interval_in_trial_cycles():
    from swarmjoco.evolution import validation as vl

    with pytest.raises(evo.EvolutionError, match="validation_interval"):
        evo.build_settings(None, {"validation_interval": -1})
    # 900 nominal CPU-seconds at 17 us per trial-cycle
    assert vl.interval_trial_cycles(evo.ValidationParams()) == round(900 / 17e-6)
    assert vl.interval_trial_cycles(evo.ValidationParams(interval=0)) == 0


def test_champion_is_best_in_the_worse_environment_then_by_fitness():
    from swarmjoco.evolution import validation as vl

    a = {"worse_success": 0.5, "mean_fitness": 10.0}
    b = {"worse_success": 0.4, "mean_fitness": 99.0}
    c = {"worse_success": 0.5, "mean_fitness": 12.0}
    assert max([a, b, c], key=vl.champion_key) is c


def test_a_postevaluated_champion_is_ranked_by_its_postevaluation():
    from swarmjoco.evolution import validation as vl

    # the campaign's case: validated at 43/48 in both, postevaluated at 1,013/1,200 in Env. L
    champion = {"generation": 63, "validation": {"worse_success": 43 / 48, "mean_fitness": 230.0}}
    assert vl.champion_bar(champion, {}) == (43 / 48, 230.0)
    assert vl.champion_bar(champion, {63: 1013 / 1200}) == (1013 / 1200, 230.0)
    # a candidate at 41/48 (85.4%) now replaces it; one at 40/48 (83.3%) does not
    bar = vl.champion_bar(champion, {63: 1013 / 1200})
    assert (41 / 48, 0.0) > bar > (40 / 48, 999.0)
    # a later champion, not postevaluated yet, validated at 42/48: the bar is its validation...
    later = {"generation": 90, "validation": {"worse_success": 42 / 48, "mean_fitness": 1.0}}
    assert vl.champion_bar(later, {63: 1013 / 1200}) == (42 / 48, 1.0)
    # ... postevaluated below generation 63 (80%): the bar stays at 63's 84.4%, not lower
    assert vl.champion_bar(later, {63: 1013 / 1200, 90: 0.8}) == (1013 / 1200, -np.inf)


def test_postevaluations_are_read_from_a_plans_folders(tmp_path):
    from swarmjoco.evolution import validation as vl

    assert vl.read_postevaluated(tmp_path / "none") == {}
    for gen, (left, right) in {63: (0.844, 0.852), 7: (0.1, 0.05)}.items():
        folder = tmp_path / f"gen-{gen:05d}"
        folder.mkdir()
        envs = {"L": {"success_rate": left}, "R": {"success_rate": right}}
        (folder / "postevaluation.json").write_text(json.dumps({"genotypes": [{"envs": envs}]}))
    (tmp_path / "gen-00099").mkdir()
    (tmp_path / "gen-00099" / "postevaluation.json").write_text('{"genotypes": [')  # torn
    (tmp_path / "notes").mkdir()
    assert vl.read_postevaluated(tmp_path) == {63: 0.844, 7: 0.05}


def test_a_run_keeps_a_champion_postevaluated_above_every_candidate(tmp_path):
    """No candidate of a 30-cycle run succeeds in validation (no trial reaches the light), so
    champions change on mean validated fitness alone; once its champion's postevaluation says
    50%, none can replace it."""
    out = tmp_path / "run"
    evo.evolve(out, tiny(generations=2), progress=False)
    first = ctrnn.load_genotype(out / "run-00" / evo.CHAMPION)[1]["generation"]
    evo.evolve(tmp_path / "control", tiny(generations=12), progress=False)
    control = evo.read_log(tmp_path / "control" / "run-00" / evo.LOG)
    later = {p["champion"]["generation"] for p in evo.validation_points(control[2:])}
    assert later - {first}  # without the postevaluation, a later candidate takes over
    folder = out / evo.POSTEVALUATIONS / f"gen-{first:05d}"
    folder.mkdir(parents=True)
    envs = {"L": {"success_rate": 0.5}, "R": {"success_rate": 0.55}}
    (folder / "postevaluation.json").write_text(json.dumps({"genotypes": [{"envs": envs}]}))
    evo.evolve(out, tiny(generations=12), progress=False)
    log = evo.read_log(out / "run-00" / evo.LOG)
    assert {p["champion"]["generation"] for p in evo.validation_points(log[2:])} == {first}
    validated = [d["validation"] for d in log[2:] if "validation" in d]
    assert validated and all(v["postevaluated"] == {str(first): 0.5} for v in validated)
    assert ctrnn.load_genotype(out / "run-00" / evo.CHAMPION)[1]["generation"] == first
    # evolution itself is the control's, generation for generation
    strip = lambda d: {k: v for k, v in d.items() if k != "validation"}  # noqa: E731
    assert [strip(d) for d in log_without_timing(out / "run-00")] == [
        strip(d) for d in log_without_timing(tmp_path / "control" / "run-00")
    ]


def test_run_logs_costs_markers_and_champion(tmp_path):
    res = evo.evolve(tmp_path, tiny(generations=4), progress=False)
    lines = evo.read_log(tmp_path / "run-00" / evo.LOG)
    cycles = [d["trial_cycles"] for d in lines]
    steps = np.diff([0] + cycles)
    assert np.all((steps > 0) & (steps <= 6 * 12 * 30))  # at most population x 12 x 30 cycles
    for d in lines:
        eta = d["best_eta_emitted"]
        assert 0 <= eta["IR"] <= 1 and 0 <= eta["AL"] <= 1
        assert sum(d["best_ends"].values()) == 12
        assert d["evaluation_cpu_seconds"] > 0
    validated = [d for d in lines if "validation" in d]
    assert validated and validated[-1]["generation"] == 3  # the end is always validated
    for d in validated:
        assert [c["label"] for c in d["validation"]["candidates"]] == ["top1", "top2", "top3"]
        assert all(c["trials"] == 24 for c in d["validation"]["candidates"])
    genes, meta = ctrnn.load_genotype(tmp_path / "run-00" / evo.CHAMPION)
    best = max(
        (c for d in validated for c in d["validation"]["candidates"]),
        key=lambda c: (c["worse_success"], c["mean_fitness"]),
    )
    assert meta["validation"] == best and res[0].champion == best
    assert lines[-1]["validation_cpu_seconds"] > 0


@pytest.mark.parametrize(
    "config, message",
    [
        ("algorithm = 'pso'\n", "algorithm"),
        ("algorithm = 'openai-es'\npopulation = 7\n", "even"),
        ("cmaes_restarts = 'often'\n", "cmaes_restarts"),
        ("cmaes_diagonal = 1\n", "cmaes_diagonal"),
        ("fitness_over_envs = 'min'\n", "fitness_over_envs"),
        ("cmaes_sigma = 0\n", "cmaes_sigma"),
        ("es_sigma = -0.1\n", "es_sigma"),
        ("es_learning_rate = 'fast'\n", "es_learning_rate"),
        ("validation_repeats = 0\n", "validation_repeats"),
        ("validation_cycles = 0\n", "validation_cycles"),
        ("cmaes_penalty = 10\n", "unknown key 'cmaes_penalty'"),
    ],
)
def test_bad_optimiser_configs_are_refused_with_one_line(tmp_path, capsys, config, message):
    (tmp_path / "c.toml").write_text(config)
    out = tmp_path / "out"
    rc, err = _main(capsys, "--out", out, "--config", tmp_path / "c.toml")
    assert rc == 2 and message in err and "\n" not in err and not out.exists()


def _ignore_sigint() -> None:  # what a shell does to a job started with `&`
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize(
    "stop, background",
    [(signal.SIGINT, False), (signal.SIGTERM, True)],
    ids=["ctrl-c", "kill-in-background"],
)
def test_ctrl_c_prints_the_command_that_resumes(tmp_path, stop, background):
    """Ctrl-C at the terminal, or `kill PID` of a run started with `nohup ... &`: both stop
    after the last completed generation and say how to resume."""
    out = tmp_path / "out"
    cmd = _cli(out, 100_000)  # never done before the signal, however slow this test's process
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ignore_sigint if background else None,
    )
    deadline = time.monotonic() + 300  # a loaded machine takes its time to start and import
    while _generation(out / "run-00") < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _generation(out / "run-00") >= 2, "generation 2 not reached before the deadline"
    # generation 1's plot was written before generation 2 began
    png = (out / "run-00" / evo.PLOT).read_bytes()
    proc.send_signal(stop)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "Resume with:" in err and f"swarmjoco evolve --out {out}" in err
    assert png[:4] == b"\x89PNG"  # fitness.png is rewritten every generation, not at the end


def test_a_four_robot_run_validates_on_its_own_team(tmp_path):
    settings = evo.build_settings(
        None, {**TINY, "generations": 2, "team": "IR,IR,IR,AL", "population": 4}
    )
    evo.evolve(tmp_path, settings, progress=False)
    lines = evo.read_log(tmp_path / "run-00" / evo.LOG)
    val = [d["validation"] for d in lines if "validation" in d][-1]
    # a team of 4 has P1..P16: 16 starts x 1 repeat x 2 environments
    assert all(c["trials"] == 32 for c in val["candidates"])
    _genes, meta = ctrnn.load_genotype(tmp_path / "run-00" / evo.CHAMPION)
    assert meta["validation_set"]["starts"] == "P1..P16"
    assert all(0 <= d["best_eta_emitted"]["AL"] <= 1 for d in lines)


def test_genotype_fitness_over_environments_by_hand():
    from swarmjoco.evolution.generation import genotype_fitness

    trials = [1.0, 2.0, 3.0, 10.0, 20.0, 30.0]  # Env. L first: means 2 and 20
    assert genotype_fitness(trials) == 11.0  # the paper's: (6 + 60) / 6
    assert genotype_fitness(trials, "worse") == 2.0
    assert genotype_fitness(trials[3:] + trials[:3], "worse") == 2.0  # whichever env is worse
    assert genotype_fitness([0.0, 0.0, 5.0, 7.0], "worse") == 0.0  # one turn only: nothing


def test_worse_environment_fitness_steers_the_run_and_is_its_own_setting(tmp_path):
    from swarmjoco.api import Evaluator
    from swarmjoco.evolution.compare import setting_of

    s = tiny(algorithm="cmaes", fitness_over_envs="worse", generations=2, validation_interval=0)
    evo.evolve(tmp_path, s, progress=False)
    lines = evo.read_log(tmp_path / "run-00" / evo.LOG)
    ev = Evaluator(seed=7, config={"cycles": 30})
    gaps = []
    for d in lines:  # the logged best is the lower of its two environments' means
        scores = ev.evaluate([d["genes"]], trial_seeds=d["seeds"])
        left, right = scores.trial_fitness[0, :6].mean(), scores.trial_fitness[0, 6:].mean()
        gaps.append(abs(left - right))
        assert d["best"] == pytest.approx(min(left, right), rel=1e-12)
        assert scores.fitness[0] == pytest.approx((left + right) / 2, rel=1e-12)
    assert min(gaps) > 0  # so the mean would not have passed
    identity = evo.load_checkpoint(tmp_path / "run-00" / evo.CHECKPOINT).identity
    assert identity["fitness_over_envs"] == "worse"
    assert setting_of(identity) == "cmaes (population=6, fitness_over_envs=worse, cycles=30)"
    # the paper's setting leaves the key out, so runs made before it existed still resume
    assert "fitness_over_envs" not in evo.EvolutionParams().identity(0)
    worse = Evaluator(seed=7, config={"cycles": 30}, fitness_over_envs="worse")
    d = lines[-1]
    assert worse.evaluate([d["genes"]], trial_seeds=d["seeds"]).fitness[0] == d["best"]


def _genotype_file(path: Path, value: float | None = None) -> np.ndarray:
    genes = np.linspace(0.0, 1.0, ctrnn.N_GENES) if value is None else np.full(ctrnn.N_GENES, value)
    ctrnn.save_genotype(path, genes)
    return genes


def test_initial_genotype_is_where_each_optimiser_starts(tmp_path):
    from swarmjoco.evolution.optimisers import CMAES, GeneticAlgorithm, OpenAIES
    from swarmjoco.evolution.optimisers.operators import mutants_of

    genes = _genotype_file(tmp_path / "g.json")
    start = tuple(genes)
    # the GA: the genotype first, then mutants of it; no mutation leaves 80 copies
    ga = GeneticAlgorithm(evo.EvolutionParams(initial_genotype=start))
    pop = ga.init(seed=3).population
    assert pop.shape == (80, ctrnn.N_GENES) and np.array_equal(pop[0], genes)
    moved = pop[1:] != genes
    assert 0.12 < moved.mean() < 0.18  # mutation_indpb 0.15 of 79 x 84 genes
    assert pop.min() >= 0.0 and pop.max() <= 1.0
    assert np.all(pop[1:][:, 0][moved[:, 0]] > 0.0)  # gene 0 is 0: a move is clipped up or stays
    still = mutants_of(genes, evo.EvolutionParams(mutation_indpb=0.0), np.random.default_rng(0))
    assert np.array_equal(still, np.tile(genes, (80, 1)))
    # CMA-ES: its first mean is the genotype exactly (pycma maps it through its bound transform)
    cm = CMAES(evo.EvolutionParams(algorithm="cmaes", cmaes_sigma=0.01, initial_genotype=start))
    st = cm.init(seed=3)
    assert np.abs(np.asarray(st.strategy.result.xfavorite) - genes).max() < 1e-15
    inner = (genes > 0.1) & (genes < 0.9)
    assert np.abs(cm.ask(st)[0][:, inner] - genes[inner]).max() < 0.06  # sigma 0.01, 6 sd
    # OpenAI-ES: its centre
    es = OpenAIES(evo.EvolutionParams(algorithm="openai-es", initial_genotype=start))
    st = es.init(seed=3)
    assert np.array_equal(st.centre, genes)
    pairs, _ = es.ask(st)
    assert np.allclose((pairs[0::2, inner] + pairs[1::2, inner]) / 2, genes[inner])


def test_initial_genotype_from_config_flag_and_plan_is_part_of_the_run(tmp_path, capsys):
    from swarmjoco.evolution.compare import setting_of
    from swarmjoco.plan import read_plan

    (tmp_path / "seeds").mkdir()
    genes = _genotype_file(tmp_path / "seeds" / "g.json")
    _genotype_file(tmp_path / "other.json", 0.5)
    # a config names the file relative to its own folder
    (tmp_path / "seeds" / "c.toml").write_text('algorithm = "cmaes"\ninitial_genotype = "g.json"\n')
    s = evo.build_settings(tmp_path / "seeds" / "c.toml")
    assert s.params.initial_genotype == tuple(genes)
    identity = s.params.identity(0)
    assert identity["initial_genotype"] == genes.tolist()
    assert "initial_genotype" not in evo.EvolutionParams().identity(0)  # earlier runs resume
    digest = hashlib.sha256(json.dumps(genes.tolist()).encode()).hexdigest()[:8]
    assert setting_of(identity) == f"cmaes (initial_genotype={digest})"
    # a plan names it relative to the plan's folder; the run's config.toml relative to its own
    plan = tmp_path / "plan.toml"
    plan.write_text(
        '[[run]]\nname = "a"\ncpu_hours = 1\nalgorithm = "cmaes"\n'
        'initial_genotype = "seeds/g.json"\n'
    )
    (run,) = read_plan(plan)
    assert run.config["initial_genotype"] == os.path.join("..", "seeds", "g.json")
    # the flag: relative to the working folder; a resume from another genotype is refused
    out = tmp_path / "out"
    base = [
        "--out",
        out,
        "--algorithm",
        "cmaes",
        "--population",
        "4",
        "--cycles",
        "20",
        "--generations",
        "1",
    ]
    rc, _ = _main(capsys, *base, "--initial-genotype", tmp_path / "seeds" / "g.json")
    assert rc == 0
    st = evo.load_checkpoint(out / "run-00" / evo.CHECKPOINT)
    assert st.identity["initial_genotype"] == genes.tolist()
    before = _snapshot(out / "run-00")
    rc, err = _main(capsys, *base, "--initial-genotype", tmp_path / "other.json")
    assert rc == 2 and "initial_genotype" in err and _snapshot(out / "run-00") == before


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "no such file"),
        ('{"genes": [0.5]}', "expected 84 genes"),
        ('{"genes": [' + ", ".join(["1.5"] * 84) + "]}", "outside [0, 1]"),
    ],
)
def test_a_bad_initial_genotype_is_refused_with_one_line(tmp_path, capsys, content, message):
    if content is not None:
        (tmp_path / "g.json").write_text(content)
    out = tmp_path / "out"
    rc, err = _main(capsys, "--out", out, "--initial-genotype", tmp_path / "g.json")
    assert rc == 2 and message in err and "initial_genotype" in err and "\n" not in err
    assert not out.exists()
    (tmp_path / "c.toml").write_text("initial_genotype = 3\n")
    rc, err = _main(capsys, "--out", out, "--config", tmp_path / "c.toml")
    assert rc == 2 and "initial_genotype must be a genotype file's path" in err


def test_every_task_config_field_is_a_task_key_of_the_config_and_of_the_overrides(tmp_path):
    from swarmjoco.commands.evolve import EPILOG
    from swarmjoco.evolution import params as pm

    # one list of [task] keys, TaskConfig's fields, none of them also a top-level key
    assert pm.TASK_KEYS == tuple(f.name for f in tk.task_fields())
    top = set(pm.PARAM_KEYS) | set(pm.SETTING_KEYS) | set(pm.VALIDATION_KEYS)
    assert not top & set(pm.TASK_KEYS)
    # a rules field and a world field, from the file and from the overrides
    (tmp_path / "c.toml").write_text("[task]\ndispersal = 'linear'\ncollisions_allowed = 2\n")
    task = evo.build_settings(tmp_path / "c.toml", {"start_radius": 0.15}).params.task
    assert (task.dispersal, task.collisions_allowed, task.start_radius) == ("linear", 2, 0.15)
    # a switch is TOML's true/false, not a number
    for key in ("noise", "early_end"):
        with pytest.raises(evo.EvolutionError, match=f"task.{key} must be true or false"):
            evo.build_settings(None, {key: 1})
    # `swarmjoco evolve --help` names every key, by group
    text = " ".join(EPILOG.split())
    for g_ in tk.TASK_GROUPS:
        keys = ", ".join(f.name for f in tk.task_fields(g_))
        assert f"{g_} ({keys})" in text

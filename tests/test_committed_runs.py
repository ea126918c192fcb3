"""Every committed run still resumes: each results/**/checkpoint.npz of the repository passes the
checks a resume makes (swarmjoco.evolution.run.RunFolder.prepare: the checkpoint reads, its
fingerprint is its identity's by the scheme that made it, the identity is that of the run's own
settings, the log agrees), and its optimiser's restored state asks the next generation. No trial
runs and nothing is written."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import evolution as evo
from swarmjoco.controllers import ctrnn

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = sorted((ROOT / "results").glob("**/checkpoint.npz"))


def run_settings(run_dir: Path, index: int) -> evo.Settings:
    """The settings of the command that made run `index` of its folder, as its best.json records
    them (Settings.to_dict, with the run's own seed): the command that resumes it gives these."""
    config = dict(json.loads((run_dir / evo.BEST).read_text())["config"])
    start = config.pop("initial_genotype", None)  # its genes (the command named their file)
    task = config.pop("task")
    config["seed"] -= index  # run k's seed is the command's seed + k
    s = evo.build_settings(None, {**config, **task})
    if start is not None:
        s = replace(s, params=replace(s.params, initial_genotype=tuple(start)))
    return s


def next_generation_size(st, params: evo.EvolutionParams) -> tuple[int, int]:
    """How many genotypes the restored optimiser must ask, at least and at most: the population
    (CMA-ES: the current restart's; CMA-MAE: the emitters' plus up to mae_resamples again)."""
    opt = st.optimiser
    if params.algorithm == "cmaes":
        n = int(opt.restarts["popsize"])
        return n, n
    if params.algorithm == "cma-mae":
        return params.population, params.population + params.mae_resamples
    return params.population, params.population


@pytest.mark.parametrize("ckpt", COMMITTED, ids=lambda p: str(p.parent.relative_to(ROOT)))
def test_every_committed_run_still_resumes(ckpt: Path):
    run_dir = ckpt.parent
    if not (run_dir / evo.BEST).exists():
        pytest.skip(f"{run_dir}: no generation yet, so no record of its settings")
    index = int(run_dir.name.removeprefix("run-"))
    settings = run_settings(run_dir, index)
    folder = evo.RunFolder(run_dir, index, settings, command="")
    folder.prepare()  # raises, saying why, where a resume would refuse the run
    st = folder.state
    assert st.generation >= 1 and len(st.history_best) == st.generation
    best = json.loads((run_dir / evo.BEST).read_text())
    # the checkpoint's fingerprint, recomputed by its version's function, is best.json's
    assert evo.fingerprint(st.identity, st.fingerprint_version) == best["fingerprint"]
    meta = evo.read_meta(ckpt)
    if meta["format_version"] == 2:  # written before versions were recorded: version 1's
        assert st.fingerprint_version == 1 and "fingerprint_version" not in meta
    # the restored state asks its next generation: genotypes in [0, 1], as many as it must
    algo = evo.make_algorithm(settings.params)
    genes, _ = algo.ask(st.optimiser)
    low, high = next_generation_size(st, settings.params)
    assert genes.shape[1] == ctrnn.N_GENES and low <= genes.shape[0] <= high
    assert genes.min() >= 0.0 and genes.max() <= 1.0
    # ... and the same again from the file: the checkpoint alone decides it
    again, _ = algo.ask(evo.load_checkpoint(ckpt).optimiser)
    np.testing.assert_array_equal(genes, again)

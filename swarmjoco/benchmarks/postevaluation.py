"""The cost of a postevaluation (scripts/bench_postevaluation.py, docs/performance.md): a small
one timed with every trial running all its cycles, extrapolated to the paper's 2 x 1,200 trials."""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from swarmjoco.controllers.ctrnn import N_GENES
from swarmjoco.engine import process_engine
from swarmjoco.geometry import ENVS
from swarmjoco.parallel import TrialJob, default_chunk_size, run_trial_jobs
from swarmjoco.seeds import postevaluation_seed as trial_seed
from swarmjoco.task import N_POSTEVALUATION_STARTS, POSTEVALUATION_CYCLES, TaskConfig
from swarmjoco.trials import Trial


def benchmark(
    genes: np.ndarray | None = None,
    trials_per_env: int = 48,
    cycles: int = 200,
    workers: int = 1,
    seed: int = 0,
    full_trials_per_env: int = 1200,
    full_cycles: int = POSTEVALUATION_CYCLES,
) -> dict[str, Any]:
    """Time a small postevaluation in which every trial runs all its cycles; extrapolate.

    Early ends are switched off, so the figure is the worst case (no trial ends before the
    last cycle); a real postevaluation with successes and collisions is faster.
    """
    if genes is None:
        genes = np.random.default_rng(seed).uniform(size=N_GENES)
    genes = np.atleast_2d(np.asarray(genes, dtype=float))
    config = TaskConfig(mode="postevaluation", cycles=cycles, early_end=False)
    starts = N_POSTEVALUATION_STARTS
    trials = [
        Trial(0, env, trial_seed(seed, 0, env, i % starts, i // starts), i % starts)
        for env in ENVS
        for i in range(trials_per_env)
    ]
    process_engine()  # build the scene outside the timing
    startup = 0.0
    if workers > 1:
        # a pool's start-up (spawning, importing MuJoCo, building the scene) costs seconds once
        # per run, not per trial-cycle: time it with 1-cycle trials and take it off
        one = TaskConfig(mode="postevaluation", cycles=1, early_end=False)
        t0 = time.perf_counter()
        run_trial_jobs(genes, [TrialJob(tuple(trials))], one, workers=workers)
        startup = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_trial_jobs(genes, [TrialJob(tuple(trials))], config, workers=workers)
    elapsed = time.perf_counter() - t0
    trial_cycles = len(trials) * cycles
    per = max(elapsed - startup, 1e-9) / trial_cycles
    full = 2 * full_trials_per_env * full_cycles
    return {
        "trials": len(trials),
        "cycles": cycles,
        "workers": workers,
        "chunk_size": default_chunk_size(len(trials), workers),
        "elapsed_s": elapsed,
        "pool_startup_s": startup,
        "us_per_trial_cycle": per * 1e6,
        "full_postevaluation": {"trials": 2 * full_trials_per_env, "cycles": full_cycles},
        "extrapolated_full_s": per * full,
        "extrapolated_full_min": per * full / 60.0,
        "cpu_count": os.cpu_count(),
        "ideal_full_min_on_all_cores": per * full / 60.0 * workers / (os.cpu_count() or 1),
        "note": (
            "all trials run every cycle (early_end off), so an upper bound; us_per_trial_cycle "
            "is wall time over trial-cycles (with workers > 1, after the pool start-up); the "
            "all-cores figure assumes linear scaling"
        ),
    }

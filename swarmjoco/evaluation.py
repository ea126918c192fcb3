"""Evaluate one genotype on a set of trials and summarise the outcome (`swarmjoco evaluate`)."""

from __future__ import annotations

import numpy as np

from swarmjoco import __version__
from swarmjoco import engine as en
from swarmjoco import task as tk


def trial_seeds(seed: int, n: int) -> list[int]:
    """n trial seeds derived from one seed (SeedSequence: independent, reproducible streams)."""
    return [int(s) for s in np.random.SeedSequence(int(seed)).generate_state(n)]


def evaluation_trials(
    n_trials: int, seed: int, env: str = "both", start: int | None = None
) -> list:
    """Trials for one genotype: with env 'both' the first half in Env. L, the rest in Env. R."""
    if n_trials < 1:
        raise ValueError(f"--trials must be at least 1, not {n_trials}")
    if env not in ("L", "R", "both"):
        raise ValueError(f"--env must be L, R or both, not {env!r}")
    seeds = trial_seeds(seed, n_trials)
    envs = (
        ["L" if j < n_trials // 2 or n_trials == 1 else "R" for j in range(n_trials)]
        if env == "both"
        else [env] * n_trials
    )
    return [en.Trial(0, e, s, start) for e, s in zip(envs, seeds, strict=True)]


def evaluate_genotype(
    genes: np.ndarray,
    n_trials: int = 12,
    seed: int = 0,
    env: str = "both",
    config: tk.TaskConfig = tk.EVOLUTION,
    start: int | None = None,
) -> dict:
    """Run the trials and return a JSON-able summary with every trial's result and the mean."""
    trials = evaluation_trials(n_trials, seed, env, start)
    results = en.Engine().run(np.asarray(genes)[None], trials, config)
    records = []
    for i, trial in enumerate(trials):
        rec = {"trial": i, "env": trial.env, "seed": trial.seed}
        rec.update(results.record(i))
        records.append(rec)
    return {
        "version": __version__,
        "config": config.to_dict(),
        "seed": seed,
        "trials": records,
        "mean_fitness": float(np.mean(results.fitness)),
        "mean_fitness_by_env": {
            e: float(np.mean(results.fitness[[t.env == e for t in trials]]))
            for e in ("L", "R")
            if any(t.env == e for t in trials)
        },
    }

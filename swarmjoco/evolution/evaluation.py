"""A generation's evaluation: a population on the generation's trials, its fitness and costs.

`evaluate_chunk` is the module-level task a map (this process, a process pool, a Dask cluster)
runs on a slice of the population; a genotype's fitness is the mean of its trials (or, with
`over_envs="worse"`, the lower of its Env. L and Env. R means) computed with `math.fsum`, so it
is the same number whatever the slice it was evaluated in.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmjoco import engine
from swarmjoco import task as tk
from swarmjoco.evolution.params import FITNESS_OVER_ENVS, EvolutionError, check_choice

END_KEYS = {tk.LIGHT: "light", tk.LOST: "lost", tk.COLLISIONS: "collisions", tk.TIME: "time"}


def genotype_fitness(trial_fitness: Sequence[float], over_envs: str = "mean") -> float:
    """A genotype's fitness from its trials' (the first half in Env. L, engine.genotype_trials):
    "mean", the paper's, over all of them; "worse", the lower of the two environments' means.
    fsum: a genotype's fitness is the same number whatever chunk it was evaluated in."""
    k = len(trial_fitness)
    if check_choice("fitness_over_envs", over_envs, FITNESS_OVER_ENVS) == "mean":
        return math.fsum(trial_fitness) / k
    half = k // 2
    left = math.fsum(trial_fitness[:half]) / half
    right = math.fsum(trial_fitness[half:]) / (k - half)
    return min(left, right)


def evaluate_chunk(
    genes: np.ndarray, seeds: Sequence[int], config: tk.TaskConfig, over_envs: str = "mean"
) -> dict:
    """Fitness (genotype_fitness over the trials of `seeds`) of each row of `genes`, with its cost.

    Returns {"fitness": (n,), "end": (n, k) end codes, "eta": (n, k, 3) mean emitted eta,
    "trial_cycles": cycles simulated, "cpu": CPU seconds of this thread, "wall": seconds}.
    """
    cpu0, wall0 = time.thread_time(), time.perf_counter()
    genes = np.asarray(genes, dtype=float)
    k = len(seeds)
    res = engine.run_trials(genes, engine.genotype_trials(len(genes), seeds), config)
    fit = np.array([genotype_fitness(row, over_envs) for row in res.fitness.reshape(len(genes), k)])
    return {
        "fitness": fit,
        "end": res.end.reshape(len(genes), k),
        "eta": res.eta_emitted_mean.reshape(len(genes), k, -1),
        "trial_cycles": int(np.sum(res.cycles)),
        "cpu": time.thread_time() - cpu0,
        "wall": time.perf_counter() - wall0,
    }


@dataclass
class Evaluation:
    fitness: np.ndarray
    end: np.ndarray  # (n, k)
    eta: np.ndarray  # (n, k, 3)
    trial_cycles: int
    cpu: float  # summed over tasks
    wall: float  # seconds in the map call
    task_wall: list[float]  # seconds inside each task


def evaluate(
    genes: np.ndarray,
    seeds: Sequence[int],
    config: tk.TaskConfig,
    map_fn=map,
    chunks=1,
    over_envs: str = "mean",
) -> Evaluation:
    """Evaluate a population in `chunks` pieces with `map_fn(evaluate_chunk, ...)`."""
    parts = np.array_split(np.asarray(genes, dtype=float), max(1, min(int(chunks), len(genes))))
    n = len(parts)
    t0 = time.perf_counter()
    out = list(map_fn(evaluate_chunk, parts, [list(seeds)] * n, [config] * n, [over_envs] * n))
    wall = time.perf_counter() - t0
    fitness = np.concatenate([o["fitness"] for o in out])
    if fitness.shape != (len(genes),) or not np.all(np.isfinite(fitness)):
        raise EvolutionError(f"evaluation returned unusable fitness values {fitness!r}")
    return Evaluation(
        fitness,
        np.concatenate([o["end"] for o in out]),
        np.concatenate([o["eta"] for o in out]),
        int(sum(o["trial_cycles"] for o in out)),
        float(sum(o["cpu"] for o in out)),
        wall,
        [o["wall"] for o in out],
    )


def behaviour(ev: Evaluation, i: int, layout=None) -> dict:
    """Genotype i's signalling and end causes over its trials (the log's behaviour markers)."""
    from swarmjoco.evolution.validation import mean_eta_by_kind

    return {
        "best_eta_emitted": mean_eta_by_kind(ev.eta[i], layout or tk.EVOLUTION.layout),
        "best_ends": {name: int(np.sum(ev.end[i] == code)) for code, name in END_KEYS.items()},
    }

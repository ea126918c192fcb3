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
    return min(environment_means(trial_fitness))


def environment_means(trial_fitness: Sequence[float]) -> tuple[float, float]:
    """The Env. L mean and the Env. R mean of a genotype's trials (the first half in Env. L)."""
    k = len(trial_fitness)
    half = k // 2
    return math.fsum(trial_fitness[:half]) / half, math.fsum(trial_fitness[half:]) / (k - half)


def evaluate_chunk(
    genes: np.ndarray, seeds: Sequence[int], config: tk.TaskConfig, over_envs: str = "mean"
) -> dict:
    """Fitness (genotype_fitness over the trials of `seeds`) of each row of `genes`, with its cost.

    Returns {"fitness": (n,), "env_fitness": (n, 2) the Env. L and Env. R means, "end": (n, k)
    end codes, "eta": (n, k, 3) mean emitted eta, the per-trial descriptors "first_leg",
    "cohesive_share", "al_ahead" (n, k), "trial_cycles": cycles simulated, "cpu": CPU seconds of
    this thread, "wall": seconds}.
    """
    cpu0, wall0 = time.thread_time(), time.perf_counter()
    genes = np.asarray(genes, dtype=float)
    k = len(seeds)
    res = engine.run_trials(genes, engine.genotype_trials(len(genes), seeds), config)
    rows = res.fitness.reshape(len(genes), k)
    fit = np.array([genotype_fitness(row, over_envs) for row in rows])
    return {
        "fitness": fit,
        "env_fitness": np.array([environment_means(row) for row in rows]).reshape(len(genes), 2),
        "end": res.end.reshape(len(genes), k),
        "eta": res.eta_emitted_mean.reshape(len(genes), k, -1),
        "first_leg": res.first_leg.reshape(len(genes), k),
        "cohesive_share": res.cohesive_share.reshape(len(genes), k),
        "al_ahead": res.al_ahead.reshape(len(genes), k),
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
    env_fitness: np.ndarray | None = None  # (n, 2): Env. L and Env. R means (cm)
    first_leg: np.ndarray | None = None  # (n, k) task.LEG_NAMES codes
    cohesive_share: np.ndarray | None = None  # (n, k)
    al_ahead: np.ndarray | None = None  # (n, k), m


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
        *(np.concatenate([o[k] for o in out]) for k in PER_TRIAL),
    )


PER_TRIAL = ("env_fitness", "first_leg", "cohesive_share", "al_ahead")


def trial_envs(k: int) -> np.ndarray:
    """The environments of a genotype's k trials (engine.genotype_trials: the first half L)."""
    return np.array(["L" if j < k // 2 else "R" for j in range(k)])


def leg_shares(first_leg: np.ndarray) -> np.ndarray:
    """(n, 4) per genotype: P(left | Env. L), P(right | Env. L), P(left | Env. R), P(right | R)."""
    envs = trial_envs(first_leg.shape[1])
    cols = []
    for env in ("L", "R"):
        legs = first_leg[:, envs == env]
        cols += [np.mean(legs == tk.LEFT_LEG, axis=1), np.mean(legs == tk.RIGHT_LEG, axis=1)]
    return np.stack(cols, axis=1)


def descriptors(ev: Evaluation, layout=None) -> dict[str, np.ndarray]:
    """Per genotype (arrays of n) the behaviour descriptors of its trials (docs/model.md,
    Behaviour descriptors): turn contingency c, mean emitted eta (all robots, R_IR, R_AL),
    share of cohesive cycles, R_AL's lead towards the light (m) and the first-leg shares."""
    layout = layout or tk.EVOLUTION.layout
    k = ev.first_leg.shape[1]
    out = {"turn_contingency": tk.turn_contingency(ev.first_leg, trial_envs(k))}
    out["eta_emitted"] = ev.eta.mean(axis=(1, 2))
    for kind, robots in (("IR", layout.ir), ("AL", layout.al)):
        out[f"eta_{kind}"] = (
            ev.eta[:, :, list(robots)].mean(axis=(1, 2)) if robots else np.full(len(ev.eta), np.nan)
        )
    out["cohesive_share"] = ev.cohesive_share.mean(axis=1)
    out["al_ahead"] = ev.al_ahead.mean(axis=1)
    shares = leg_shares(ev.first_leg)
    for j, name in enumerate(LEG_SHARE_NAMES):
        out[name] = shares[:, j]
    return out


LEG_SHARE_NAMES = ("left_in_L", "right_in_L", "left_in_R", "right_in_R")


def behaviour(ev: Evaluation, i: int, layout=None) -> dict:
    """Genotype i's signalling and end causes over its trials (the log's behaviour markers)."""
    from swarmjoco.evolution.validation import mean_eta_by_kind

    out = {
        "best_eta_emitted": mean_eta_by_kind(ev.eta[i], layout or tk.EVOLUTION.layout),
        "best_ends": {name: int(np.sum(ev.end[i] == code)) for code, name in END_KEYS.items()},
    }
    if ev.first_leg is not None:
        envs = trial_envs(ev.first_leg.shape[1])
        legs = {
            env: {
                n: int(np.sum(ev.first_leg[i, envs == env] == c)) for c, n in tk.LEG_NAMES.items()
            }
            for env in ("L", "R")
        }
        d = descriptors(Evaluation(**{**ev.__dict__, **_row(ev, i)}), layout)
        out["best_descriptors"] = {
            "turn_contingency": float(d["turn_contingency"][0]),
            "first_leg": legs,
            "cohesive_share": float(d["cohesive_share"][0]),
            "al_ahead": _finite(d["al_ahead"][0]),
            "env_fitness": {"L": float(ev.env_fitness[i, 0]), "R": float(ev.env_fitness[i, 1])},
        }
    return out


def _row(ev: Evaluation, i: int) -> dict:
    """Genotype i's arrays of an Evaluation, as one-row arrays."""
    names = ("fitness", "end", "eta", *PER_TRIAL)
    return {k: getattr(ev, k)[i : i + 1] for k in names}


def _finite(x: float) -> float | None:
    """A number for JSON (allow_nan=False): None where the team has no R_AL or no R_IR."""
    return float(x) if np.isfinite(x) else None

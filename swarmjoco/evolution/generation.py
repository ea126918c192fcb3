"""A generation's evaluation: a population on the generation's trials, its fitness and costs.

The trials run on the one path for trials (swarmjoco.parallel.run_jobs), whose worker task
is here named `evaluate_chunk` (the name the progress bar shows); a genotype's fitness is the
mean of its trials (or, with `over_envs="worse"`, the lower of its Env. L and Env. R means)
computed with `math.fsum`, so it is the same number whatever the chunk its trials ran in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmjoco import engine
from swarmjoco.evolution.params import FITNESS_OVER_ENVS, EvolutionError, check_choice
from swarmjoco.parallel import ChunkResult, TrialJob, run_chunk, run_jobs
from swarmjoco.task import (
    EVOLUTION,
    EVOLUTION_ENDS,
    LEFT_LEG,
    LEG_NAMES,
    RIGHT_LEG,
    TaskConfig,
    end_counts,
    turn_contingency,
)
from swarmjoco.trials import Results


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


def evaluate_chunk(genotypes, trials, config: TaskConfig, perturbation=None) -> ChunkResult:
    """The worker task of a generation's evaluation: parallel.run_chunk under the name that
    swarmjoco.progress shows as "evaluating"."""
    return run_chunk(genotypes, trials, config, perturbation)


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
    results: Results | None = None  # every trial's, genotype by genotype (n * k)


def evaluate(
    genes: np.ndarray,
    seeds: Sequence[int],
    config: TaskConfig,
    map_fn=map,
    chunks=1,
    over_envs: str = "mean",
    chunk_size: int | None = None,
) -> Evaluation:
    """Evaluate a population on the trials of `seeds` (engine.genotype_trials) with `map_fn`.

    The trials go in `chunks` tasks of equal size (or of `chunk_size` trials) through
    parallel.run_jobs; a genotype's fitness is `genotype_fitness` of its trials.
    """
    genes = np.asarray(genes, dtype=float)
    n, k = len(genes), len(seeds)
    trials = engine.genotype_trials(n, seeds)
    size = chunk_size or math.ceil(len(trials) / max(1, min(int(chunks), n)))
    run = run_jobs(genes, [TrialJob(tuple(trials))], config, map_fn, size, task=evaluate_chunk)
    (res,) = run.results
    rows = res.fitness.reshape(n, k)
    fitness = np.array([genotype_fitness(row, over_envs) for row in rows])
    if fitness.shape != (n,) or not np.all(np.isfinite(fitness)):
        raise EvolutionError(f"evaluation returned unusable fitness values {fitness!r}")
    return Evaluation(
        fitness,
        res.end.reshape(n, k),
        res.eta_emitted_mean.reshape(n, k, -1),
        run.trial_cycles,
        run.cpu,
        run.wall,
        run.task_wall,
        np.array([environment_means(row) for row in rows]).reshape(n, 2),
        res.first_leg.reshape(n, k),
        res.cohesive_share.reshape(n, k),
        res.al_ahead.reshape(n, k),
        res,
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
        cols += [np.mean(legs == LEFT_LEG, axis=1), np.mean(legs == RIGHT_LEG, axis=1)]
    return np.stack(cols, axis=1)


def descriptors(ev: Evaluation, layout=None) -> dict[str, np.ndarray]:
    """Per genotype (arrays of n) the behaviour descriptors of its trials (docs/model.md,
    Behaviour descriptors): turn contingency c, mean emitted eta (all robots, R_IR, R_AL),
    share of cohesive cycles, R_AL's lead towards the light (m) and the first-leg shares."""
    layout = layout or EVOLUTION.layout
    k = ev.first_leg.shape[1]
    out = {"turn_contingency": turn_contingency(ev.first_leg, trial_envs(k))}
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
        "best_eta_emitted": mean_eta_by_kind(ev.eta[i], layout or EVOLUTION.layout),
        "best_ends": end_counts(ev.end[i], EVOLUTION_ENDS),
    }
    if ev.first_leg is not None:
        envs = trial_envs(ev.first_leg.shape[1])
        legs = {
            env: {n: int(np.sum(ev.first_leg[i, envs == env] == c)) for c, n in LEG_NAMES.items()}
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
    names = ("fitness", "end", "eta", *PER_TRIAL)  # not `results`: (n * k) trials
    return {k: getattr(ev, k)[i : i + 1] for k in names}


def _finite(x: float) -> float | None:
    """A number for JSON (allow_nan=False): None where the team has no R_AL or no R_IR."""
    return float(x) if np.isfinite(x) else None

"""Evaluate one genotype on a set of trials and summarise the outcome (`swarmjoco evaluate`).

Two ways to pick the trials: fresh ones from a seed (`evaluation_trials`), or the trials a
genotype met in evolution, from the generation seeds its best.json records (`recorded_trials`):
with those and the run's task rules the mean is exactly the fitness evolution reported.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from swarmjoco import __version__
from swarmjoco.engine import genotype_trials
from swarmjoco.errors import Param, ParameterError
from swarmjoco.parallel import TrialJob, run_trial_jobs
from swarmjoco.seeds import evaluation_seeds
from swarmjoco.task import END_NAMES, EVOLUTION, TaskConfig
from swarmjoco.trials import Trial


def evaluation_trials(
    n_trials: int, seed: int, env: str = "both", start: int | None = None
) -> list:
    """Trials for one genotype: with env 'both' the first half in Env. L, the rest in Env. R."""
    if n_trials < 1:
        raise ParameterError(Param("n_trials"), f" must be at least 1, not {n_trials}")
    if env not in ("L", "R", "both"):
        raise ParameterError(Param("env"), f" must be L, R or both, not {env!r}")
    seeds = evaluation_seeds(seed, n_trials)
    envs = (
        ["L" if j < n_trials // 2 or n_trials == 1 else "R" for j in range(n_trials)]
        if env == "both"
        else [env] * n_trials
    )
    return [Trial(0, e, s, start) for e, s in zip(envs, seeds, strict=True)]


# ----------------------------------------------------------------------------------------------
# The trials a genotype met in evolution
class SeedsFileError(ParameterError):
    """A file whose recorded trial seeds cannot be used (named as the `seeds_from` it came
    from)."""


_FROM = Param("seeds_from")


@dataclass(frozen=True)
class RecordedSeeds:
    """What a genotype file written by evolution says about the trials of its fitness."""

    path: str
    seeds: tuple[int, ...]
    task: dict | None  # the run's task rules ("config" -> "task"), if recorded
    fitness: float | None  # the fitness evolution reported on those trials (cm)
    generation: int | None


def read_recorded_seeds(seeds_from: str | Path) -> RecordedSeeds:
    """Read "trial_seeds" (and "fitness", "generation", "config" -> "task") from a JSON file.

    best.json files written by `swarmjoco evolve` hold the 12 seeds of the generation in which
    the genotype scored its recorded fitness; the first half of the trials ran in Env. L.
    """
    path = Path(seeds_from)
    try:
        obj = json.loads(path.read_text())
    except FileNotFoundError:
        raise SeedsFileError(_FROM, f" {path}: no such file") from None
    except OSError as exc:
        raise SeedsFileError(_FROM, f" {path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise SeedsFileError(
            _FROM, f" {path}: not valid JSON ({exc.msg} at line {exc.lineno})"
        ) from None
    seeds = obj.get("trial_seeds") if isinstance(obj, dict) else None
    if not isinstance(seeds, list) or not seeds:
        raise SeedsFileError(
            _FROM,
            f' {path}: no "trial_seeds" list (best.json files written by '
            "`swarmjoco evolve` have one)",
        )
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**64:
            raise SeedsFileError(_FROM, f" {path}: trial seed {s!r} is not an integer in [0, 2^64)")
    config = obj.get("config")
    task = config.get("task") if isinstance(config, dict) else None
    if task is not None and not isinstance(task, dict):
        raise SeedsFileError(_FROM, f' {path}: "config" -> "task" is not an object')
    fitness = obj.get("fitness")
    generation = obj.get("generation")
    return RecordedSeeds(
        path=str(path),
        seeds=tuple(int(s) for s in seeds),
        task=task,
        fitness=float(fitness) if isinstance(fitness, int | float) else None,
        generation=generation if isinstance(generation, int) else None,
    )


def recorded_config(recorded: RecordedSeeds, **overrides) -> TaskConfig:
    """The task rules of the run that recorded the seeds (evolution's defaults where the file is
    silent), with `overrides` (e.g. cycles) on top."""
    known = {f.name for f in fields(TaskConfig)}
    settings = {k: v for k, v in (recorded.task or {}).items() if k in known}
    settings.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return TaskConfig(**settings)
    except (TypeError, ValueError) as exc:
        raise SeedsFileError(_FROM, f" {recorded.path}: bad task settings ({exc})") from None


def recorded_trials(recorded: RecordedSeeds) -> list:
    """Evolution's trials for those seeds: the first half in Env. L (engine.genotype_trials)."""
    return genotype_trials(1, recorded.seeds)


# ----------------------------------------------------------------------------------------------
def evaluate_genotype(
    genes: np.ndarray,
    n_trials: int = 12,
    seed: int = 0,
    env: str = "both",
    config: TaskConfig = EVOLUTION,
    start: int | None = None,
    trials: list | None = None,
) -> dict:
    """Run the trials and return a JSON-able summary with every trial's result and the mean.

    Args:
      trials: run these instead of `n_trials` trials drawn from `seed`; the mean is then the
        exact one evolution computes (math.fsum over the trials, divided by their count).
    """
    given = trials is not None
    if not given:
        trials = evaluation_trials(n_trials, seed, env, start)
    (results,) = run_trial_jobs(np.asarray(genes)[None], [TrialJob(tuple(trials))], config)
    records = []
    for i, trial in enumerate(trials):
        rec = {"trial": i, "env": trial.env, "seed": trial.seed}
        rec.update(results.record(i))
        records.append(rec)

    def mean(x: np.ndarray) -> float:
        return math.fsum(x) / len(x) if given else float(np.mean(x))

    return {
        "version": __version__,
        "config": config.to_dict(),
        "seed": None if given else seed,
        "trials": records,
        "mean_fitness": mean(results.fitness),
        "mean_fitness_by_env": {
            e: mean(results.fitness[[t.env == e for t in trials]])
            for e in ("L", "R")
            if any(t.env == e for t in trials)
        },
    }


def _trials(n: int) -> str:
    return f"{n} trial" if n == 1 else f"{n} trials"


def human_summary(summary: dict, name: str = "genotype") -> list[str]:
    """A few lines for a person: mean, per environment, end causes (the JSON has the rest)."""
    trials = summary["trials"]
    cfg = summary["config"]
    where = f"seed {summary['seed']}" if summary.get("seed") is not None else "recorded trial seeds"
    lines = [
        f"{name}: mean fitness {summary['mean_fitness']:.2f} cm over {_trials(len(trials))} "
        f"({where}, {cfg['cycles']} cycles, noise {'on' if cfg['noise'] else 'off'})"
    ]
    per_env = summary["mean_fitness_by_env"]
    lines.append(
        "  "
        + "; ".join(
            f"Env. {e}: {_trials(sum(t['env'] == e for t in trials))}, mean {v:.2f} cm"
            for e, v in per_env.items()
        )
    )
    ends = Counter(t["end"] for t in trials)
    lines.append(
        "  ends: " + ", ".join(f"{end} {ends[end]}" for end in END_NAMES.values() if end in ends)
    )
    return lines

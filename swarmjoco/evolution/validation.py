"""Champion validation: a run's candidates on a fixed set of postevaluation trials.

The paper postevaluated each run's highest-fitness genotype and notes (sec. 8) that this fitness
is overestimated: a best-of-generation score is partly luck with its 12 trials. Here a run's
current candidates (the GA's top 3 of the generation, CMA-ES's mean and best sample, OpenAI-ES's
centre) meet, at fixed cost intervals, the postevaluation's starts P1..P12, `repeats` times in
each environment, under the strict rule (the first collision fails a trial) for `cycles` cycles.
The champion is the candidate with the highest validated success in the worse of the two
environments, ties broken by mean validated fitness.

Validation happens in the run's own world: its team and hardware (a team of N robots meets its
P1..P4N) and its noise settings; for the paper's setting that is the paper's postevaluation.
The validation trials are the same for every candidate, run and algorithm (so their numbers
compare), and their seeds come from a SeedSequence of their own (swarmjoco.seeds): evolution
never meets them, nor does a postevaluation with any seed below 2^64.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from swarmjoco import engine as en
from swarmjoco import seeds
from swarmjoco import task as tk
from swarmjoco.evolution.params import NOMINAL_TRIAL_CYCLE_SECONDS, ValidationParams
from swarmjoco.geometry import ENVS

FAILURES = {"robot_robot": tk.ROBOT_ROBOT, "robot_wall": tk.ROBOT_WALL, "timeout": tk.TIMEOUT}


def validation_trials(
    repeats: int, genotype: int = 0, n_starts: int = tk.N_POSTEVALUATION_STARTS
) -> list[en.Trial]:
    """The validation set: per environment, `repeats` rounds of the starts (P1..P12 for the
    paper's team, P1..P4N for a team of N: docs/model.md)."""
    return [
        en.Trial(genotype, env, seeds.validation_seed(env, start, rep), start)
        for env in ENVS
        for rep in range(repeats)
        for start in range(n_starts)
    ]


def validation_config(
    params: ValidationParams, task: tk.TaskConfig = tk.EVOLUTION
) -> tk.TaskConfig:
    """The postevaluation's rules in the run's own world: its team, hardware and noise."""
    return replace(
        task, mode="postevaluation", cycles=params.cycles, collisions_allowed=0, early_end=True
    )


def interval_trial_cycles(params: ValidationParams) -> int:
    """The validation interval in trial-cycles of evaluation (0: never)."""
    if params.interval <= 0:
        return 0
    return max(1, int(round(params.interval / NOMINAL_TRIAL_CYCLE_SECONDS)))


def validate_chunk(genes: np.ndarray, trials: Sequence[en.Trial], config: tk.TaskConfig) -> dict:
    """Run validation trials in this process (a worker task); their outcome and CPU cost."""
    cpu0 = time.thread_time()
    res = en.run_trials(genes, trials, config)
    return {"results": res, "cpu": time.thread_time() - cpu0}


def mean_eta_by_kind(eta: np.ndarray, layout) -> dict:
    """Mean emitted eta of the R_IR and of the R_AL robots (None for a kind the team lacks)."""
    out = {}
    for kind, robots in (("IR", layout.ir), ("AL", layout.al)):
        out[kind] = float(np.mean(eta[..., list(robots)])) if robots else None
    return out


def summarise(label: str, res: en.Results, trials: Sequence[en.Trial], layout=None) -> dict:
    """One candidate's validation: success and failure causes per environment, fitness, eta."""
    envs = np.array([t.env for t in trials])
    out: dict = {"label": label, "trials": len(trials), "success": {}, "failures": {}}
    for env in ENVS:
        sel = envs == env
        ends = res.end[sel]
        out["success"][env] = float(np.mean(ends == tk.SUCCESS)) if sel.any() else 0.0
        out["failures"][env] = {k: int(np.sum(ends == code)) for k, code in FAILURES.items()}
    out["worse_success"] = min(out["success"].values())
    out["mean_fitness"] = math.fsum(res.fitness) / len(trials)
    out["eta_emitted"] = mean_eta_by_kind(res.eta_emitted_mean, layout or tk.EVOLUTION.layout)
    out["trial_cycles"] = int(np.sum(res.cycles))
    return out


def validate(
    candidates: Sequence[tuple[str, np.ndarray]],
    params: ValidationParams,
    map_fn,
    chunks: int,
    task: tk.TaskConfig = tk.EVOLUTION,
) -> tuple[list[dict], float, int]:
    """Validate every candidate in the world of `task` (the run's evolution rules: team,
    hardware, noise); returns (summaries, CPU seconds, trial-cycles)."""
    genes = np.array([c[1] for c in candidates], dtype=float)
    config = validation_config(params, task)
    layout = config.layout
    base = validation_trials(params.repeats, n_starts=layout.n_starts)
    trials = [en.Trial(i, t.env, t.seed, t.start) for i in range(len(candidates)) for t in base]
    parts = [list(p) for p in np.array_split(np.array(trials, dtype=object), max(1, chunks))]
    parts = [p for p in parts if p]
    out = list(map_fn(validate_chunk, [genes] * len(parts), parts, [config] * len(parts)))
    res = en.Results.concatenate([o["results"] for o in out])
    cpu = float(sum(o["cpu"] for o in out))
    k = len(base)
    summaries = []
    for i, (label, _g) in enumerate(candidates):
        part = en.Results(**{f: getattr(res, f)[i * k : (i + 1) * k] for f in _fields()})
        summaries.append(summarise(label, part, base, layout))
    return summaries, cpu, int(np.sum(res.cycles))


def _fields() -> tuple[str, ...]:
    return tuple(en.Results.__dataclass_fields__)


def champion_key(summary: dict) -> tuple[float, float]:
    """Higher is better: success in the worse environment, then mean validated fitness."""
    return (summary["worse_success"], summary["mean_fitness"])

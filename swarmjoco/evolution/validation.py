"""Champion validation: a run's candidates on a fixed set of postevaluation trials.

The paper postevaluated each run's highest-fitness genotype and notes (sec. 8) that this fitness
is overestimated: a best-of-generation score is partly luck with its 12 trials. Here a run's
current candidates (the GA's top 3 of the generation, CMA-ES's mean and best sample, OpenAI-ES's
centre) meet, at fixed cost intervals, the postevaluation's starts P1..P12, `repeats` times in
each environment, under the strict rule (the first collision fails a trial) for `cycles` cycles.
The champion is the candidate with the highest validated success in the worse of the two
environments, ties broken by mean validated fitness.

A champion that has had its full postevaluation (2 x 1,200 trials; a plan or campaign runs it,
swarmjoco.plan, into OUT/postevaluation/gen-GGGGG/) is ranked by that instead: its
48-trial validation, the best of many candidates on the same fixed trials, overstates it (the
campaign's generation-63 champion: 89.6% / 89.6% validated, 84.4% / 85.2% postevaluated), so
later candidates that validate above its true level would otherwise never replace it. A new
candidate must also beat the best success any earlier champion of the run had in its full
postevaluation (`champion_bar`), so the bar never falls below a group already found.

Validation happens in the run's own world: its team and hardware (a team of N robots meets its
P1..P4N) and its noise settings; for the paper's setting that is the paper's postevaluation.
The validation trials are the same for every candidate, run and algorithm (so their numbers
compare), and their seeds come from a SeedSequence of their own (swarmjoco.seeds): evolution
never meets them, nor does a postevaluation with any seed below 2^64.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from swarmjoco import seeds
from swarmjoco.evolution.params import NOMINAL_TRIAL_CYCLE_SECONDS, ValidationParams
from swarmjoco.geometry import ENVS
from swarmjoco.parallel import ChunkResult, TrialJob, run_chunk, run_jobs
from swarmjoco.task import EVOLUTION, N_POSTEVALUATION_STARTS, TaskConfig, outcomes_by_env
from swarmjoco.trials import Results, Trial


def validation_trials(
    repeats: int, genotype: int = 0, n_starts: int = N_POSTEVALUATION_STARTS
) -> list[Trial]:
    """The validation set: per environment, `repeats` rounds of the starts (P1..P12 for the
    paper's team, P1..P4N for a team of N: docs/model.md)."""
    return [
        Trial(genotype, env, seeds.validation_seed(env, start, rep), start)
        for env in ENVS
        for rep in range(repeats)
        for start in range(n_starts)
    ]


def validation_config(params: ValidationParams, task: TaskConfig = EVOLUTION) -> TaskConfig:
    """The postevaluation's rules in the run's own world: its team, hardware and noise."""
    return replace(
        task, mode="postevaluation", cycles=params.cycles, collisions_allowed=0, early_end=True
    )


def interval_trial_cycles(params: ValidationParams) -> int:
    """The validation interval in trial-cycles of evaluation (0: never)."""
    if params.interval <= 0:
        return 0
    return max(1, int(round(params.interval / NOMINAL_TRIAL_CYCLE_SECONDS)))


def validate_chunk(genotypes, trials, config: TaskConfig, perturbation=None) -> ChunkResult:
    """The worker task of a validation: parallel.run_chunk under the name that
    swarmjoco.progress shows as "validating the candidates"."""
    return run_chunk(genotypes, trials, config, perturbation)


def mean_eta_by_kind(eta: np.ndarray, layout) -> dict:
    """Mean emitted eta of the R_IR and of the R_AL robots (None for a kind the team lacks)."""
    out = {}
    for kind, robots in (("IR", layout.ir), ("AL", layout.al)):
        out[kind] = float(np.mean(eta[..., list(robots)])) if robots else None
    return out


def summarise(label: str, res: Results, trials: Sequence[Trial], layout=None) -> dict:
    """One candidate's validation: success and failure causes per environment, fitness, eta."""
    by_env = outcomes_by_env(res.end, res.collisions, [t.env for t in trials])
    out: dict = {"label": label, "trials": len(trials), "success": {}, "failures": {}}
    for env, counts in by_env.items():
        out["success"][env] = counts["successes"] / counts["trials"] if counts["trials"] else 0.0
        out["failures"][env] = counts["failures"]
    out["worse_success"] = min(out["success"].values())
    out["mean_fitness"] = math.fsum(res.fitness) / len(trials)
    out["eta_emitted"] = mean_eta_by_kind(res.eta_emitted_mean, layout or EVOLUTION.layout)
    out["trial_cycles"] = int(np.sum(res.cycles))
    return out


def validate(
    candidates: Sequence[tuple[str, np.ndarray]],
    params: ValidationParams,
    map_fn,
    chunks: int,
    task: TaskConfig = EVOLUTION,
) -> tuple[list[dict], float, int]:
    """Validate every candidate in the world of `task` (the run's evolution rules: team,
    hardware, noise); returns (summaries, CPU seconds, trial-cycles)."""
    genes = np.array([c[1] for c in candidates], dtype=float)
    config = validation_config(params, task)
    layout = config.layout
    base = validation_trials(params.repeats, n_starts=layout.n_starts)
    trials = [Trial(i, t.env, t.seed, t.start) for i in range(len(candidates)) for t in base]
    size = math.ceil(len(trials) / max(1, chunks))
    run = run_jobs(genes, [TrialJob(tuple(trials))], config, map_fn, size, task=validate_chunk)
    (res,) = run.results
    k = len(base)
    summaries = [
        summarise(label, res.select(slice(i * k, (i + 1) * k)), base, layout)
        for i, (label, _g) in enumerate(candidates)
    ]
    return summaries, run.cpu, run.trial_cycles


def champion_key(summary: dict) -> tuple[float, float]:
    """Higher is better: success in the worse environment, then mean validated fitness."""
    return (summary["worse_success"], summary["mean_fitness"])


def champion_bar(champion: dict, postevaluated: dict[int, float]) -> tuple[float, float]:
    """The key a candidate's validation must beat to replace `champion` (a run's champion
    record: generation, validation), given the worse-environment success of the run's
    champions fully postevaluated so far ({generation: success}): the champion's own
    postevaluated success if it has one (ties broken by its validated mean fitness), else its
    validation's key; and at least the best postevaluated success of any of them."""
    own = champion_key(champion["validation"])
    if champion["generation"] in postevaluated:
        own = (postevaluated[champion["generation"]], own[1])
    if not postevaluated:
        return own
    return max(own, (max(postevaluated.values()), -math.inf))


def generation_files(folder: Path, name: str) -> list[tuple[int, Path]]:
    """(generation, file) of each folder/gen-GGGGG/NAME that exists (a plan's layout), in
    generation order."""
    found = []
    for path in folder.glob(f"gen-*/{name}"):
        digits = path.parent.name.removeprefix("gen-")
        if digits.isdigit() and path.is_file():
            found.append((int(digits), path))
    return sorted(found)


def report_success(report: Path) -> dict[str, float]:
    """Success per environment of a postevaluation report (postevaluation.json)."""
    envs = json.loads(report.read_text())["genotypes"][0]["envs"]
    return {e: float(v["success_rate"]) for e, v in envs.items()}


def read_postevaluated(folder: Path) -> dict[int, float]:
    """{generation: worse-environment success} of the champions postevaluated in
    folder/gen-GGGGG/postevaluation.json (a plan's layout); {} if there are none. A report
    still being written, or not a postevaluation, is passed over (read again next time)."""
    found: dict[int, float] = {}
    for generation, report in generation_files(folder, "postevaluation.json"):
        try:
            found[generation] = min(report_success(report).values())
        except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError):
            continue
    return found

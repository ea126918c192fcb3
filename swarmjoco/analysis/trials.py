"""Finding a trial of an evolved group (the first success among P1..P12) and tracing it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmjoco.errors import Param, ParameterError
from swarmjoco.parallel import TrialJob, run_trial_jobs
from swarmjoco.postevaluation import TrialKey, check_envs, check_rules
from swarmjoco.seeds import postevaluation_seed
from swarmjoco.task import TaskConfig
from swarmjoco.trace import TrialTrace, trace_trial
from swarmjoco.trials import Trial

ATTEMPTS = 48  # trials tried (P1..P12, then the next repetition) before giving up on a success


# ----------------------------------------------------------------------------------------------
# Finding and tracing a trial
@dataclass(frozen=True)
class FoundTrial:
    trial: Trial
    key: TrialKey
    attempt: int  # 0-based: how many trials were tried before it
    record: dict  # the trial's Results.record


def find_trial(
    genes: np.ndarray,
    env: str,
    config: TaskConfig,
    seed: int = 0,
    attempts: int = ATTEMPTS,
    require_success: bool = True,
    workers: int = 1,
) -> FoundTrial:
    """The first successful trial among P1..P12 (P1..P{4N} for a team of N, the config's) of
    repetition 0, then repetition 1, ...

    Args:
      genes: one genotype (84,).
      env: 'L' or 'R'.
      config: postevaluation rules (noise on, as in the paper's analyses).
      seed: run seed of the postevaluation seeds (genotype index 0).
      attempts: at most this many trials are tried (in rounds of 12).
      require_success: False takes the first trial (P1, repetition 0) whatever its end.

    Raises:
      ValueError: if no trial of the `attempts` succeeds.
    """
    check_envs([env])
    check_rules(config)
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, not {attempts}")
    genes = np.atleast_2d(genes)
    starts = config.layout.n_starts
    keys = [TrialKey(0, env, a % starts, a // starts) for a in range(attempts)]
    if not require_success:
        keys = keys[:1]
    for first in range(0, len(keys), starts):
        batch = keys[first : first + starts]
        trials = [
            Trial(0, env, postevaluation_seed(seed, 0, env, k.start, k.repeat), k.start)
            for k in batch
        ]
        (res,) = run_trial_jobs(genes, [TrialJob(tuple(trials))], config, workers=workers)
        ok = np.flatnonzero(res.success) if require_success else np.array([0])
        if ok.size:
            i = int(ok[0])
            return FoundTrial(trials[i], batch[i], first + i, res.record(i))
    raise ParameterError(
        f"no successful trial in Env. {env} within {attempts} attempts (P1..P{starts} x "
        f"{-(-attempts // starts)} repetitions, seed {seed}, {config.cycles} cycles); "
        "try more ", Param("attempts"), ", another ", Param("seed"), ", or ",
        Param("require_success", False), " to analyse the first trial",
    )  # fmt: skip


def traced(genes: np.ndarray, found: FoundTrial, config: TaskConfig) -> TrialTrace:
    """The found trial run again with an observer; its trace."""
    trace = trace_trial(genes, found.trial, config)
    # a trial's result depends only on its own seed: a re-run that differs is an engine bug
    if {k: trace.result[k] for k in found.record} != found.record:
        raise RuntimeError(f"the traced re-run of trial {found.key} differs from its first run")
    return trace


def trial_info(found: FoundTrial) -> dict:
    return {
        "start": f"P{found.key.start + 1}",
        "repeat": found.key.repeat,
        "seed": found.trial.seed,
        "attempt": found.attempt,
        **found.record,
    }

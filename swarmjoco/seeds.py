"""Where every seed comes from: one module derives all the trial and run seeds from a user seed.

Each derivation is a pure function of its coordinates through `numpy.random.SeedSequence`, so a
trial's seed never depends on batch size, worker count or evaluation order, and no two kinds of
seed share a stream (different spawn keys or entropy). A trial seed is what `trials.Trial.seed`
takes; the engine derives the trial's start, noise and disruption streams from it
(`trials.trial_streams`).

- `evaluation_seeds(seed, n)`: `swarmjoco evaluate`'s fresh trials.
- `postevaluation_seed(seed, genotype, env, start, repeat)`: one postevaluation trial (also the
  analyses' trials: genotype index 0).
- `generation_seeds(seed, generation, n)`: the trials a run's whole population meets in one
  generation of evolution; `run_stream(seed, key)`: a run's other streams (initial genes, Python's
  `random`, numpy's legacy generator), by spawn key.
- `validation_seed(env, start, repeat)`: the champion validation set, from an entropy no user
  seed can equal.
- `recipe_stage_seed(seed, attempt, stage)`: the run seed of a search recipe's stage
  (swarmjoco.evolution.recipe), attempt by attempt.
"""

from __future__ import annotations

import hashlib

import numpy as np

from swarmjoco.geometry import ENVS

# Spawn keys of a run's independent streams (a run seed's SeedSequence children).
GENERATION_TRIALS, INITIAL_GENES, PYTHON_RANDOM, NUMPY_LEGACY = 0, 1, 2, 3
RECIPE_STAGES = 4  # a recipe's stage seeds, under the recipe run's own seed
# 128 bits of entropy no user seed can equal (user seeds are < 2^64)
VALIDATION_ENTROPY = int.from_bytes(
    hashlib.sha256(b"swarmjoco champion validation").digest()[:16], "little"
)


def _seed63(ss: np.random.SeedSequence) -> int:
    """A 63-bit seed from a SeedSequence."""
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def evaluation_seeds(seed: int, n: int) -> list[int]:
    """n trial seeds derived from one seed (32-bit words of its SeedSequence)."""
    return [int(s) for s in np.random.SeedSequence(int(seed)).generate_state(n)]


def postevaluation_seed(seed: int, genotype: int, env: str, start: int, repeat: int) -> int:
    """The seed of one postevaluation trial, a pure function of its coordinates.

    SeedSequence's spawn key keeps the derived seeds independent of each other and of the run
    seed's own stream.
    """
    key = (int(genotype), ENVS.index(env), int(start), int(repeat))
    return _seed63(np.random.SeedSequence(entropy=int(seed), spawn_key=key))


def run_stream(seed: int, key: int) -> np.random.SeedSequence:
    """The SeedSequence of one of a run's streams (GENERATION_TRIALS, INITIAL_GENES, ...)."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(key),))


def generation_seeds(seed: int, generation: int, n: int) -> list[int]:
    """The n trial seeds of a run's generation, shared by its whole population."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(GENERATION_TRIALS, int(generation)))
    return [int(x) for x in ss.generate_state(n, dtype=np.uint64)]


def validation_seed(env: str, start: int, repeat: int) -> int:
    """The seed of one champion-validation trial (P1..P12 in Env. L or R, repetition k)."""
    key = (ENVS.index(env), int(start), int(repeat))
    return _seed63(np.random.SeedSequence(VALIDATION_ENTROPY, spawn_key=key))


def recipe_stage_seed(seed: int, attempt: int, stage: int) -> int:
    """The run seed of stage `stage` (0-based) of attempt `attempt` of a recipe run of `seed`."""
    key = (RECIPE_STAGES, int(attempt), int(stage))
    return _seed63(np.random.SeedSequence(int(seed), spawn_key=key))

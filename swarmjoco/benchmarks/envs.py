"""The environments' throughput (swarmjoco.envs): steps per second of `parallel_env`, one episode at
a time, against `batch_env(n)`, which steps n episodes on one engine batch (`swarmjoco bench
--envs`; docs/performance.md).

One environment step of one episode is one control cycle of one group (a trial-cycle); the rate
of a batch counts its n episodes. Every leg runs episodes of fixed length (early ends off),
noise on, with actions drawn uniformly from the action space before the clock starts, in this
process on one thread. For reference, the engine itself runs the same number of trials and
cycles with its CTRNN inside (`Engine.run` on its numpy path, which the environments step, and
on its compiled kernels). The legs are interleaved, round by round, and reported as medians.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from swarmjoco.controllers import ctrnn
from swarmjoco.engine import Engine
from swarmjoco.envs import batch_env, parallel_env
from swarmjoco.envs.spaces import ACTION_HIGH, ACTION_LOW
from swarmjoco.task import TaskConfig
from swarmjoco.trials import Trial


def _actions(rng: np.random.Generator, cycles: int, n: int, n_robots: int) -> np.ndarray:
    """(cycles, n, N, 3) actions drawn uniformly from the action space."""
    return rng.uniform(ACTION_LOW, ACTION_HIGH, size=(cycles, n, n_robots, 3))


def single_env(cycles: int, seed: int = 0) -> dict:
    """`parallel_env` stepped `cycles` times with dicts of random actions."""
    env = parallel_env(cycles=cycles, early_end=False)
    agents = env.possible_agents
    acts = _actions(np.random.default_rng(seed), cycles, 1, len(agents))
    steps = [{a: acts[c, 0, i] for i, a in enumerate(agents)} for c in range(cycles)]
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for action in steps:
        env.step(action)
    wall = time.perf_counter() - t0
    return {"seconds": wall, "env_steps": cycles, "env_steps_per_s": cycles / wall}


def batched_env(n: int, cycles: int, seed: int = 0) -> dict:
    """`batch_env(n)` stepped `cycles` times with (n, N, 3) arrays of random actions."""
    env = batch_env(n, cycles=cycles, early_end=False)
    acts = _actions(np.random.default_rng(seed), cycles, n, len(env.possible_agents))
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for c in range(cycles):
        env.step(acts[c])
    wall = time.perf_counter() - t0
    return {"seconds": wall, "env_steps": n * cycles, "env_steps_per_s": n * cycles / wall}


def engine_run(n: int, cycles: int, seed: int = 0, kernels: bool = False) -> dict:
    """The engine alone on n trials of random genotypes (the CTRNN inside), `cycles` each."""
    rng = np.random.default_rng(seed)
    genes = rng.uniform(size=(n, ctrnn.N_GENES))
    trials = [Trial(i, "LR"[i % 2], int(s)) for i, s in enumerate(rng.integers(2**31, size=n))]
    engine = Engine(kernels=kernels)
    cfg = TaskConfig(cycles=cycles, early_end=False)
    engine.run(genes[:1], trials[:1], TaskConfig(cycles=2))  # the kernels' first call
    t0 = time.perf_counter()
    engine.run(genes, trials, cfg)
    wall = time.perf_counter() - t0
    return {"seconds": wall, "env_steps": n * cycles, "env_steps_per_s": n * cycles / wall}


def benchmark(
    batch_sizes: Sequence[int] = (16, 64, 256),
    cycles: int = 1000,
    repeats: int = 3,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Every leg `repeats` times, interleaved round by round: the single env, `batch_env(n)` for
    each n, and the engine's numpy path and kernels on the largest n; medians of their
    rates (env steps / s), and each batch's speed-up over the single env."""
    done = progress or (lambda leg: None)
    legs: list[dict] = []
    largest = max(batch_sizes)
    for r in range(repeats):
        legs.append({"leg": "parallel_env", "n": 1, "round": r, **single_env(cycles, seed)})
        done("parallel_env")
        for n in batch_sizes:
            legs.append({"leg": "batch_env", "n": n, "round": r, **batched_env(n, cycles, seed)})
            done(f"batch_env({n})")
        for kernels in (False, True):
            name = "engine_kernels" if kernels else "engine_numpy"
            rate = engine_run(largest, cycles, seed, kernels)
            legs.append({"leg": name, "n": largest, "round": r, **rate})
            done(name)

    def median(leg: str, n: int) -> float:
        rates = [x["env_steps_per_s"] for x in legs if x["leg"] == leg and x["n"] == n]
        return float(np.median(rates))

    single = median("parallel_env", 1)
    batches = {str(n): median("batch_env", n) for n in batch_sizes}
    return {
        "workload": {"cycles": cycles, "repeats": repeats, "batch_sizes": list(batch_sizes)},
        "parallel_env_steps_per_s": single,
        "batch_env_steps_per_s": batches,
        "batch_speedup_over_parallel_env": {n: rate / single for n, rate in batches.items()},
        "engine_numpy_steps_per_s": median("engine_numpy", largest),
        "engine_kernels_steps_per_s": median("engine_kernels", largest),
        "legs": legs,
    }

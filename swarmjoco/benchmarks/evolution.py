"""The cost of evolution (scripts/bench_evolution.py, docs/performance.md): s per generation."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmjoco.evolution.params import EvolutionError, build_settings
from swarmjoco.evolution.run import GenerationReport, evolve
from swarmjoco.parallel import evaluation_map


def benchmark(
    population: int = 80,
    cycles: int = 4000,
    generations: int = 3,
    workers: int = 2,
    backends: Sequence[str] = ("serial", "processes", "dask"),
    algorithm: str = "ga",
    seed: int = 0,
) -> dict:
    """Seconds per generation and the share of a generation spent outside evaluation.

    Each backend evolves the same run (same seed, so the same trials) in a temporary folder;
    generation 0 (pool start, scene build) is reported apart and left out of the means.
    Per generation: `ga_overhead` = (generation - evaluation) / generation: selection, variation,
    log, best.json, checkpoint; `map_overhead` = (evaluation - longest task) / generation: sending
    chunks and gathering results (process pool or Dask); `imbalance` = longest task / mean task - 1.
    """
    if generations < 2:
        raise EvolutionError("benchmark needs generations >= 2 (generation 0 is warm-up)")
    settings = build_settings(
        None,
        {
            "population": population,
            "cycles": cycles,
            "generations": generations,
            "seed": seed,
            "algorithm": algorithm,
        },
    )
    out: dict[str, Any] = {
        "population": population,
        "trials": settings.params.trials,
        "cycles": cycles,
        "generations": generations,
        "workers": workers,
        "cpu_count": os.cpu_count(),
        "backends": {},
    }
    for backend in backends:
        if backend == "serial":
            ctx, n = evaluation_map(1), 1
        elif backend == "processes":
            ctx, n = evaluation_map(workers), workers
        elif backend == "dask":
            ctx, n = evaluation_map(workers, "local"), workers
        else:
            raise EvolutionError(f"unknown backend {backend!r}: serial, processes or dask")
        reports: list[GenerationReport] = []
        with tempfile.TemporaryDirectory() as tmp, ctx as map_fn:
            evolve(tmp, settings, map=map_fn, progress=False, observer=reports.append)
        steady = reports[1:]
        gen = np.array([r.generation_wall for r in steady])
        ev = np.array([r.evaluation_wall for r in steady])
        longest = np.array([max(r.task_wall) for r in steady])
        mean_task = np.array([np.mean(r.task_wall) for r in steady])
        out["backends"][backend] = {
            "workers": n,
            "seconds_per_generation": float(gen.mean()),
            "evaluation_seconds": float(ev.mean()),
            "cpu_seconds_per_generation": float(np.mean([r.cpu for r in steady])),
            "ga_overhead": float(np.mean((gen - ev) / gen)),
            "ga_overhead_seconds": float(np.mean(gen - ev)),
            "map_overhead": float(np.mean((ev - longest) / gen)),
            "map_overhead_seconds": float(np.mean(ev - longest)),
            "imbalance": float(np.mean(longest / mean_task - 1.0)),
            "first_generation_seconds": float(reports[0].generation_wall),
            "best": [r.record["best"] for r in reports],
        }
    b = out["backends"]
    if "serial" in b:
        for v in b.values():
            v["speedup"] = b["serial"]["seconds_per_generation"] / v["seconds_per_generation"]
    if "dask" in b and "processes" in b:
        d, p = b["dask"]["seconds_per_generation"], b["processes"]["seconds_per_generation"]
        out["dask_vs_processes_overhead"] = (d - p) / d
    return out

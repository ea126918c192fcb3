"""Cost of a generation of evolution for 1 and N workers and Dask; prints JSON.

    python scripts/bench_evolution.py --population 80 --cycles 4000 --generations 4 --workers 2

The figures (see swarmjoco.benchmarks.evolution): seconds per generation, the GA's share of a
generation outside evaluation (ga_overhead) and the pool's or Dask's share (map_overhead).
"""

from __future__ import annotations

import argparse
import json
import os

from swarmjoco.benchmarks.evolution import benchmark


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--population", type=int, default=80)
    p.add_argument("--cycles", type=int, default=4000)
    p.add_argument("--generations", type=int, default=4, help="including the warm-up generation 0")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--algorithm", choices=("ga", "cmaes"), default="ga")
    p.add_argument("--backends", default="serial,processes,dask", help="comma-separated")
    a = p.parse_args()
    result = benchmark(
        population=a.population,
        cycles=a.cycles,
        generations=a.generations,
        workers=a.workers,
        backends=[b.strip() for b in a.backends.split(",") if b.strip()],
        algorithm=a.algorithm,
    )
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()

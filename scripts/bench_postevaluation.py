"""Time a small postevaluation and extrapolate the full one (2 x 1,200 trials x 10,000 cycles).

Prints JSON (swarmjoco.benchmarks.postevaluation.benchmark). Every trial runs all its cycles,
so the figure is an upper bound. Example:
python scripts/bench_postevaluation.py --trials-per-env 240 --cycles 500
"""

import argparse
import json

from swarmjoco.benchmarks.postevaluation import benchmark
from swarmjoco.controllers.ctrnn import load_genotype

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--genotype", default=None, help="genotype file (default: random genes)")
    p.add_argument("--trials-per-env", type=int, default=48)
    p.add_argument("--cycles", type=int, default=200)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    genes = load_genotype(a.genotype)[0] if a.genotype else None
    print(json.dumps(benchmark(genes, a.trials_per_env, a.cycles, a.workers, a.seed), indent=1))

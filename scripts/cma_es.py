"""CMA-ES with the `cma` package on swarmjoco's task, as an ask/tell loop (docs/api.md).

    python scripts/cma_es.py --generations 100 --workers 2

cma minimises, so it is told minus the fitness; genes are bounded to [0, 1]. Prints one line per
generation and the best genotype's fitness parts on its last trials.
"""

import argparse

import cma
import numpy as np

from swarmjoco.api import Evaluator


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--population", type=int, default=17, help="lambda (cma's default for 84)")
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--sigma", type=float, default=0.25)
    p.add_argument("--cycles", type=int, default=4000)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    es = cma.CMAEvolutionStrategy(
        84 * [0.5],
        args.sigma,
        {"bounds": [0.0, 1.0], "popsize": args.population, "seed": args.seed, "verbose": -9},
    )
    best = (-np.inf, None, None)
    with Evaluator(seed=args.seed, config={"cycles": args.cycles}, workers=args.workers) as ev:
        for gen in range(args.generations):
            genes = np.array(es.ask())
            scores = ev.evaluate(genes, generation=gen)
            es.tell(list(genes), list(-scores.fitness))
            i = int(np.argmax(scores.fitness))
            if scores.fitness[i] > best[0]:
                best = (float(scores.fitness[i]), genes[i], scores.record(i))
            print(f"gen {gen}: best {scores.fitness.max():.2f} mean {scores.fitness.mean():.2f} cm")
    fitness, _genes, record = best
    print(f"best fitness {fitness:.2f} cm; its trials:")
    for t in record["trials"]:
        print(f"  {t['env']} seed {t['seed']}: {t['fitness']:.2f} = K {t['K']:g} x P {t['P']:g}"
              f" x gain {t['gain_sum']:.2f} ({t['end']})")  # fmt: skip
    return es, best


if __name__ == "__main__":
    main()

"""A researcher's own GA with DEAP on swarmjoco's task (docs/api.md): tournament selection, blend
crossover, Gaussian mutation, Statistics, Logbook and HallOfFame; the best is then validated.

    python scripts/deap_ga.py --population 40 --generations 50 --workers 2

Writes nothing; prints the logbook, the hall of fame's best fitness and its validation.
"""

import argparse
import random

import numpy as np
from deap import base, creator, tools

from swarmjoco.api import Evaluator
from swarmjoco.task import POSTEVALUATION_CYCLES

creator.create("FitnessMax", base.Fitness, weights=(1.0,))
creator.create("Individual", list, fitness=creator.FitnessMax)


def clip(individual):
    """Genes stay in [0, 1] after crossover and mutation."""
    individual[:] = [min(1.0, max(0.0, x)) for x in individual]
    return individual


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--population", type=int, default=40)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--cycles", type=int, default=4000, help="cycles per trial (the paper's 4000)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--validation-cycles", type=int, default=POSTEVALUATION_CYCLES)
    args = p.parse_args(argv)
    random.seed(args.seed)

    toolbox = base.Toolbox()
    toolbox.register("gene", random.random)
    toolbox.register("individual", tools.initRepeat, creator.Individual, toolbox.gene, n=84)
    toolbox.register("population", tools.initRepeat, list, toolbox.individual)
    toolbox.register("mate", tools.cxBlend, alpha=0.3)
    toolbox.register("mutate", tools.mutGaussian, mu=0.0, sigma=0.1, indpb=0.15)
    toolbox.register("select", tools.selTournament, tournsize=3)

    stats = tools.Statistics(lambda ind: ind.fitness.values[0])
    stats.register("mean", np.mean)
    stats.register("max", np.max)
    logbook = tools.Logbook()
    logbook.header = ["gen", "evals", "mean", "max"]
    hall = tools.HallOfFame(3)

    with Evaluator(seed=args.seed, config={"cycles": args.cycles}, workers=args.workers) as ev:
        pop = toolbox.population(n=args.population)
        for gen in range(args.generations):
            # the whole population at once, on this generation's 12 trials (6 in L, 6 in R)
            scores = ev.evaluate(np.array(pop), generation=gen)
            for ind, f in zip(pop, scores.fitness, strict=True):
                ind.fitness.values = (float(f),)
            hall.update(pop)
            logbook.record(gen=gen, evals=len(pop), **stats.compile(pop))
            print(logbook.stream)
            offspring = [toolbox.clone(i) for i in toolbox.select(pop, len(pop))]
            for a, b in zip(offspring[::2], offspring[1::2], strict=False):
                if random.random() < 0.5:
                    toolbox.mate(a, b)
            for ind in offspring:
                toolbox.mutate(ind)
                clip(ind)
            pop = offspring
        best = hall[0]
        print(f"best fitness {best.fitness.values[0]:.2f} cm")
        (summary,) = ev.validate(
            [("best", np.array(best))], repeats=1, cycles=args.validation_cycles
        )
        print(f"validation of the best: {summary}")
    return logbook, hall


if __name__ == "__main__":
    main()

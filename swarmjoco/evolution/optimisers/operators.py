"""The GA's operators (paper sec. 7) on DEAP: roulette selection, one-point crossover, Gaussian
mutation with genes clipped to [0, 1], the elite kept unchanged; NSGA-II breeds with them too.

They draw from Python's global `random` (DEAP's): callers switch in the run's state around
them (randomness.python_random).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from deap import algorithms, base, creator, tools

from swarmjoco.evolution.params import EvolutionParams

# DEAP's types, created once at import (also in every worker that unpickles a task of this module).
if not hasattr(creator, "SwarmjocoFitness"):
    creator.create("SwarmjocoFitness", base.Fitness, weights=(1.0,))
if not hasattr(creator, "SwarmjocoGenotype"):
    creator.create("SwarmjocoGenotype", list, fitness=creator.SwarmjocoFitness)


def select_roulette(individuals: list, k: int) -> list:
    """DEAP's roulette wheel (tools.selRoulette); uniform (tools.selRandom) if all fitness is 0."""
    values = [ind.fitness.values[0] for ind in individuals]
    if min(values) < 0:
        raise ValueError("roulette selection needs fitness >= 0")
    if math.fsum(values) <= 0.0:
        return tools.selRandom(individuals, k)
    chosen = tools.selRoulette(individuals, k)
    if len(chosen) < k:  # a spin fell past the wheel's end by float rounding: the last slot
        ranked = sorted(individuals, key=lambda ind: ind.fitness, reverse=True)
        last = [ind for ind in ranked if ind.fitness.values[0] > 0][-1]
        chosen += [last] * (k - len(chosen))
    return chosen


def clip_to_unit(func: Callable) -> Callable:
    """Toolbox decorator: keep every gene of the returned individuals in [0, 1]."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        out = func(*args, **kwargs)
        for ind in out:
            ind[:] = [min(1.0, max(0.0, x)) for x in ind]
        return out

    return wrapper


def make_toolbox(params: EvolutionParams) -> base.Toolbox:
    """The paper's operators with the run's parameters: elite, select, mate, mutate."""
    tb = base.Toolbox()
    tb.register("elite", tools.selBest)
    tb.register("select", select_roulette)
    tb.register("mate", tools.cxOnePoint)
    tb.register(
        "mutate",
        tools.mutGaussian,
        mu=0.0,
        sigma=params.mutation_sigma,
        indpb=params.mutation_indpb,
    )
    tb.decorate("mutate", clip_to_unit)
    return tb


def individuals(genes: np.ndarray, fitness: np.ndarray | None = None) -> list:
    """DEAP individuals of the genotypes (rows of `genes`), with their fitness if given."""
    pop = [creator.SwarmjocoGenotype(row) for row in np.asarray(genes, dtype=float).tolist()]
    if fitness is not None:
        for ind, f in zip(pop, fitness, strict=True):
            ind.fitness.values = (float(f),)
    return pop


def vary(toolbox: base.Toolbox, chosen: list, params: EvolutionParams) -> list:
    """Offspring of the chosen parents: varAnd clones them, crosses consecutive pairs with
    probability `crossover`, and mutates every one (mutpb = 1: mutGaussian itself draws each gene
    with probability mutation_indpb)."""
    return algorithms.varAnd(chosen, toolbox, cxpb=params.crossover, mutpb=1.0)


def breed(
    toolbox: base.Toolbox, genes: np.ndarray, fitness: np.ndarray, params: EvolutionParams
) -> np.ndarray:
    """The next generation: the elite unchanged, then roulette + one-point crossover + mutation.

    Uses Python's global `random` (DEAP's); callers switch in the run's state around it.
    """
    pop = individuals(genes, fitness)
    elite = [toolbox.clone(ind) for ind in toolbox.elite(pop, params.elitism)]
    chosen = toolbox.select(pop, len(pop) - params.elitism)
    offspring = vary(toolbox, chosen, params)
    return np.array(elite + offspring, dtype=float).reshape(len(pop), -1)


def mutants_of(genes: np.ndarray, params: EvolutionParams, rng: np.random.Generator) -> np.ndarray:
    """A GA population started from one genotype: it first, then population - 1 copies of it,
    each gene moved by N(0, mutation_sigma) with probability mutation_indpb and clipped to
    [0, 1] (the GA's mutation, drawn from the run's numpy generator)."""
    n, dim = params.population - 1, len(genes)
    moved = rng.uniform(size=(n, dim)) < params.mutation_indpb
    step = rng.normal(0.0, params.mutation_sigma, size=(n, dim))
    mutants = np.clip(genes + np.where(moved, step, 0.0), 0.0, 1.0)
    return np.vstack([genes[None, :], mutants])

"""NSGA-II (DEAP's selNSGA2) with a behavioural-diversity objective (Mouret & Doncieux 2012),
breeding with the GA's operators (operators.py)."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
from deap import base, creator, tools

from swarmjoco.evolution.checkpoint import NSGA2State
from swarmjoco.evolution.generation import descriptors
from swarmjoco.evolution.optimisers.operators import individuals, make_toolbox, mutants_of, vary
from swarmjoco.evolution.optimisers.protocol import Candidate
from swarmjoco.evolution.optimisers.randomness import init_rng, python_random, python_random_state
from swarmjoco.evolution.optimisers.reparametrised import search_space
from swarmjoco.evolution.params import EvolutionError, EvolutionParams

# DEAP's types of three objectives, created once at import
if not hasattr(creator, "SwarmjocoFitness3"):
    creator.create("SwarmjocoFitness3", base.Fitness, weights=(1.0, 1.0, 1.0))
if not hasattr(creator, "SwarmjocoGenotype3"):
    creator.create("SwarmjocoGenotype3", list, fitness=creator.SwarmjocoFitness3)

# the behaviour vector of the diversity objective: each in [0, 1]
NSGA2_BEHAVIOUR = (
    "left_in_L",
    "right_in_L",
    "left_in_R",
    "right_in_R",
    "eta_IR",
    "eta_AL",
    "cohesive_share",
)


def knn_diversity(b: np.ndarray, archive: np.ndarray, k: int) -> np.ndarray:
    """Each row of b: its mean Euclidean distance to its k nearest neighbours among the other
    rows of b and the rows of archive (all of them if fewer than k)."""
    ref = np.vstack([b, archive]) if len(archive) else b
    dist = np.sqrt(np.sum((b[:, None, :] - ref[None, :, :]) ** 2, axis=-1))
    dist[np.arange(len(b)), np.arange(len(b))] = np.inf  # not its own neighbour
    k = min(k, ref.shape[0] - 1)
    if k < 1:
        return np.zeros(len(b))
    return np.mean(np.sort(dist, axis=1)[:, :k], axis=1)


def individuals3(genes: np.ndarray, objectives: np.ndarray) -> list:
    """DEAP individuals of the genotypes with their three objectives."""
    pop = [creator.SwarmjocoGenotype3(row) for row in np.asarray(genes, dtype=float).tolist()]
    for ind, f in zip(pop, np.asarray(objectives, dtype=float), strict=True):
        ind.fitness.values = tuple(float(v) for v in f)
    return pop


def replace_population(params: EvolutionParams, n: int) -> EvolutionParams:
    """The GA's params with population n, for mutants_of (which draws population - 1 mutants)."""
    return dataclasses.replace(params, algorithm="ga", population=n, elitism=0)


class NSGA2:
    """NSGA-II (DEAP's selNSGA2) on Env. L fitness, Env. R fitness and behavioural diversity.

    Each generation evaluates mu = population/2 parents and mu offspring on the same trials (the
    parents are re-evaluated, as the paper's elite is); selNSGA2 keeps mu of the 2 mu, DEAP's
    selTournamentDCD picks mu parents from them, and the paper's operators (one-point crossover
    per pair with `crossover`, Gaussian mutation sigma `mutation_sigma` per gene with
    `mutation_indpb`, genes clipped to [0, 1]) make the mu offspring. The third objective is
    the mean distance to the nsga2_k nearest neighbours in behaviour space (NSGA2_BEHAVIOUR) among
    the generation's genotypes and an archive, to which the nsga2_archive_add most diverse
    offspring of every generation are added (the newest nsga2_archive_size kept). Validation
    candidates: the first front's 3 best by the worse environment's mean.
    """

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)
        self.mu = params.population // 2
        self.toolbox = make_toolbox(params)

    def _offspring(self, parents: list) -> np.ndarray:
        chosen = tools.selTournamentDCD(parents, len(parents))
        kids = vary(self.toolbox, chosen, self.params)
        return np.array(kids, dtype=float).reshape(len(parents), self.dim)

    def init(self, seed: int) -> NSGA2State:
        p = self.params
        rng = init_rng(seed)
        parents = rng.uniform(0.0, 1.0, size=(self.mu, self.dim))
        if self.initial is not None:
            parents = mutants_of(self.initial, replace_population(p, self.mu), rng)
        st = NSGA2State(rng=rng.bit_generator.state, py_random=python_random_state(seed))
        with python_random(st):  # no fitness yet: the first parents pair up in random order
            pop = individuals(parents)
            random.shuffle(pop)
            kids = vary(self.toolbox, pop, p)
        st.population = np.vstack([parents, np.array(kids, dtype=float)])
        st.behaviour_archive = np.zeros((0, len(NSGA2_BEHAVIOUR)))
        return st

    def ask(self, st: NSGA2State) -> tuple[np.ndarray, NSGA2State]:
        return st.population, st

    def tell(self, st: NSGA2State, genes: np.ndarray, fitness: np.ndarray, ev=None):
        if ev is None:
            raise EvolutionError("nsga2 needs the behaviour descriptors of its evaluation")
        p = self.params
        st = dataclasses.replace(st, generation=st.generation + 1)
        d = descriptors(ev, p.task.layout)
        b = np.nan_to_num(np.column_stack([d[name] for name in NSGA2_BEHAVIOUR]), nan=0.0)
        archive = st.behaviour_archive
        diversity = knn_diversity(b, archive, p.nsga2_k)
        objectives = np.column_stack([ev.env_fitness, diversity])
        pop = individuals3(genes, objectives)
        for i, ind in enumerate(pop):
            ind.index = i
        with python_random(st):
            survivors = tools.selNSGA2(pop, self.mu)
            kids = self._offspring(survivors)
        parents = np.array(survivors, dtype=float).reshape(self.mu, self.dim)
        st.population = np.vstack([parents, kids])
        # the archive: the most diverse offspring of this generation (its second half)
        young = np.arange(self.mu, len(genes))
        add = young[np.argsort(-diversity[young], kind="stable")[: p.nsga2_archive_add]]
        archive = np.vstack([archive, b[add]])
        if p.nsga2_archive_size < len(archive):
            archive = archive[len(archive) - p.nsga2_archive_size :]
        st.behaviour_archive = archive
        front = tools.sortNondominated(pop, len(pop), first_front_only=True)[0]
        worse = objectives[:, :2].min(axis=1)
        idx = sorted((ind.index for ind in front), key=lambda i: (-worse[i], i))
        st.front = [(f"front{r + 1}", np.array(genes[i], dtype=float)) for r, i in enumerate(idx)]
        return st, {
            "front_size": len(front),
            "front_best_worse_env": float(worse[idx[0]]),
            "diversity_mean": float(np.mean(diversity)),
            "behaviour_archive": len(archive),
        }

    def candidates(self, st: NSGA2State, genes: np.ndarray, fitness: np.ndarray) -> list[Candidate]:
        return st.front[:3]

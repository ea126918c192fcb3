"""The paper's GA (sec. 7): DEAP's operators with the paper's parameters (operators.py)."""

from __future__ import annotations

import dataclasses

import numpy as np

from swarmjoco.evolution.checkpoint import GAState
from swarmjoco.evolution.optimisers.operators import breed, make_toolbox, mutants_of
from swarmjoco.evolution.optimisers.protocol import Candidate, top_candidates
from swarmjoco.evolution.optimisers.randomness import init_rng, python_random, python_random_state
from swarmjoco.evolution.optimisers.reparametrised import search_space
from swarmjoco.evolution.params import EvolutionParams


class GeneticAlgorithm:
    """The paper's GA: each generation keeps its `elitism` best unchanged and breeds the rest by
    roulette, one-point crossover and Gaussian mutation (operators.breed); the first population
    is uniform in [0, 1] (or `initial_genotype` and mutants of it). Validation candidates: the
    generation's 3 best."""

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)
        self.toolbox = make_toolbox(params)

    def init(self, seed: int) -> GAState:
        p = self.params
        rng = init_rng(seed)
        # drawn in any case, so that the generator's later draws do not depend on the start
        population = rng.uniform(0.0, 1.0, size=(p.population, self.dim))
        if self.initial is not None:
            population = mutants_of(self.initial, p, rng)
        return GAState(
            rng=rng.bit_generator.state,
            py_random=python_random_state(seed),
            population=population,
        )

    def ask(self, st: GAState) -> tuple[np.ndarray, GAState]:
        return st.population, st

    def tell(self, st: GAState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        st = dataclasses.replace(st, generation=st.generation + 1)
        with python_random(st):
            st.population = breed(self.toolbox, genes, fitness, self.params)
        return st, {}

    def candidates(self, st: GAState, genes: np.ndarray, fitness: np.ndarray) -> list[Candidate]:
        return top_candidates(genes, fitness, 3)

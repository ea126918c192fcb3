"""OpenAI-ES (Salimans et al. 2017) as evorobotpy2 runs it, on numpy."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swarmjoco.evolution.checkpoint import OpenAIESState
from swarmjoco.evolution.optimisers.protocol import Candidate
from swarmjoco.evolution.optimisers.randomness import init_rng, run_generator
from swarmjoco.evolution.optimisers.reparametrised import search_space
from swarmjoco.evolution.params import EvolutionParams


class OpenAIES:
    """OpenAI-ES: antithetic pairs, centred ranks, Adam, weight decay; candidate: the centre.

    Each generation draws population/2 directions eps_i ~ N(0, I) and evaluates the pairs
    centre +- es_sigma eps_i on the generation's common trial seeds, clipped to [0, 1]. Fitness is
    shaped by centred ranks (rank / (n - 1) - 0.5, ties sharing their mean rank), the gradient
    estimate is sum_i (u_i+ - u_i-) eps_i / n, weight decay adds es_weight_decay (centre - 0.5)
    (towards the middle of every gene's range: zero weights and biases), and Adam (beta 0.9,
    0.999, eps 1e-8, step es_learning_rate) moves the centre, which is kept in [0, 1].
    """

    BETA1, BETA2, EPSILON = 0.9, 0.999, 1e-8

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)

    def init(self, seed: int) -> OpenAIESState:
        rng = init_rng(seed)
        centre = rng.uniform(0.0, 1.0, size=self.dim)
        if self.initial is not None:
            centre = self.initial
        zeros = np.zeros(self.dim)
        return OpenAIESState(
            rng=rng.bit_generator.state, centre=centre, m=zeros.copy(), v=zeros.copy()
        )

    def ask(self, st: OpenAIESState) -> tuple[np.ndarray, OpenAIESState]:
        st = dataclasses.replace(st)
        pairs = self.params.population // 2
        with run_generator(st) as rng:
            st.eps = rng.standard_normal((pairs, self.dim))
        step = self.params.es_sigma * st.eps
        samples = np.empty((2 * pairs, self.dim))
        samples[0::2] = st.centre + step
        samples[1::2] = st.centre - step
        return np.clip(samples, 0.0, 1.0), st

    def tell(self, st: OpenAIESState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        p = self.params
        n = len(fitness)
        from scipy.stats import rankdata  # here: scipy.stats takes a second to import

        utility = (rankdata(fitness, method="average") - 1.0) / (n - 1) - 0.5
        weights = utility[0::2] - utility[1::2]
        grad = weights @ st.eps / n
        centre = st.centre
        g = -grad + p.es_weight_decay * (centre - 0.5)
        t = st.adam_steps + 1
        step = p.es_learning_rate * math.sqrt(1.0 - self.BETA2**t) / (1.0 - self.BETA1**t)
        m = self.BETA1 * st.m + (1.0 - self.BETA1) * g
        v = self.BETA2 * st.v + (1.0 - self.BETA2) * g * g
        new_centre = np.clip(centre - step * m / (np.sqrt(v) + self.EPSILON), 0.0, 1.0)
        st = dataclasses.replace(
            st, centre=new_centre, m=m, v=v, adam_steps=t, eps=None, generation=st.generation + 1
        )
        return st, {"centre_step": float(np.linalg.norm(new_centre - centre))}

    def candidates(
        self, st: OpenAIESState, genes: np.ndarray, fitness: np.ndarray
    ) -> list[Candidate]:
        return [("centre", np.array(st.centre, dtype=float))]

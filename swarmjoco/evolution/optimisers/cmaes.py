"""CMA-ES on pycma: genes bounded to [0, 1] by its BoundTransform, IPOP/BIPOP restarts."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from swarmjoco import symmetry
from swarmjoco.evolution.checkpoint import CMAESState
from swarmjoco.evolution.optimisers.protocol import Candidate, top_candidates
from swarmjoco.evolution.optimisers.randomness import (
    init_rng,
    legacy_randn,
    numpy_legacy_random,
    numpy_legacy_state,
    run_generator,
)
from swarmjoco.evolution.optimisers.reparametrised import search_space
from swarmjoco.evolution.params import EvolutionError, EvolutionParams


class CMAES:
    """pycma's CMA-ES; validation candidates: the distribution mean and the generation's best.

    pycma minimises: it is told -fitness. Its boundary handling (BoundTransform) maps every
    sample smoothly into [0, 1]^84 and updates the distribution with the untransformed sample,
    so the update keeps its assumptions and no penalty is needed.

    The first mean is `initial_genotype` when given. Restarts begin from a fresh U[0, 1]^84 mean
    when pycma's own termination criteria fire
    (tolfun, tolx, tolstagnation, flat fitness, ...): IPOP doubles the population each time;
    BIPOP (Hansen 2009) alternates that large-population regime with small-population runs
    (lambda_s = floor(lambda_0 (lambda_large / (2 lambda_0))^(U^2)), sigma_s = sigma_0 10^(-2U)),
    choosing the small regime whenever it has used fewer evaluations than the large one.
    """

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)

    # pycma's options for one (re)start
    def _options(self, popsize: int) -> dict:
        p = self.params
        opts = {
            "bounds": [0.0, 1.0],
            "BoundaryHandler": "BoundTransform",
            "popsize": int(popsize),
            "seed": float("nan"),  # pycma leaves numpy's generator alone: ours is switched in
            "randn": legacy_randn,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_filenameprefix": "",
        }
        if p.cmaes_diagonal:
            opts["CMA_diagonal"] = True
        if p.cmaes_stagnation is not None:
            opts["tolstagnation"] = int(p.cmaes_stagnation)
        if p.symmetry == "release":  # a smaller first step where the symmetry breaks
            opts["CMA_stds"] = [1.0] * symmetry.N_FREE + [
                p.release_ratio
            ] * symmetry.N_ANTISYMMETRIC
        return opts

    def _new_strategy(self, st: CMAESState, popsize: int, sigma: float, first: bool = False):
        import cma

        with run_generator(st) as rng:
            x0 = rng.uniform(0.0, 1.0, size=self.dim)
        # drawn in any case (the restarts' draws do not depend on the start); restarts are random
        if first and self.initial is not None:
            x0 = self.initial
        with numpy_legacy_random(st):
            return cma.CMAEvolutionStrategy(x0, float(sigma), self._options(popsize))

    def init(self, seed: int) -> CMAESState:
        st = CMAESState(rng=init_rng(seed).bit_generator.state, np_legacy=numpy_legacy_state(seed))
        lam = self.params.population
        st.restarts = {
            "restart": 0,
            "regime": "first",
            "popsize": lam,
            "sigma0": self.params.cmaes_sigma,
            "large_restarts": 0,
            "large_popsize": lam,
            "evaluations": {"large": 0, "small": 0},
            "stops": [],
        }
        st.strategy = self._new_strategy(st, lam, self.params.cmaes_sigma, first=True)
        return st

    def ask(self, st: CMAESState) -> tuple[np.ndarray, CMAESState]:
        st = dataclasses.replace(st)
        with numpy_legacy_random(st):
            st.samples = st.strategy.ask()
        genes = np.array(st.samples, dtype=float)
        if genes.min() < 0.0 or genes.max() > 1.0:  # BoundTransform guarantees this
            raise EvolutionError("pycma returned a sample outside [0, 1]")
        return genes, st

    def tell(self, st: CMAESState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        st = dataclasses.replace(st, restarts=copy.deepcopy(st.restarts))
        es = st.strategy
        with numpy_legacy_random(st):
            es.tell(st.samples, [-float(f) for f in fitness])
            stop = {str(k): v for k, v in es.stop().items()}
        m = st.restarts
        regime = "small" if m["regime"] == "small" else "large"
        m["evaluations"][regime] += len(genes)
        extra = {
            "sigma": float(es.sigma),
            "popsize": int(m["popsize"]),
            "restart": int(m["restart"]),
        }
        st.mean = np.array(es.result.xfavorite, dtype=float)
        if stop and self.params.cmaes_restarts != "none":
            if m["restart"] < self.params.cmaes_max_restarts:
                m["stops"].append({"generation": st.generation, "why": sorted(stop)})
                es = self._restart(st)
                extra["restarted"] = sorted(stop)
        st.strategy, st.samples, st.generation = es, None, st.generation + 1
        return st, extra

    def _restart(self, st: CMAESState):
        """A new strategy for the next restart (IPOP or BIPOP); `st.restarts` records it."""
        p, m = self.params, st.restarts
        lam0, sigma0 = p.population, p.cmaes_sigma
        m["restart"] += 1
        ev = m["evaluations"]
        if p.cmaes_restarts == "ipop" or m["large_restarts"] == 0 or ev["small"] >= ev["large"]:
            m["large_restarts"] += 1
            m["large_popsize"] = lam0 * 2 ** m["large_restarts"]
            m["regime"], lam, sigma = "large", m["large_popsize"], sigma0
        else:
            with run_generator(st) as rng:
                u = float(rng.uniform())
            ratio = m["large_popsize"] / (2.0 * lam0)
            lam = max(2, int(math.floor(lam0 * ratio ** (u * u))))
            m["regime"], sigma = "small", sigma0 * 10.0 ** (-2.0 * u)
        m["popsize"], m["sigma0"] = lam, sigma
        return self._new_strategy(st, lam, sigma)

    def candidates(self, st: CMAESState, genes: np.ndarray, fitness: np.ndarray) -> list[Candidate]:
        best = top_candidates(genes, fitness, 1)[0][1]
        return [("mean", np.clip(st.mean, 0.0, 1.0)), ("best", best)]

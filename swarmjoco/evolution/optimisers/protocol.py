"""The optimiser protocol (as evosax's): an optimiser holds only its parameters and what follows
from them; everything that changes lives in its state object (checkpoint.py), which the calls
take and return, with no member kept between them.

`init(seed) -> state`; `ask(state) -> (genes, state)`, the genotypes to evaluate (rows in
[0, 1]^84); `tell(state, genes, fitness, ev) -> (state, fields)`, the state updated from their
fitness (and from the Evaluation `ev`, whose behaviour descriptors CMA-MAE and NSGA-II use) and
the fields it adds to the generation's log line; `candidates(state, genes, fitness)`, the
genotypes worth validating, each with its label. A state passed to `ask` or `tell` is spent:
the one returned replaces it (pycma's and ribs's objects inside are updated in place).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from swarmjoco.evolution.checkpoint import OptimiserState
from swarmjoco.evolution.params import EvolutionParams

Candidate = tuple[str, np.ndarray]  # a genotype worth validating and its label ("top1", ...)


class Optimiser(Protocol):
    """What the run's generation loop calls (swarmjoco.evolution.run)."""

    params: EvolutionParams

    def init(self, seed: int) -> OptimiserState: ...

    def ask(self, st: OptimiserState) -> tuple[np.ndarray, OptimiserState]: ...

    def tell(
        self, st: OptimiserState, genes: np.ndarray, fitness: np.ndarray, ev=None
    ) -> tuple[OptimiserState, dict]: ...

    def candidates(
        self, st: OptimiserState, genes: np.ndarray, fitness: np.ndarray
    ) -> list[Candidate]: ...


def top_candidates(genes: np.ndarray, fitness: np.ndarray, k: int) -> list[Candidate]:
    """The generation's k best genotypes, labelled top1..topk (ties: the earlier first)."""
    order = np.argsort(-np.asarray(fitness), kind="stable")[:k]
    return [(f"top{r + 1}", np.array(genes[i], dtype=float)) for r, i in enumerate(order)]

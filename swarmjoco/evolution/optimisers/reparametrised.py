"""The coordinates an optimiser searches: all 84 genes (the paper's), the 46 free genes of
mirror-symmetric genotypes, or CMA-ES's release coordinates (swarmjoco.symmetry), and the
wrapper that shows an optimiser over other coordinates to the run as one over genotypes."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from swarmjoco import symmetry
from swarmjoco.evolution.checkpoint import OptimiserState
from swarmjoco.evolution.optimisers.protocol import Candidate, Optimiser
from swarmjoco.evolution.params import EvolutionParams


def search_space(params: EvolutionParams) -> tuple[int, np.ndarray | None]:
    """The dimension an optimiser searches and its start in that space (None: at random).

    With `symmetry = "mirror"` an optimiser searches the 46 free genes of mirror-symmetric
    genotypes (swarmjoco.symmetry) and its start is the symmetric genotype nearest to
    `initial_genotype` (each tied pair at its mean); with `symmetry = "release"` it searches
    the release coordinates (swarmjoco.symmetry.release_coordinates) from the start's own.
    """
    dim = symmetry.search_dimension(params.symmetry)
    start = params.initial_genotype
    if start is None:
        return dim, None
    start = np.array(start, dtype=float)
    if params.symmetry == "mirror":
        return dim, symmetry.contract(start)
    if params.symmetry == "release":
        return dim, symmetry.release_coordinates(start)
    return dim, start


Coordinates = Callable[[np.ndarray], np.ndarray]


class Reparametrised:
    """An optimiser over other coordinates, seen by the run as one over 84-gene genotypes:
    `ask` and `candidates` give the genotypes (`to_genes`) of its points, `tell` passes the
    evaluated genotypes' coordinates (`from_genes`) back to it, so the run's log, best.json and
    champion.json hold ordinary genotypes, which every command reads as it reads any other.

    The mirror-symmetric search (`mirror`): the 46 free genes (swarmjoco.symmetry.expand,
    contract). The release (`released`, CMA-ES only): the release coordinates (CMA-ES updates
    from its own samples, so what `tell` passes is only for the record)."""

    def __init__(self, inner: Optimiser, to_genes: Coordinates, from_genes: Coordinates):
        self.inner = inner
        self.params = inner.params
        self.to_genes, self.from_genes = to_genes, from_genes

    def init(self, seed: int) -> OptimiserState:
        return self.inner.init(seed)

    def ask(self, st: OptimiserState) -> tuple[np.ndarray, OptimiserState]:
        points, st = self.inner.ask(st)
        return self.to_genes(points), st

    def tell(self, st: OptimiserState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        return self.inner.tell(st, self.from_genes(genes), fitness, ev)

    def candidates(
        self, st: OptimiserState, genes: np.ndarray, fitness: np.ndarray
    ) -> list[Candidate]:
        found = self.inner.candidates(st, self.from_genes(genes), fitness)
        return [(label, self.to_genes(point)) for label, point in found]


def mirror(inner: Optimiser) -> Reparametrised:
    """`inner` over the 46 free genes of mirror-symmetric genotypes."""
    return Reparametrised(inner, symmetry.expand, symmetry.contract)


def released(inner: Optimiser) -> Reparametrised:
    """`inner` (CMA-ES) over the release coordinates of all 84 genes."""
    return Reparametrised(inner, symmetry.from_release_coordinates, symmetry.release_coordinates)

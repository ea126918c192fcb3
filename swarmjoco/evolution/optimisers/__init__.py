"""The optimisers behind one ask/tell interface (protocol.py), one module each: the paper's GA
(`ga`), CMA-ES on pycma (`cmaes`), OpenAI-ES (`openai_es`), CMA-MAE on pyribs (`cma_mae`) and
NSGA-II on DEAP with a behavioural-diversity objective (`nsga2`); what they share: the GA's DEAP
operators (`operators`), the run's random generators (`randomness`), the searched coordinates
and the wrapper over them (`reparametrised`), pyribs's state as arrays and JSON (`ribs_state`).
Their states are in swarmjoco.evolution.checkpoint. This module is the registry: an algorithm's
name (params.ALGORITHMS) to its class, and `make_algorithm`. A new optimiser is a new module
and an entry here. docs/search.md says what each optimiser does and why.
"""

from __future__ import annotations

from swarmjoco.evolution.optimisers.cma_mae import CMAMAE
from swarmjoco.evolution.optimisers.cmaes import CMAES
from swarmjoco.evolution.optimisers.ga import GeneticAlgorithm
from swarmjoco.evolution.optimisers.nsga2 import NSGA2
from swarmjoco.evolution.optimisers.openai_es import OpenAIES
from swarmjoco.evolution.optimisers.protocol import Optimiser
from swarmjoco.evolution.optimisers.reparametrised import mirror, released
from swarmjoco.evolution.params import EvolutionParams

ALGORITHM_CLASSES: dict[str, type] = {
    "ga": GeneticAlgorithm,
    "cmaes": CMAES,
    "openai-es": OpenAIES,
    "cma-mae": CMAMAE,
    "nsga2": NSGA2,
}


def make_algorithm(params: EvolutionParams) -> Optimiser:
    """The optimiser of `params.algorithm`, over the coordinates `params.symmetry` names."""
    algo = ALGORITHM_CLASSES[params.algorithm](params)
    if params.symmetry == "mirror":
        return mirror(algo)
    if params.symmetry == "release":
        return released(algo)
    return algo


__all__ = [
    "ALGORITHM_CLASSES",
    "CMAES",
    "CMAMAE",
    "NSGA2",
    "GeneticAlgorithm",
    "OpenAIES",
    "Optimiser",
    "make_algorithm",
]

"""The optimisers behind one ask/tell interface: the paper's GA, CMA-ES (pycma), OpenAI-ES.

Each optimiser keeps its whole state in the run's RunState (so the checkpoint holds it):
`start(st, seed)` sets it up, `ask(st)` returns the genotypes to evaluate (rows in [0, 1]^84),
`tell(st, genes, fitness)` updates it from their fitness and returns the fields it adds to the
generation's log line, `candidates(st, genes, fitness)` names the genotypes worth validating.
docs/search.md says what each one does and why.

Randomness. The GA's operators draw from Python's `random` (DEAP's), pycma from numpy's legacy
global generator, OpenAI-ES from a numpy Generator: each is the run's own state, switched in
around every call and saved in the checkpoint, so other users of those generators neither
disturb nor see them and a resumed run draws what the uninterrupted one would have.
"""

from __future__ import annotations

import functools
import math
import random
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
from deap import algorithms, base, creator, tools
from scipy.stats import rankdata

from swarmjoco import seeds
from swarmjoco import symmetry as sym
from swarmjoco.evolution.checkpoint import RunState, digest, pickled, unpickled
from swarmjoco.evolution.params import EvolutionError, EvolutionParams

# DEAP's types, created once at import (also in every worker that unpickles a task of this module).
if not hasattr(creator, "SwarmjocoFitness"):
    creator.create("SwarmjocoFitness", base.Fitness, weights=(1.0,))
if not hasattr(creator, "SwarmjocoGenotype"):
    creator.create("SwarmjocoGenotype", list, fitness=creator.SwarmjocoFitness)


def init_rng(seed: int) -> np.random.Generator:
    """The run's numpy generator: initial genes, CMA-ES restart points, OpenAI-ES samples."""
    return np.random.default_rng(seeds.run_stream(seed, seeds.INITIAL_GENES))


@contextmanager
def run_generator(st: RunState) -> Iterator[np.random.Generator]:
    """The run's numpy Generator, its state written back to `st` afterwards."""
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = st.rng
    try:
        yield rng
    finally:
        st.rng = rng.bit_generator.state


@contextmanager
def python_random(holder) -> Iterator[None]:
    outer = random.getstate()
    random.setstate(holder.py_random)
    try:
        yield
    finally:
        holder.py_random = random.getstate()
        random.setstate(outer)


@contextmanager
def numpy_legacy_random(holder) -> Iterator[None]:
    outer = np.random.get_state(legacy=False)  # noqa: NPY002
    np.random.set_state(holder.np_legacy)  # noqa: NPY002
    try:
        yield
    finally:
        holder.np_legacy = np.random.get_state(legacy=False)  # noqa: NPY002
        np.random.set_state(outer)  # noqa: NPY002


def legacy_randn(*shape: int) -> np.ndarray:
    """pycma's sampler: numpy's legacy global generator, looked up at each call.

    pycma's default, the bound method `np.random.randn`, would be pickled with a copy of the
    generator it is bound to, and the restored strategy would then draw from that copy instead
    of the run's state switched in by `numpy_legacy_random`.
    """
    return np.random.randn(*shape)  # noqa: NPY002


def _python_random_state(seed: int) -> tuple:
    words = seeds.run_stream(seed, seeds.PYTHON_RANDOM).generate_state(4, dtype=np.uint64)
    return random.Random(int.from_bytes(words.tobytes(), "little")).getstate()


def _top(genes: np.ndarray, fitness: np.ndarray, k: int) -> list[tuple[str, np.ndarray]]:
    order = np.argsort(-np.asarray(fitness), kind="stable")[:k]
    return [(f"top{r + 1}", np.array(genes[i], dtype=float)) for r, i in enumerate(order)]


# ----------------------------------------------------------------------------------------------
# The GA (paper sec. 7): DEAP operators with the paper's parameters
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
    pop = [creator.SwarmjocoGenotype(row) for row in np.asarray(genes, dtype=float).tolist()]
    if fitness is not None:
        for ind, f in zip(pop, fitness, strict=True):
            ind.fitness.values = (float(f),)
    return pop


def breed(
    toolbox: base.Toolbox, genes: np.ndarray, fitness: np.ndarray, params: EvolutionParams
) -> np.ndarray:
    """The next generation: the elite unchanged, then roulette + one-point crossover + mutation.

    Uses Python's global `random` (DEAP's); callers switch in the run's state around it.
    """
    pop = individuals(genes, fitness)
    elite = [toolbox.clone(ind) for ind in toolbox.elite(pop, params.elitism)]
    chosen = toolbox.select(pop, len(pop) - params.elitism)
    # varAnd clones, crosses consecutive pairs with probability cxpb, and mutates every
    # individual (mutpb = 1: mutGaussian itself draws each gene with probability indpb)
    offspring = algorithms.varAnd(chosen, toolbox, cxpb=params.crossover, mutpb=1.0)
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


class GeneticAlgorithm:
    """The paper's GA; validation candidates: the generation's 3 best."""

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)
        self.toolbox = make_toolbox(params)

    def start(self, st: RunState, seed: int) -> None:
        p = self.params
        rng = init_rng(seed)
        st.py_random = _python_random_state(seed)
        # drawn in any case, so that the generator's later draws do not depend on the start
        st.population = rng.uniform(0.0, 1.0, size=(p.population, self.dim))
        if self.initial is not None:
            st.population = mutants_of(self.initial, p, rng)
        st.rng = rng.bit_generator.state

    def ask(self, st: RunState) -> np.ndarray:
        return st.population

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        with python_random(st):
            st.population = breed(self.toolbox, genes, fitness, self.params)
        return {}

    def candidates(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> list:
        return _top(genes, fitness, 3)


# ----------------------------------------------------------------------------------------------
# CMA-ES: pycma, genes bounded to [0, 1] by its BoundTransform, IPOP/BIPOP restarts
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
        return opts

    def _new_strategy(self, st: RunState, popsize: int, sigma: float, first: bool = False):
        import cma

        with run_generator(st) as rng:
            x0 = rng.uniform(0.0, 1.0, size=self.dim)
        # drawn in any case (the restarts' draws do not depend on the start); restarts are random
        if first and self.initial is not None:
            x0 = self.initial
        with numpy_legacy_random(st):
            return cma.CMAEvolutionStrategy(x0, float(sigma), self._options(popsize))

    def _store(self, st: RunState, es) -> None:
        data = pickled(es)
        st.algo_arrays = {"cma": data}
        st.algo_meta["cma_sha256"] = digest(data)

    def _load(self, st: RunState):
        return unpickled(st.algo_arrays["cma"], st.algo_meta["cma_sha256"])

    def start(self, st: RunState, seed: int) -> None:
        st.rng = init_rng(seed).bit_generator.state
        st.py_random = _python_random_state(seed)
        legacy = seeds.run_stream(seed, seeds.NUMPY_LEGACY).generate_state(1)[0]
        st.np_legacy = np.random.RandomState(int(legacy)).get_state(legacy=False)
        lam = self.params.population
        st.algo_meta = {
            "restart": 0,
            "regime": "first",
            "popsize": lam,
            "sigma0": self.params.cmaes_sigma,
            "large_restarts": 0,
            "large_popsize": lam,
            "evaluations": {"large": 0, "small": 0},
            "stops": [],
        }
        self._store(st, self._new_strategy(st, lam, self.params.cmaes_sigma, first=True))

    def ask(self, st: RunState) -> np.ndarray:
        es = self._load(st)
        with numpy_legacy_random(st):
            samples = es.ask()
        self._es, self._samples = es, samples
        genes = np.array(samples, dtype=float)
        if genes.min() < 0.0 or genes.max() > 1.0:  # BoundTransform guarantees this
            raise EvolutionError("pycma returned a sample outside [0, 1]")
        return genes

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        es = self._es
        with numpy_legacy_random(st):
            es.tell(self._samples, [-float(f) for f in fitness])
            stop = {str(k): v for k, v in es.stop().items()}
        m = st.algo_meta
        regime = "small" if m["regime"] == "small" else "large"
        m["evaluations"][regime] += len(genes)
        extra = {
            "sigma": float(es.sigma),
            "popsize": int(m["popsize"]),
            "restart": int(m["restart"]),
        }
        self._mean = np.array(es.result.xfavorite, dtype=float)
        if stop and self.params.cmaes_restarts != "none":
            if m["restart"] < self.params.cmaes_max_restarts:
                m["stops"].append({"generation": st.generation, "why": sorted(stop)})
                es = self._restart(st)
                extra["restarted"] = sorted(stop)
        self._store(st, es)
        self._es = self._samples = None
        return extra

    def _restart(self, st: RunState):
        p, m = self.params, st.algo_meta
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

    def candidates(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> list:
        best = _top(genes, fitness, 1)[0][1]
        return [("mean", np.clip(self._mean, 0.0, 1.0)), ("best", best)]


# ----------------------------------------------------------------------------------------------
# OpenAI-ES (Salimans et al. 2017) as evorobotpy2 runs it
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
        self._eps: np.ndarray | None = None

    def start(self, st: RunState, seed: int) -> None:
        rng = init_rng(seed)
        st.py_random = _python_random_state(seed)
        centre = rng.uniform(0.0, 1.0, size=self.dim)
        if self.initial is not None:
            centre = self.initial
        st.rng = rng.bit_generator.state
        zeros = np.zeros(self.dim)
        st.algo_arrays = {"centre": centre, "m": zeros.copy(), "v": zeros.copy()}
        st.algo_meta = {"adam_steps": 0}

    def ask(self, st: RunState) -> np.ndarray:
        pairs = self.params.population // 2
        with run_generator(st) as rng:
            self._eps = rng.standard_normal((pairs, self.dim))
        centre = st.algo_arrays["centre"]
        step = self.params.es_sigma * self._eps
        samples = np.empty((2 * pairs, self.dim))
        samples[0::2] = centre + step
        samples[1::2] = centre - step
        return np.clip(samples, 0.0, 1.0)

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        p = self.params
        n = len(fitness)
        utility = (rankdata(fitness, method="average") - 1.0) / (n - 1) - 0.5
        weights = utility[0::2] - utility[1::2]
        grad = weights @ self._eps / n
        a = st.algo_arrays
        centre = a["centre"]
        g = -grad + p.es_weight_decay * (centre - 0.5)
        t = st.algo_meta["adam_steps"] + 1
        step = p.es_learning_rate * math.sqrt(1.0 - self.BETA2**t) / (1.0 - self.BETA1**t)
        m = self.BETA1 * a["m"] + (1.0 - self.BETA1) * g
        v = self.BETA2 * a["v"] + (1.0 - self.BETA2) * g * g
        new_centre = np.clip(centre - step * m / (np.sqrt(v) + self.EPSILON), 0.0, 1.0)
        st.algo_arrays = {"centre": new_centre, "m": m, "v": v}
        st.algo_meta["adam_steps"] = t
        self._eps = None
        return {"centre_step": float(np.linalg.norm(new_centre - centre))}

    def candidates(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> list:
        return [("centre", np.array(st.algo_arrays["centre"], dtype=float))]


# ----------------------------------------------------------------------------------------------
# The search space: all 84 genes, or the 46 free genes of mirror-symmetric genotypes
def search_space(params: EvolutionParams) -> tuple[int, np.ndarray | None]:
    """The dimension an optimiser searches and its start in that space (None: at random).

    With `symmetry = "mirror"` an optimiser searches the 46 free genes of mirror-symmetric
    genotypes (swarmjoco.symmetry) and its start is the symmetric genotype nearest to
    `initial_genotype` (each tied pair at its mean).
    """
    dim = sym.search_dimension(params.symmetry)
    start = params.initial_genotype
    if start is None:
        return dim, None
    start = np.array(start, dtype=float)
    return dim, (sym.contract(start) if params.symmetry == "mirror" else start)


class MirrorSymmetric:
    """An optimiser over the 46 free genes, seen by the run as one over 84-gene genotypes.

    `ask` and `candidates` give full genotypes (each tied pair equal), `tell` passes the free
    genes of the evaluated genotypes back to the optimiser: the run's log, best.json and
    champion.json hold ordinary genotypes, which every command reads as it reads any other.
    """

    def __init__(self, inner):
        self.inner = inner
        self.params = inner.params

    def start(self, st: RunState, seed: int) -> None:
        self.inner.start(st, seed)

    def ask(self, st: RunState) -> np.ndarray:
        return sym.expand(self.inner.ask(st))

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        return self.inner.tell(st, sym.contract(genes), fitness)

    def candidates(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> list:
        found = self.inner.candidates(st, sym.contract(genes), fitness)
        return [(label, sym.expand(free)) for label, free in found]


ALGORITHM_CLASSES = {"ga": GeneticAlgorithm, "cmaes": CMAES, "openai-es": OpenAIES}


def make_algorithm(params: EvolutionParams):
    algo = ALGORITHM_CLASSES[params.algorithm](params)
    return MirrorSymmetric(algo) if params.symmetry == "mirror" else algo

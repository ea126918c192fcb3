"""The optimisers behind one ask/tell interface: the paper's GA, CMA-ES (pycma), OpenAI-ES,
CMA-MAE (pyribs) and NSGA-II (DEAP) with a behavioural-diversity objective.

The protocol, in the manner of evosax: an optimiser object holds only its parameters and what
follows from them; everything that changes lives in its state object (checkpoint.py: GAState,
CMAESState, OpenAIESState, CMAMAEState, NSGA2State), which the checkpoint saves and which the
calls take and return, with no member kept between them:
`init(seed) -> state`; `ask(state) -> (genes, state)`, the genotypes to evaluate (rows in
[0, 1]^84); `tell(state, genes, fitness, ev) -> (state, fields)`, the state updated from their
fitness (and from the Evaluation `ev`, whose behaviour descriptors CMA-MAE and NSGA-II use) and
the fields it adds to the generation's log line; `candidates(state, genes, fitness)`, the
genotypes worth validating. A state passed to `ask` or `tell` is spent: the one returned
replaces it (pycma's and ribs's objects inside are updated in place). docs/search.md says what
each optimiser does and why.

Randomness. The GA's operators draw from Python's `random` (DEAP's), pycma from numpy's legacy
global generator, OpenAI-ES from a numpy Generator: each is the run's own state, switched in
around every call and saved in the checkpoint, so other users of those generators neither
disturb nor see them and a resumed run draws what the uninterrupted one would have. CMA-MAE's
ribs objects own numpy Generators seeded from the run's generator at its start; their states are
part of the ribs state the checkpoint holds as arrays and JSON.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import random
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
from deap import algorithms, base, creator, tools

from swarmjoco import seeds
from swarmjoco import symmetry as sym
from swarmjoco.evolution.checkpoint import (
    CMAESState,
    CMAMAEState,
    GAState,
    NSGA2State,
    OpenAIESState,
    OptimiserState,
)
from swarmjoco.evolution.params import MAE_MEASURES, EvolutionError, EvolutionParams

# DEAP's types, created once at import (also in every worker that unpickles a task of this module).
if not hasattr(creator, "SwarmjocoFitness"):
    creator.create("SwarmjocoFitness", base.Fitness, weights=(1.0,))
if not hasattr(creator, "SwarmjocoGenotype"):
    creator.create("SwarmjocoGenotype", list, fitness=creator.SwarmjocoFitness)


def init_rng(seed: int) -> np.random.Generator:
    """The run's numpy generator: initial genes, CMA-ES restart points, OpenAI-ES samples."""
    return np.random.default_rng(seeds.run_stream(seed, seeds.INITIAL_GENES))


@contextmanager
def run_generator(st: OptimiserState) -> Iterator[np.random.Generator]:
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

    def init(self, seed: int) -> GAState:
        p = self.params
        rng = init_rng(seed)
        # drawn in any case, so that the generator's later draws do not depend on the start
        population = rng.uniform(0.0, 1.0, size=(p.population, self.dim))
        if self.initial is not None:
            population = mutants_of(self.initial, p, rng)
        return GAState(
            rng=rng.bit_generator.state,
            py_random=_python_random_state(seed),
            population=population,
        )

    def ask(self, st: GAState) -> tuple[np.ndarray, GAState]:
        return st.population, st

    def tell(self, st: GAState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        st = dataclasses.replace(st, generation=st.generation + 1)
        with python_random(st):
            st.population = breed(self.toolbox, genes, fitness, self.params)
        return st, {}

    def candidates(self, st: GAState, genes: np.ndarray, fitness: np.ndarray) -> list:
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
        if p.symmetry == "release":  # a smaller first step where the symmetry breaks
            opts["CMA_stds"] = [1.0] * sym.N_FREE + [p.release_ratio] * sym.N_ANTISYMMETRIC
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
        legacy = seeds.run_stream(seed, seeds.NUMPY_LEGACY).generate_state(1)[0]
        st = CMAESState(
            rng=init_rng(seed).bit_generator.state,
            py_random=_python_random_state(seed),  # unused: kept as every run's file has it
            np_legacy=np.random.RandomState(int(legacy)).get_state(legacy=False),
        )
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

    def candidates(self, st: CMAESState, genes: np.ndarray, fitness: np.ndarray) -> list:
        best = _top(genes, fitness, 1)[0][1]
        return [("mean", np.clip(st.mean, 0.0, 1.0)), ("best", best)]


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

    def init(self, seed: int) -> OpenAIESState:
        rng = init_rng(seed)
        centre = rng.uniform(0.0, 1.0, size=self.dim)
        if self.initial is not None:
            centre = self.initial
        zeros = np.zeros(self.dim)
        return OpenAIESState(
            rng=rng.bit_generator.state,
            py_random=_python_random_state(seed),  # unused: kept as every run's file has it
            centre=centre,
            m=zeros.copy(),
            v=zeros.copy(),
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

    def candidates(self, st: OpenAIESState, genes: np.ndarray, fitness: np.ndarray) -> list:
        return [("centre", np.array(st.centre, dtype=float))]


# ----------------------------------------------------------------------------------------------
# Behaviour descriptors of an evaluated population (docs/model.md, Behaviour descriptors)
def genotype_descriptors(ev, params: EvolutionParams) -> dict[str, np.ndarray]:
    """The per-genotype descriptors of an Evaluation (evaluation.descriptors)."""
    from swarmjoco.evolution.generation import descriptors

    return descriptors(ev, params.task.layout)


def reflect_to_unit(x: np.ndarray) -> np.ndarray:
    """Reflective boundary handling: R -> [0, 1], the identity on [0, 1], mirrored at each bound
    (a triangle wave of period 2). The emitters adapt on the unreflected samples."""
    y = np.mod(np.asarray(x, dtype=float), 2.0)
    return np.where(y > 1.0, 2.0 - y, y)


# ----------------------------------------------------------------------------------------------
# CMA-MAE (Fontaine & Nikolaidis 2023) on pyribs, with an elite archive robust to noisy scores
def mae_grid(params: EvolutionParams) -> tuple[tuple[int, int], list[tuple[float, float]]]:
    """Bins per axis and their ranges. The turn contingency takes the values j/h, h = trials/2
    (j = -h..h): 2h + 1 bins of width 1/h centred on them; another descriptor has mae_bins bins
    over its range (params.MAE_MEASURES)."""
    dims, ranges = [], []
    for name in params.mae_measures:
        low, high = MAE_MEASURES[name]
        if name == "turn_contingency":
            h = params.trials // 2
            dims.append(2 * h + 1)
            ranges.append((low - 0.5 / h, high + 0.5 / h))
        else:
            dims.append(params.mae_bins)
            ranges.append((low, high))
    return (dims[0], dims[1]), ranges


@functools.cache
def _numpy_cma():
    """ribs's CMA-ES with its two numba kernels written in numpy: the same update, without
    numba's compilation (seconds per process) at a run's first generation."""
    from ribs.emitters.opt import CMAEvolutionStrategy

    class NumpyCMAEvolutionStrategy(CMAEvolutionStrategy):
        @staticmethod
        def _transform_and_check_sol(unscaled_params, transform_mat, mean, lower, upper):
            solutions = (transform_mat @ unscaled_params.T).T + mean[None, :]
            return solutions, (solutions < lower[None, :]) | (solutions > upper[None, :])

        @staticmethod
        def _calc_cov_update(cov, c1a, cmu, c1, pc, sigma, rank_mu_update, weights):
            rank_one_update = c1 * np.outer(pc, pc)
            return (
                cov * (1 - c1a - cmu * np.sum(weights))
                + rank_one_update * c1
                + rank_mu_update * cmu / (sigma**2)
            )

    return NumpyCMAEvolutionStrategy


# The state of ribs objects, as arrays and JSON: every attribute of an archive, emitter, ES or
# ranker that is an array, a number, a string, a numpy Generator, or a dict/list of those, found
# by walking the objects; what is not (dtypes, modules, the archive an emitter refers to) is
# rebuilt by the constructors. Restoring writes the values into freshly built objects: nothing
# from the file is ever executed or unpickled.
def _ribs_state(obj, path: str, arrays: dict, meta: dict, skip: tuple) -> None:
    for name, value in vars(obj).items():
        key = f"{path}.{name}"
        if any(value is s for s in skip):
            continue
        tag = _value_state(value, key, arrays, meta, skip)
        if tag is not None:
            meta[key] = tag


def _value_state(value, key: str, arrays: dict, meta: dict, skip: tuple):
    if isinstance(value, np.ndarray):
        arrays[key] = np.array(value)
        return {"array": True}
    if isinstance(value, np.random.Generator):
        return {"rng": value.bit_generator.state}
    if isinstance(value, np.generic):
        return {"numpy": value.dtype.str, "value": _json_number(value.item())}
    if value is None or isinstance(value, bool | int | float | str):
        return {"value": _json_number(value)}
    if isinstance(value, dict):
        keys = []
        for k, v in value.items():
            tag = _value_state(v, f"{key}[{k}]", arrays, meta, skip)
            if tag is not None:
                meta[f"{key}[{k}]"] = tag
                keys.append(k)
        return {"dict": keys}
    if isinstance(value, list | tuple) and all(
        isinstance(v, bool | int | float | str | np.generic) for v in value
    ):
        items = [v.item() if isinstance(v, np.generic) else v for v in value]
        return {"tuple" if isinstance(value, tuple) else "list": items}
    if type(value).__module__.startswith("ribs."):
        _ribs_state(value, key, arrays, meta, skip)
        return {"object": type(value).__name__}
    return None  # rebuilt by the constructor (dtypes, modules, functions)


_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def _json_number(v):
    """A value for JSON without NaN or infinities (those become the strings "nan", "inf")."""
    return str(v) if isinstance(v, float) and not math.isfinite(v) else v


def _number(tag):
    v = tag["value"]
    return float(v) if v in ("nan", "inf", "-inf") else v


def _restore_value(current, key: str, arrays: dict, meta: dict):
    tag = meta[key]
    if "array" in tag:
        return np.array(arrays[key])
    if "rng" in tag:
        name = tag["rng"]["bit_generator"]
        if name not in _BIT_GENERATORS:  # the file names data, never what is called
            raise EvolutionError(f"checkpoint: {key} is not a numpy bit generator's state")
        rng = np.random.Generator(getattr(np.random, name)())
        rng.bit_generator.state = tag["rng"]
        return rng
    if "numpy" in tag:
        return np.dtype(tag["numpy"]).type(_number(tag))
    if "value" in tag:
        return _number(tag)
    if "dict" in tag:  # the constructor's dict, with the saved entries written over it
        old = dict(current) if isinstance(current, dict) else {}
        old.update(
            {k: _restore_value(old.get(k), f"{key}[{k}]", arrays, meta) for k in tag["dict"]}
        )
        return old
    if "list" in tag:
        return list(tag["list"])
    if "tuple" in tag:
        return tuple(tag["tuple"])
    if type(current).__name__ != tag["object"]:
        raise EvolutionError(f"checkpoint: {key} is a {tag['object']}, not {type(current)}")
    _restore_ribs(current, key, arrays, meta)
    return current


def _restore_ribs(obj, path: str, arrays: dict, meta: dict) -> None:
    prefix = f"{path}."
    names = {k[len(prefix) :].split(".")[0].split("[")[0] for k in meta if k.startswith(prefix)}
    for name in names:
        if name.startswith("__"):  # only the objects' own attributes, never Python's
            raise EvolutionError(f"checkpoint: {path}.{name} is not a ribs attribute")
        key = f"{path}.{name}"
        if key in meta:  # object.__setattr__: some of ribs's records are frozen dataclasses
            value = _restore_value(getattr(obj, name, None), key, arrays, meta)
            object.__setattr__(obj, name, value)


ELITE_FIELDS = ("genes", "n", "fsum", "msum", "csum", "esum")
THRESHOLD_MIN = -1.0  # cm: CMA-MAE's initial cell threshold


class CMAMAE:
    """CMA-MAE on pyribs: CMA-ES emitters improving a grid archive of behaviour descriptors.

    The main archive (ribs GridArchive with CMA-MAE's threshold learning rate) steers the
    emitters; each emitter's samples are reflected into [0, 1] (reflect_to_unit). Beside it an
    elite archive keeps, per cell, one genotype with the mean of its evaluations (fitness and
    descriptors, up to mae_max_evaluations of them): each generation mae_resamples evaluations go
    first to challengers (a genotype whose first score beat a cell's mean, which replaces the
    elite only once its own mean over as many evaluations still does), then to the elites with
    the fewest evaluations; an elite whose mean descriptors leave its cell moves to the cell they
    name. Validation candidates: the two best confident elites (at least 3 evaluations, or all if
    none) and the two best with a mean turn contingency >= 0.5. docs/search.md, cma-mae.
    """

    def __init__(self, params: EvolutionParams):
        self.params = params
        self.dim, self.initial = search_space(params)
        self.dims, self.ranges = mae_grid(params)
        self.cells = self.dims[0] * self.dims[1]
        self.batch = params.population // params.mae_emitters
        self.queue_size = max(1, 4 * params.mae_resamples)

    # -- ribs objects, rebuilt from the state ------------------------------------------------
    def _build(self, st: CMAMAEState):
        from ribs.archives import GridArchive
        from ribs.emitters import EvolutionStrategyEmitter
        from ribs.schedulers import Scheduler

        p, m = self.params, st.meta
        archive = GridArchive(
            solution_dim=self.dim,
            dims=self.dims,
            ranges=self.ranges,
            learning_rate=p.mae_learning_rate,
            # below every fitness (>= 0 cm): any genotype fills an empty cell, so the archive
            # has an elite for an emitter's restart even when a whole batch scores 0
            threshold_min=THRESHOLD_MIN,
            seed=int(m["ribs_seeds"][0]),
        )
        emitters = [
            EvolutionStrategyEmitter(
                archive,
                x0=st.arrays["x0"][i],
                sigma0=p.mae_sigma,
                ranker="imp",
                es=_numpy_cma(),
                selection_rule="mu",
                restart_rule="basic",
                batch_size=self.batch,
                seed=int(m["ribs_seeds"][1 + i]),
            )
            for i in range(p.mae_emitters)
        ]
        ribs_meta = m.get("ribs_state")
        if ribs_meta is not None:
            arrays = {k[5:]: v for k, v in st.arrays.items() if k.startswith("ribs:")}
            _restore_ribs(archive, "archive", arrays, ribs_meta)
            for i, em in enumerate(emitters):
                _restore_ribs(em, f"emitter{i}", arrays, ribs_meta)
        return archive, emitters, Scheduler(archive, emitters, add_mode="batch")

    def _store(self, st: CMAMAEState, archive, emitters) -> None:
        """Write the ribs objects' state into `st` (arrays and JSON)."""
        arrays: dict = {}
        meta: dict = {}
        _ribs_state(archive, "archive", arrays, meta, ())
        # ribs leaves an empty cell's entries, and the tail of its list of occupied cells,
        # uninitialised (np.empty) and never reads them: zeros there, so that a checkpoint is
        # a function of the run alone (the keys name where ribs keeps those; which cells are
        # occupied comes from ribs's public archive API)
        empty = np.ones(archive.cells, dtype=bool)
        empty[archive.data("index")] = False
        for key, value in arrays.items():
            if key.startswith("archive._store._fields[") and value.shape[:1] == empty.shape:
                value[empty] = 0
        arrays["archive._store._props[occupied_list]"][len(archive) :] = 0
        for i, em in enumerate(emitters):
            _ribs_state(em, f"emitter{i}", arrays, meta, (archive,))
        kept = {k: v for k, v in st.arrays.items() if not k.startswith("ribs:")}
        st.arrays = {**kept, **{f"ribs:{k}": v for k, v in arrays.items()}}
        st.meta = {**st.meta, "ribs_state": meta}

    def init(self, seed: int) -> CMAMAEState:
        p = self.params
        rng = init_rng(seed)
        x0 = rng.uniform(0.0, 1.0, size=(p.mae_emitters, self.dim))
        if self.initial is not None:
            x0[:] = self.initial
        ribs_seeds = [int(x) for x in rng.integers(0, 2**63 - 1, size=1 + p.mae_emitters)]
        st = CMAMAEState(
            rng=rng.bit_generator.state,
            py_random=_python_random_state(seed),  # unused: kept as every run's file has it
            meta={"ribs_seeds": ribs_seeds, "restarts": 0},
            arrays={"x0": x0, **self._empty_elites(0, "challenger_")},
        )
        st.arrays.update(self._empty_elites(self.cells, "elite_"))
        archive, emitters, _ = self._build(st)
        self._store(st, archive, emitters)
        return st

    def _empty_elites(self, n: int, prefix: str) -> dict:
        return {
            f"{prefix}genes": np.zeros((n, self.dim)),
            f"{prefix}n": np.zeros(n, dtype=np.int64),
            f"{prefix}fsum": np.zeros(n),
            f"{prefix}msum": np.zeros((n, 2)),
            f"{prefix}csum": np.zeros(n),
            f"{prefix}esum": np.zeros(n),
        }

    # -- ask / tell ------------------------------------------------------------------------------
    def ask(self, st: CMAMAEState) -> tuple[np.ndarray, CMAMAEState]:
        archive, emitters, scheduler = self._build(st)
        x = np.array(scheduler.ask(), dtype=float)
        plan = self._resample_plan(st)
        a = st.arrays
        again = [a[f"{kind}_genes"][i] for kind, i in plan]
        st = dataclasses.replace(st, pending=(archive, emitters, scheduler, x, plan))
        return reflect_to_unit(np.vstack([x, *again]) if again else x), st

    def _resample_plan(self, st: CMAMAEState) -> list[tuple[str, int]]:
        """Which entries are re-evaluated this generation: challengers (best mean first), then
        elites with fewer than mae_max_evaluations (fewest evaluations, then best mean, first)."""
        a, slots = st.arrays, self.params.mae_resamples
        qn = a["challenger_n"]
        order = np.argsort(-a["challenger_fsum"] / np.maximum(qn, 1), kind="stable")
        plan = [("challenger", int(i)) for i in order[:slots]]
        n = a["elite_n"]
        open_ = np.flatnonzero((n > 0) & (n < self.params.mae_max_evaluations))
        mean = a["elite_fsum"][open_] / n[open_]
        order = open_[np.lexsort((-mean, n[open_]))]
        plan += [("elite", int(i)) for i in order[: slots - len(plan)]]
        return plan

    def _cell(self, archive, measures: np.ndarray) -> np.ndarray:
        return np.asarray(archive.index_of(np.atleast_2d(measures)), dtype=int)

    def tell(self, st: CMAMAEState, genes: np.ndarray, fitness: np.ndarray, ev=None):
        if ev is None:
            raise EvolutionError("cma-mae needs the behaviour descriptors of its evaluation")
        p = self.params
        archive, emitters, scheduler, x, plan = st.pending
        st = dataclasses.replace(st, meta=dict(st.meta), arrays=dict(st.arrays), pending=None)
        d = genotype_descriptors(ev, p)
        measures = np.column_stack([d[name] for name in p.mae_measures])
        measures = np.nan_to_num(measures, nan=0.0)
        c, eta = d["turn_contingency"], d["eta_emitted"]
        k = len(x)
        scheduler.tell(np.asarray(fitness[:k], dtype=float), measures[:k])
        a = st.arrays
        # the re-evaluated entries leave their place and come back as contenders
        contenders = []
        for j, (kind, i) in enumerate(plan):
            row = {f: np.array(a[f"{kind}_{f}"][i]) for f in ELITE_FIELDS}
            r = k + j
            row["n"] += 1
            row["fsum"] += fitness[r]
            row["msum"] += measures[r]
            row["csum"] += c[r]
            row["esum"] += eta[r]
            contenders.append(row)
        elites = {f: np.array(a[f"elite_{f}"]) for f in ELITE_FIELDS}
        for kind, i in plan:
            if kind == "elite":
                elites["n"][i] = 0
        taken = {i for kind, i in plan if kind == "challenger"}
        keep = np.array([i not in taken for i in range(len(a["challenger_n"]))], dtype=bool)
        queue = [
            {f: np.array(a[f"challenger_{f}"][i]) for f in ELITE_FIELDS}
            for i in np.flatnonzero(keep)
        ]
        contenders.sort(key=lambda r: -r["fsum"] / r["n"])  # stable: the plan's order in ties
        for i in range(k):
            contenders.append(
                {
                    "genes": np.array(x[i]),
                    "n": np.array(1),
                    "fsum": np.array(float(fitness[i])),
                    "msum": np.array(measures[i]),
                    "csum": np.array(float(c[i])),
                    "esum": np.array(float(eta[i])),
                }
            )
        for row in contenders:
            self._place(archive, elites, queue, row)
        queue.sort(key=lambda r: -r["fsum"] / r["n"])
        queue = queue[: self.queue_size]
        a.update({f"elite_{f}": elites[f] for f in ELITE_FIELDS})
        for f in ELITE_FIELDS:
            empty = self._empty_elites(0, "")[f]
            a[f"challenger_{f}"] = np.array([r[f] for r in queue]) if queue else empty
        self._store(st, archive, emitters)
        restarts = int(sum(em.restarts for em in emitters))
        st.meta["restarts"] = restarts
        st.generation += 1
        filled = elites["n"] > 0
        means = elites["fsum"][filled] / elites["n"][filled]
        return st, {
            "archive_elites": int(filled.sum()),
            "archive_best": float(means.max()) if filled.any() else 0.0,
            "archive_qd_score": float(np.sum(means)),
            "mae_archive_cells": int(archive.stats.num_elites),
            "challengers": len(queue),
            "resampled": len(plan),
            "emitter_restarts": restarts,
        }

    def _place(self, archive, elites: dict, queue: list, row: dict) -> None:
        """A contender (one genotype, the sums of its n evaluations) meets the cell its mean
        descriptors name: it takes an empty cell; it replaces a worse elite once it has as many
        evaluations (or mae_max_evaluations); with fewer it waits in the challenger queue."""
        n = int(row["n"])
        cell = int(self._cell(archive, row["msum"] / n)[0])
        mean = float(row["fsum"]) / n
        n0 = int(elites["n"][cell])
        if n0 == 0 or (
            mean > elites["fsum"][cell] / n0 and n >= min(n0, self.params.mae_max_evaluations)
        ):
            for f in ELITE_FIELDS:
                elites[f][cell] = row[f]
        elif mean > elites["fsum"][cell] / n0:
            queue.append(row)

    # -- validation candidates ---------------------------------------------------------------
    def elites(self, st: CMAMAEState) -> dict[str, np.ndarray]:
        """The elite archive: cell, genes, evaluations and means of the filled cells."""
        a = st.arrays
        cells = np.flatnonzero(a["elite_n"] > 0)
        n = a["elite_n"][cells]
        return {
            "cell": cells,
            "genes": a["elite_genes"][cells],
            "n": n,
            "fitness": a["elite_fsum"][cells] / n,
            "measures": a["elite_msum"][cells] / n[:, None],
            "turn_contingency": a["elite_csum"][cells] / n,
            "eta_emitted": a["elite_esum"][cells] / n,
        }

    def candidates(self, st: CMAMAEState, genes: np.ndarray, fitness: np.ndarray) -> list:
        e = self.elites(st)
        out = []
        confident = np.flatnonzero(e["n"] >= min(3, self.params.mae_max_evaluations))
        pool = confident if len(confident) else np.arange(len(e["n"]))
        order = pool[np.argsort(-e["fitness"][pool], kind="stable")]
        out += [(f"top{r + 1}", reflect_to_unit(e["genes"][i])) for r, i in enumerate(order[:2])]
        turners = np.flatnonzero(e["turn_contingency"] >= 0.5)
        order = turners[np.argsort(-e["fitness"][turners], kind="stable")]
        out += [(f"turner{r + 1}", reflect_to_unit(e["genes"][i])) for r, i in enumerate(order[:2])]
        return out


# ----------------------------------------------------------------------------------------------
# NSGA-II with a behavioural-diversity objective (Mouret & Doncieux 2012), the GA's operators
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
        kids = algorithms.varAnd(chosen, self.toolbox, cxpb=self.params.crossover, mutpb=1.0)
        return np.array(kids, dtype=float).reshape(len(parents), self.dim)

    def init(self, seed: int) -> NSGA2State:
        p = self.params
        rng = init_rng(seed)
        parents = rng.uniform(0.0, 1.0, size=(self.mu, self.dim))
        if self.initial is not None:
            parents = mutants_of(self.initial, replace_population(p, self.mu), rng)
        st = NSGA2State(rng=rng.bit_generator.state, py_random=_python_random_state(seed))
        with python_random(st):  # no fitness yet: the first parents pair up in random order
            pop = individuals(parents)
            random.shuffle(pop)
            kids = algorithms.varAnd(pop, self.toolbox, cxpb=p.crossover, mutpb=1.0)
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
        d = genotype_descriptors(ev, p)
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

    def candidates(self, st: NSGA2State, genes: np.ndarray, fitness: np.ndarray) -> list:
        return st.front[:3]


def individuals3(genes: np.ndarray, objectives: np.ndarray) -> list:
    pop = [creator.SwarmjocoGenotype3(row) for row in np.asarray(genes, dtype=float).tolist()]
    for ind, f in zip(pop, np.asarray(objectives, dtype=float), strict=True):
        ind.fitness.values = tuple(float(v) for v in f)
    return pop


def replace_population(params: EvolutionParams, n: int) -> EvolutionParams:
    """The GA's params with population n, for mutants_of (which draws population - 1 mutants)."""
    return dataclasses.replace(params, algorithm="ga", population=n, elitism=0)


# ----------------------------------------------------------------------------------------------
# The search space: all 84 genes, or the 46 free genes of mirror-symmetric genotypes
def search_space(params: EvolutionParams) -> tuple[int, np.ndarray | None]:
    """The dimension an optimiser searches and its start in that space (None: at random).

    With `symmetry = "mirror"` an optimiser searches the 46 free genes of mirror-symmetric
    genotypes (swarmjoco.symmetry) and its start is the symmetric genotype nearest to
    `initial_genotype` (each tied pair at its mean); with `symmetry = "release"` it searches
    the release coordinates (swarmjoco.symmetry.release_coordinates) from the start's own.
    """
    dim = sym.search_dimension(params.symmetry)
    start = params.initial_genotype
    if start is None:
        return dim, None
    start = np.array(start, dtype=float)
    if params.symmetry == "mirror":
        return dim, sym.contract(start)
    if params.symmetry == "release":
        return dim, sym.release_coordinates(start)
    return dim, start


class Reparametrised:
    """An optimiser over other coordinates, seen by the run as one over 84-gene genotypes:
    `ask` and `candidates` give the genotypes (`to_genes`) of its points, `tell` passes the
    evaluated genotypes' coordinates (`from_genes`) back to it, so the run's log, best.json and
    champion.json hold ordinary genotypes, which every command reads as it reads any other.

    The mirror-symmetric search (`mirror`): the 46 free genes (swarmjoco.symmetry.expand,
    contract). The release (`released`, CMA-ES only): the release coordinates (CMA-ES updates
    from its own samples, so what `tell` passes is only for the record)."""

    def __init__(self, inner, to_genes, from_genes):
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

    def candidates(self, st: OptimiserState, genes: np.ndarray, fitness: np.ndarray) -> list:
        found = self.inner.candidates(st, self.from_genes(genes), fitness)
        return [(label, self.to_genes(point)) for label, point in found]


def mirror(inner) -> Reparametrised:
    """`inner` over the 46 free genes of mirror-symmetric genotypes."""
    return Reparametrised(inner, sym.expand, sym.contract)


def released(inner) -> Reparametrised:
    """`inner` (CMA-ES) over the release coordinates of all 84 genes."""
    return Reparametrised(inner, sym.from_release_coordinates, sym.release_coordinates)


ALGORITHM_CLASSES = {
    "ga": GeneticAlgorithm,
    "cmaes": CMAES,
    "openai-es": OpenAIES,
    "cma-mae": CMAMAE,
    "nsga2": NSGA2,
}


def make_algorithm(params: EvolutionParams):
    algo = ALGORITHM_CLASSES[params.algorithm](params)
    if params.symmetry == "mirror":
        return mirror(algo)
    if params.symmetry == "release":
        return released(algo)
    return algo

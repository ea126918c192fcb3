"""Evolution (paper sec. 7; SPEC sec. 5): DEAP's generational GA, or CMA-ES, resumable and parallel.

The GA is the paper's: population 80, the 3 best kept unchanged (elitism), the other 77 chosen
by roulette (fitness-proportional) selection from the old population, then one-point crossover on
consecutive pairs with probability 0.3 and Gaussian mutation (mu 0, sigma 0.1) of each gene with
probability 0.15, genes clipped to [0, 1]; initial genes U[0, 1]. Every genotype of a generation,
the elite included, is evaluated on the same 12 trials (6 in Env. L, 6 in Env. R) whose seeds are
drawn afresh each generation, so the elite is re-evaluated every generation. All operators are
DEAP's (`tools.selBest`, `tools.selRoulette`, `tools.cxOnePoint`, `tools.mutGaussian`,
`algorithms.varAnd`); two decisions are ours:

* Roulette when every fitness is 0 (common in the first generations: a group that never gains on
  its best distance scores 0): DEAP's wheel has no slots then and returns nothing, so the choice is
  uniform (`tools.selRandom`). If float rounding lets a spin fall past the wheel's end, it takes the
  wheel's last slot (the last individual with positive fitness), as an exact wheel would.
* `--algorithm cmaes` runs `deap.cma.Strategy` (lambda = population, mu = lambda / 2, initial
  centroid U[0, 1], initial sigma `cmaes_sigma`). Bounds: every sample is evaluated clipped to
  [0, 1]; the strategy is updated with the unclipped samples, ranked by the fitness of their
  clipped genotype minus `cmaes_penalty` (cm) times the squared distance between the sample and
  its clipped copy. Writing the clipped genotype back into the sample (Lamarckian repair) would bias
  the covariance update, which assumes the samples came from the search distribution; the penalty
  keeps the mean from drifting out of the box where clipping makes the fitness flat. The reported
  fitness, best genes and best.json are those of the clipped genotypes.

Randomness. One integer seed per run rules all of it, split with `numpy.random.SeedSequence`:
the trial seeds of generation g (12 integers shared by the population), the numpy generator of
the initial genes and CMA centroid, the Python `random` state that DEAP's operators use (switched
in around every DEAP call, so other users of `random` neither disturb nor see it), and the
legacy numpy state that `deap.cma` samples from (switched in likewise). Each of these states is in
the checkpoint, so a resumed run draws what the uninterrupted run would have drawn. A trial's
result never depends on the chunk it is evaluated in (swarmjoco.engine), so the number of workers
and the evaluation backend never change a result.

Outputs. `evolve(out, ...)` writes run k (seed `seed + k`) to `out/run-XX/` (always, also for a
single run) holding `evolution.jsonl` (one object per generation: generation, best, mean, std,
min, elapsed_seconds, cpu_seconds, the generation's trial seeds and the best genes; CMA-ES adds
sigma), `best.json` (the best-of-run genotype: the highest generation best, with its fitness and
provenance), `fitness.png` (best and mean per generation) and `checkpoint.npz`; with several runs
`out/fitness.png` shows the best of every run, like the paper's Fig. 4.

Resume. The checkpoint (an .npz read with allow_pickle=False, written atomically after each
generation, and once before the first) holds the population to evaluate next, the last evaluated
population and its fitness, the number of completed generations, every random state, the
CMA strategy, the best so far, the per-generation best and mean, the parameters and their
fingerprint. Each generation appends its line to evolution.jsonl (fsync), updates best.json, then
replaces the checkpoint, so after a kill at any instant the log holds at least the checkpoint's
generations; on resume lines beyond them (or a torn last line) are dropped, best.json is rewritten
from the checkpoint, and the run continues to the same results as an uninterrupted one. A
checkpoint whose fingerprint differs (other algorithm, population, seed, trials, operators or task
rules) is refused with the differing parameters named; the stopping rules (generations, CPU
seconds) are not part of it, so the same command with a larger --generations extends a run.

CPU seconds. Each evaluation task measures `time.thread_time()` around its engine call (the CPU
time of the thread that ran the trials; the engine steps MuJoCo with one thread per process), and
a run sums them over all tasks of its completed generations. This is the paper's "CPU time" of
evaluation, independent of wall time and of how many workers share it; the GA's own work in the
main process (well under 1%) and lost work (a generation killed before its checkpoint) are not
counted. A run stops at the first generation end at which its total reaches `cpu_seconds`, so the
number of generations of a CPU-limited run depends on the machine (the results per generation
never do).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import os
import random
import sys
import time
import tomllib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from deap import algorithms, base, cma, creator, tools

import swarmjoco
from swarmjoco import controller as ctl
from swarmjoco import engine
from swarmjoco import task as tk
from swarmjoco.io import atomic_write_bytes
from swarmjoco.parallel import (  # noqa: F401  (re-exported: the maps evolution runs on)
    DaskMap,
    ProcessMap,
    SerialMap,
    WorkerError,
    evaluation_map,
)

# DEAP's types, created once at import (also in every worker that unpickles a task of this module).
if not hasattr(creator, "SwarmjocoFitness"):
    creator.create("SwarmjocoFitness", base.Fitness, weights=(1.0,))
if not hasattr(creator, "SwarmjocoGenotype"):
    creator.create("SwarmjocoGenotype", list, fitness=creator.SwarmjocoFitness)

ALGORITHMS = ("ga", "cmaes")
DEFAULT_GENERATIONS = 3  # when neither generations nor cpu_seconds is given: a short visible run
CHECKPOINT = "checkpoint.npz"
LOG = "evolution.jsonl"
BEST = "best.json"
PLOT = "fitness.png"
OUR_FILES = (CHECKPOINT, LOG, BEST, PLOT)
TIMING_KEYS = ("elapsed_seconds", "cpu_seconds")  # the only fields of a log line that vary
CHECKPOINT_FORMAT = "swarmjoco-evolution-checkpoint"
CHECKPOINT_VERSION = 1
# SeedSequence spawn keys of a run's independent streams
_TRIALS, _INIT, _PYRANDOM, _LEGACY = 0, 1, 2, 3


class EvolutionError(ValueError):
    """A user-fixable problem with an evolution: bad parameters, a foreign or damaged run folder."""


# ----------------------------------------------------------------------------------------------
# Parameters
def _check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise EvolutionError(f"{name} must be an integer, not {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise EvolutionError(f"{name} must be {rng}, not {value}")
    return int(value)


def _check_float(
    name: str, value: Any, low: float, high: float | None = None, open_low=False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise EvolutionError(f"{name} must be a number, not {value!r}")
    v = float(value)
    bad = (
        not math.isfinite(v)
        or v < low
        or (open_low and v == low)
        or (high is not None and v > high)
    )
    if bad:
        lo = f"> {low}" if open_low else f">= {low}"
        rng = lo if high is None else f"in [{low}, {high}]"
        raise EvolutionError(f"{name} must be {rng}, not {value!r}")
    return v


@dataclass(frozen=True)
class EvolutionParams:
    """Everything that decides a run's results besides its seed (SPEC sec. 5)."""

    algorithm: str = "ga"
    population: int = 80
    trials: int = 12  # per genotype and generation; the first half in Env. L
    elitism: int = 3
    crossover: float = 0.3  # probability per pair (tools.cxOnePoint)
    mutation_sigma: float = 0.1  # tools.mutGaussian
    mutation_indpb: float = 0.15  # probability per gene
    cmaes_sigma: float = 0.25  # initial step size of deap.cma.Strategy
    cmaes_penalty: float = 10.0  # cm per squared unit of a sample's distance outside [0, 1]^84
    task: tk.TaskConfig = tk.EVOLUTION

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise EvolutionError(
                f"algorithm must be one of {', '.join(ALGORITHMS)}, not {self.algorithm!r}"
            )
        _check_int("population", self.population, 2)
        _check_int("trials", self.trials, 2)
        if self.trials % 2:
            raise EvolutionError(
                f"trials must be even (half in Env. L, half in Env. R), not {self.trials}"
            )
        _check_int("elitism", self.elitism, 0, self.population - 1)
        _check_float("crossover", self.crossover, 0.0, 1.0)
        _check_float("mutation_sigma", self.mutation_sigma, 0.0)
        _check_float("mutation_indpb", self.mutation_indpb, 0.0, 1.0)
        _check_float("cmaes_sigma", self.cmaes_sigma, 0.0, open_low=True)
        _check_float("cmaes_penalty", self.cmaes_penalty, 0.0)
        if not isinstance(self.task, tk.TaskConfig):
            raise EvolutionError("task must be a swarmjoco.task.TaskConfig")
        if self.task.mode != "evolution":
            raise EvolutionError(f"task.mode must be 'evolution' to evolve, not {self.task.mode!r}")

    def identity(self, seed: int) -> dict:
        """The parameters a run's results depend on (those of the other algorithm left out)."""
        d: dict[str, Any] = {
            "checkpoint_version": CHECKPOINT_VERSION,
            "algorithm": self.algorithm,
            "seed": int(seed),
            "population": self.population,
            "trials": self.trials,
        }
        if self.algorithm == "ga":
            d.update(elitism=self.elitism, crossover=self.crossover)
            d.update(mutation_sigma=self.mutation_sigma, mutation_indpb=self.mutation_indpb)
        else:
            d.update(cmaes_sigma=self.cmaes_sigma, cmaes_penalty=self.cmaes_penalty)
        d["task"] = self.task.to_dict()
        return d


def fingerprint(identity: dict) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Settings:
    """One `evolve` call: parameters, seeds, stopping rules and where evaluation runs."""

    params: EvolutionParams = field(default_factory=EvolutionParams)
    seed: int = 0  # run k uses seed + k
    runs: int = 1
    generations: int | None = None  # total per run; None with cpu_seconds: no generation limit
    cpu_seconds: float | None = None  # evaluation CPU seconds per run (the paper: 86,400)
    workers: int | None = None  # local processes; None: all cores
    scheduler: str | None = None  # a Dask scheduler address, or "local" for a LocalCluster

    def __post_init__(self) -> None:
        _check_int("seed", self.seed, 0, 2**63 - 1)
        _check_int("runs", self.runs, 1, 1000)
        if self.generations is None and self.cpu_seconds is None:
            object.__setattr__(self, "generations", DEFAULT_GENERATIONS)
        if self.generations is not None:
            _check_int("generations", self.generations, 1)
        if self.cpu_seconds is not None:
            object.__setattr__(
                self,
                "cpu_seconds",
                _check_float("cpu_seconds", self.cpu_seconds, 0.0, open_low=True),
            )
        if self.workers is not None:
            _check_int("workers", self.workers, 1)
        if self.scheduler is not None and (
            not isinstance(self.scheduler, str) or not self.scheduler.strip()
        ):
            raise EvolutionError(
                "scheduler must be an address such as tcp://host:8786 or 'local', "
                f"not {self.scheduler!r}"
            )

    def to_dict(self) -> dict:
        p = self.params
        d = {f.name: getattr(p, f.name) for f in fields(p) if f.name != "task"}
        d.update(
            seed=self.seed,
            runs=self.runs,
            generations=self.generations,
            cpu_seconds=self.cpu_seconds,
        )
        d["task"] = p.task.to_dict()
        return d


_PARAM_KEYS = tuple(f.name for f in fields(EvolutionParams) if f.name != "task")
_SETTING_KEYS = ("seed", "runs", "generations", "cpu_seconds", "workers", "scheduler")
_TASK_KEYS = tuple(f.name for f in fields(tk.TaskConfig))


def read_config(path: str | Path) -> dict:
    """Read an evolve TOML file: top-level keys of Settings/EvolutionParams and a [task] table."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise EvolutionError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise EvolutionError(f"{path}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise EvolutionError(f"{path}: not valid TOML ({exc})") from None
    known = set(_PARAM_KEYS) | set(_SETTING_KEYS) | {"task"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise EvolutionError(
            f"{path}: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))} "
            f"and, in [task], {', '.join(_TASK_KEYS)}"
        )
    task = raw.get("task", {})
    if not isinstance(task, dict):
        raise EvolutionError(f"{path}: 'task' must be a table ([task])")
    unknown = sorted(set(task) - set(_TASK_KEYS))
    if unknown:
        raise EvolutionError(
            f"{path}: unknown key {unknown[0]!r} in [task]; known: {', '.join(_TASK_KEYS)}"
        )
    return raw


def build_settings(config: str | Path | None = None, overrides: dict | None = None) -> Settings:
    """Settings from defaults, then a TOML file, then `overrides` (None values are ignored).

    `overrides` may hold any top-level key and `cycles` (the task's cycles). Every value is
    checked here, before any work starts; errors are EvolutionError (a ValueError).
    """
    raw = read_config(config) if config is not None else {}
    task = dict(raw.pop("task", {}))
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        if key == "cycles":
            task["cycles"] = value
        elif key in _PARAM_KEYS or key in _SETTING_KEYS:
            raw[key] = value
        else:
            raise EvolutionError(f"unknown setting {key!r}")
    for key in ("noise", "early_end"):
        if key in task and not isinstance(task[key], bool):
            raise EvolutionError(f"task.{key} must be true or false, not {task[key]!r}")
    try:
        task_config = replace(tk.EVOLUTION, **task)
    except (TypeError, ValueError) as exc:
        raise EvolutionError(f"task: {exc}") from None
    params = EvolutionParams(**{k: raw[k] for k in _PARAM_KEYS if k in raw}, task=task_config)
    return Settings(params=params, **{k: raw[k] for k in _SETTING_KEYS if k in raw})


def trial_seeds(seed: int, generation: int, n: int) -> list[int]:
    """The n trial seeds of a run's generation, shared by its whole population."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(_TRIALS, int(generation)))
    return [int(x) for x in ss.generate_state(n, dtype=np.uint64)]


# ----------------------------------------------------------------------------------------------
# Evaluation: a module-level task for any map (builtin, process pool, Dask)
def evaluate_chunk(genes: np.ndarray, seeds: Sequence[int], config: tk.TaskConfig) -> dict:
    """Fitness (mean over the trials of `seeds`) of each row of `genes`, with its cost.

    Returns {"fitness": (n,), "cpu": CPU seconds of this thread, "wall": seconds}.
    """
    cpu0, wall0 = time.thread_time(), time.perf_counter()
    genes = np.asarray(genes, dtype=float)
    k = len(seeds)
    res = engine.run_trials(genes, engine.genotype_trials(len(genes), seeds), config)
    # fsum: the mean of a genotype is the same number whatever the chunk it was evaluated in
    fit = np.array([math.fsum(row) / k for row in res.fitness.reshape(len(genes), k)])
    return {"fitness": fit, "cpu": time.thread_time() - cpu0, "wall": time.perf_counter() - wall0}


@dataclass
class Evaluation:
    fitness: np.ndarray
    cpu: float  # summed over tasks
    wall: float  # seconds in the map call
    task_wall: list[float]  # seconds inside each task


def evaluate(
    genes: np.ndarray, seeds: Sequence[int], config: tk.TaskConfig, map_fn=map, chunks=1
) -> Evaluation:
    """Evaluate a population in `chunks` pieces with `map_fn(evaluate_chunk, ...)`."""
    parts = np.array_split(np.asarray(genes, dtype=float), max(1, min(int(chunks), len(genes))))
    n = len(parts)
    t0 = time.perf_counter()
    out = list(map_fn(evaluate_chunk, parts, [list(seeds)] * n, [config] * n))
    wall = time.perf_counter() - t0
    fitness = np.concatenate([o["fitness"] for o in out])
    if fitness.shape != (len(genes),) or not np.all(np.isfinite(fitness)):
        raise EvolutionError(f"evaluation returned unusable fitness values {fitness!r}")
    return Evaluation(fitness, float(sum(o["cpu"] for o in out)), wall, [o["wall"] for o in out])


# ----------------------------------------------------------------------------------------------
# Random states that DEAP reads from module globals, switched in and out around each use
@contextmanager
def _python_random(holder) -> Iterator[None]:
    outer = random.getstate()
    random.setstate(holder.py_random)
    try:
        yield
    finally:
        holder.py_random = random.getstate()
        random.setstate(outer)


@contextmanager
def _numpy_legacy_random(holder) -> Iterator[None]:
    # deap.cma samples from numpy's legacy global generator: switch the run's state in and out
    outer = np.random.get_state(legacy=False)  # noqa: NPY002
    np.random.set_state(holder.np_legacy)  # noqa: NPY002
    try:
        yield
    finally:
        holder.np_legacy = np.random.get_state(legacy=False)  # noqa: NPY002
        np.random.set_state(outer)  # noqa: NPY002


# ----------------------------------------------------------------------------------------------
# The GA (DEAP operators with the SPEC's parameters)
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


def _individuals(genes: np.ndarray, fitness: np.ndarray | None = None) -> list:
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
    pop = _individuals(genes, fitness)
    elite = [toolbox.clone(ind) for ind in toolbox.elite(pop, params.elitism)]
    chosen = toolbox.select(pop, len(pop) - params.elitism)
    # varAnd clones, crosses consecutive pairs with probability cxpb, and mutates every
    # individual (mutpb = 1: mutGaussian itself draws each gene with probability indpb)
    offspring = algorithms.varAnd(chosen, toolbox, cxpb=params.crossover, mutpb=1.0)
    return np.array(elite + offspring, dtype=float).reshape(len(pop), ctl.N_GENES)


# ----------------------------------------------------------------------------------------------
# Run state and its checkpoint
@dataclass
class RunState:
    """Everything a run needs to go on; what the checkpoint holds."""

    identity: dict
    generation: int = 0  # completed generations
    # GA: the genotypes to evaluate next (CMA-ES samples them from the strategy instead)
    population: np.ndarray = field(default_factory=lambda: np.zeros((0, ctl.N_GENES)))
    evaluated: np.ndarray = field(default_factory=lambda: np.zeros((0, ctl.N_GENES)))
    evaluated_fitness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    py_random: tuple = ()
    rng: dict = field(default_factory=dict)  # numpy Generator state (bit_generator.state)
    np_legacy: dict | None = None  # numpy RandomState state, for deap.cma
    strategy: Any = None  # deap.cma.Strategy
    best_fitness: float = -math.inf
    best_genes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    best_generation: int = -1
    best_seeds: list = field(default_factory=list)
    best_command: str = ""
    history_best: list = field(default_factory=list)
    history_mean: list = field(default_factory=list)
    elapsed: float = 0.0
    cpu: float = 0.0


def initial_state(params: EvolutionParams, seed: int) -> RunState:
    st = RunState(identity=params.identity(seed))
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_INIT,)))
    py_seed = np.random.SeedSequence(int(seed), spawn_key=(_PYRANDOM,)).generate_state(
        4, dtype=np.uint64
    )
    st.py_random = random.Random(int.from_bytes(py_seed.tobytes(), "little")).getstate()
    if params.algorithm == "ga":
        st.population = rng.uniform(0.0, 1.0, size=(params.population, ctl.N_GENES))
    else:
        centroid = rng.uniform(0.0, 1.0, size=ctl.N_GENES)
        legacy_seed = np.random.SeedSequence(int(seed), spawn_key=(_LEGACY,)).generate_state(1)[0]
        st.np_legacy = np.random.RandomState(int(legacy_seed)).get_state(legacy=False)
        st.strategy = cma.Strategy(
            centroid=centroid, sigma=params.cmaes_sigma, lambda_=params.population
        )
    st.rng = rng.bit_generator.state
    return st


def _strategy_to_arrays(strategy) -> tuple[dict, dict]:
    arrays, scalars = {}, {}
    for key, value in vars(strategy).items():
        if isinstance(value, np.ndarray):
            arrays[f"cma_{key}"] = value
        elif isinstance(value, bool | int | float | np.integer | np.floating):
            scalars[key] = value.item() if isinstance(value, np.generic) else value
        elif key == "params":
            scalars["params"] = {k: v for k, v in value.items() if isinstance(v, int | float | str)}
    return arrays, scalars


def _strategy_from_arrays(arrays: dict, scalars: dict):
    s = cma.Strategy(centroid=arrays["cma_centroid"], sigma=scalars["sigma"], **scalars["params"])
    for key, value in scalars.items():
        if key != "params":
            setattr(s, key, value)
    for key, value in arrays.items():
        setattr(s, key[len("cma_") :], np.array(value))
    return s


def save_checkpoint(path: Path, st: RunState) -> None:
    """Write the run state atomically (.npz, no pickled objects)."""
    version, key, gauss_next = st.py_random
    meta = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "swarmjoco_version": swarmjoco.__version__,
        "identity": st.identity,
        "fingerprint": fingerprint(st.identity),
        "generation": st.generation,
        "py_random_version": version,
        "py_gauss_next": gauss_next,
        "rng": st.rng,
        "best_fitness": st.best_fitness if math.isfinite(st.best_fitness) else None,
        "best_generation": st.best_generation,
        "best_seeds": st.best_seeds,
        "best_command": st.best_command,
        "history_best": st.history_best,
        "history_mean": st.history_mean,
        "elapsed": st.elapsed,
        "cpu": st.cpu,
    }
    arrays = {
        "population": st.population,
        "evaluated": st.evaluated,
        "evaluated_fitness": st.evaluated_fitness,
        "best_genes": st.best_genes,
        "py_random_key": np.array(key, dtype=np.int64),
    }
    if st.np_legacy is not None:
        legacy = dict(st.np_legacy)
        inner = legacy.pop("state")
        arrays["np_legacy_key"] = np.asarray(inner["key"], dtype=np.uint32)
        meta["np_legacy"] = {**legacy, "pos": int(inner["pos"])}
    if st.strategy is not None:
        cma_arrays, cma_scalars = _strategy_to_arrays(st.strategy)
        arrays.update(cma_arrays)
        meta["cma"] = cma_scalars
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta, allow_nan=False)), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: Path) -> RunState:
    """Read a checkpoint, or raise EvolutionError saying why it cannot be used."""
    hint = (
        "it was left untouched: move it (or its folder) away to start afresh, "
        "or choose another --out"
    )
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")[()]))
        if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
            raise EvolutionError(f"{path}: not a swarmjoco evolution checkpoint; {hint}")
        if meta.get("format_version") != CHECKPOINT_VERSION:
            raise EvolutionError(
                f"{path}: checkpoint format {meta.get('format_version')!r} is not the supported "
                f"{CHECKPOINT_VERSION}; {hint}"
            )
        st = RunState(identity=meta["identity"])
        if fingerprint(st.identity) != meta["fingerprint"]:
            raise EvolutionError(
                f"{path}: checkpoint parameters do not match its fingerprint; {hint}"
            )
        st.generation = int(meta["generation"])
        st.population = np.asarray(data["population"], dtype=float)
        st.evaluated = np.asarray(data["evaluated"], dtype=float)
        st.evaluated_fitness = np.asarray(data["evaluated_fitness"], dtype=float)
        st.best_genes = np.asarray(data["best_genes"], dtype=float)
        key = tuple(int(x) for x in data["py_random_key"])
        st.py_random = (int(meta["py_random_version"]), key, meta["py_gauss_next"])
        random.Random().setstate(st.py_random)  # validates
        st.rng = meta["rng"]
        np.random.Generator(np.random.PCG64()).bit_generator.state = st.rng  # validates
        if "np_legacy" in meta:
            legacy = dict(meta["np_legacy"])
            pos = legacy.pop("pos")
            st.np_legacy = {**legacy, "state": {"key": data.pop("np_legacy_key"), "pos": pos}}
            np.random.RandomState().set_state(st.np_legacy)  # validates
        if "cma" in meta:
            cma_arrays = {k: v for k, v in data.items() if k.startswith("cma_")}
            st.strategy = _strategy_from_arrays(cma_arrays, meta["cma"])
        st.best_fitness = -math.inf if meta["best_fitness"] is None else float(meta["best_fitness"])
        st.best_generation = int(meta["best_generation"])
        st.best_seeds = list(meta["best_seeds"])
        st.best_command = str(meta["best_command"])
        st.history_best = [float(x) for x in meta["history_best"]]
        st.history_mean = [float(x) for x in meta["history_mean"]]
        st.elapsed, st.cpu = float(meta["elapsed"]), float(meta["cpu"])
    except EvolutionError:
        raise
    except Exception as exc:  # zip, JSON, key, shape or state errors: all mean "unusable"
        raise EvolutionError(
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc}); {hint}"
        ) from None
    n = st.identity.get("population")
    problems = []
    if st.identity.get("algorithm") == "ga" and st.population.shape != (n, ctl.N_GENES):
        problems.append(f"population shape {st.population.shape}")
    if len(st.history_best) != st.generation or len(st.history_mean) != st.generation:
        problems.append("history length")
    if st.population.size and not np.all((st.population >= 0) & (st.population <= 1)):
        problems.append("genes outside [0, 1]")
    if problems:
        raise EvolutionError(f"{path}: inconsistent checkpoint ({', '.join(problems)}); {hint}")
    return st


# ----------------------------------------------------------------------------------------------
# Algorithms: ask for the genotypes to evaluate, tell their fitness
class GeneticAlgorithm:
    def __init__(self, params: EvolutionParams):
        self.params = params
        self.toolbox = make_toolbox(params)

    def ask(self, st: RunState) -> np.ndarray:
        return st.population

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        with _python_random(st):
            st.population = breed(self.toolbox, genes, fitness, self.params)
        return {}


class CMAES:
    def __init__(self, params: EvolutionParams):
        self.params = params
        self._samples: np.ndarray | None = None

    def ask(self, st: RunState) -> np.ndarray:
        with _numpy_legacy_random(st):
            samples = st.strategy.generate(creator.SwarmjocoGenotype)
        self._samples = np.array(samples, dtype=float)
        return np.clip(self._samples, 0.0, 1.0)

    def tell(self, st: RunState, genes: np.ndarray, fitness: np.ndarray) -> dict:
        excess = np.sum((self._samples - genes) ** 2, axis=1)
        ranked = np.asarray(fitness) - self.params.cmaes_penalty * excess
        pop = _individuals(self._samples, ranked)
        st.strategy.update(pop)
        self._samples = None
        return {"sigma": float(st.strategy.sigma)}


def make_algorithm(params: EvolutionParams):
    return GeneticAlgorithm(params) if params.algorithm == "ga" else CMAES(params)


# ----------------------------------------------------------------------------------------------
# A run folder
@dataclass
class GenerationReport:
    """What one generation cost, for progress displays and benchmarks (seconds)."""

    run: int
    record: dict
    generation_wall: float  # the whole generation, writes included
    evaluation_wall: float  # inside the map call
    task_wall: list  # inside each evaluation task
    cpu: float  # evaluation CPU, summed over tasks
    chunks: int


@dataclass
class RunResult:
    run: int
    seed: int
    directory: Path
    generations: int
    best_fitness: float
    best_generation: int
    stopped: str  # "generations", "cpu_seconds" or "already complete"


def _json_line(obj: dict) -> bytes:
    return (json.dumps(obj, allow_nan=False) + "\n").encode()


def read_log(path: str | Path) -> list[dict]:
    """The complete lines of an evolution.jsonl (a torn last line is ignored)."""
    data = Path(path).read_bytes()
    lines = data.split(b"\n")[:-1]  # the part after the last newline is not a complete line
    return [json.loads(line) for line in lines]


def _is_stale_tmp(name: str) -> bool:
    return (
        name.startswith(".")
        and name.endswith(".tmp")
        and any(name.startswith(f".{f}.") for f in OUR_FILES)
    )


class RunFolder:
    """One run's folder: checks it (prepare), then evolves it generation by generation."""

    def __init__(self, directory: Path, index: int, settings: Settings, command: str):
        self.dir = Path(directory)
        self.index = index
        self.seed = settings.seed + index
        self.settings = settings
        self.params = settings.params
        self.command = command
        self.identity = self.params.identity(self.seed)
        self.state: RunState | None = None
        self.log_fix: bytes | None = None  # the log to write back on resume, if it had extra lines
        self.session_first_generation = 0

    # -- checks, no writes ---------------------------------------------------------------------
    def prepare(self) -> None:
        d = self.dir
        if d.exists() and not d.is_dir():
            raise EvolutionError(f"{d} exists and is not a folder")
        ckpt = d / CHECKPOINT
        if not ckpt.exists():
            others = (
                [p.name for p in d.iterdir() if not _is_stale_tmp(p.name)] if d.exists() else []
            )
            if others:
                raise EvolutionError(
                    f"{d} holds {', '.join(sorted(others)[:3])} but no {CHECKPOINT}: it is not a "
                    "swarmjoco evolution run (or it was damaged); move it away or choose "
                    "another --out"
                )
            return
        st = load_checkpoint(ckpt)
        if st.identity != self.identity:
            diff = _differences(st.identity, self.identity)
            raise EvolutionError(
                f"{d} holds a run with other parameters ({'; '.join(diff)}): use the same "
                "parameters to resume it, or another --out for a new run"
            )
        self._check_log(st)
        self.state = st

    def _check_log(self, st: RunState) -> None:
        path = self.dir / LOG
        n = st.generation
        if not path.exists():
            if n:
                raise EvolutionError(
                    f"{path} is missing but the checkpoint has {n} generations; restore it "
                    "or start afresh elsewhere"
                )
            return
        data = path.read_bytes()
        lines = data.split(b"\n")
        complete = lines[:-1]
        if len(complete) < n:
            raise EvolutionError(
                f"{path} has {len(complete)} generations but the checkpoint {n}: the log "
                "was edited or truncated; restore it or start afresh in another --out"
            )
        for i in range(n):
            try:
                obj = json.loads(complete[i])
                ok = (
                    obj["generation"] == i
                    and obj["best"] == st.history_best[i]
                    and obj["mean"] == st.history_mean[i]
                )
            except (ValueError, KeyError, TypeError):
                ok = False
            if not ok:
                raise EvolutionError(
                    f"{path}: line {i + 1} does not match the checkpoint; the log is not this run's"
                )
        if len(complete) > n or lines[-1]:
            self.log_fix = b"".join(line + b"\n" for line in complete[:n])

    # -- writes ----------------------------------------------------------------------------------
    def open(self) -> None:
        """Create or repair the folder so that it agrees with its checkpoint."""
        self.dir.mkdir(parents=True, exist_ok=True)
        for p in self.dir.iterdir():
            if _is_stale_tmp(p.name):
                p.unlink(missing_ok=True)
        if self.state is None:
            self.state = initial_state(self.params, self.seed)
            save_checkpoint(self.dir / CHECKPOINT, self.state)
            (self.dir / LOG).unlink(missing_ok=True)
            atomic_write_bytes(self.dir / LOG, b"")
            return
        if self.log_fix is not None:
            atomic_write_bytes(self.dir / LOG, self.log_fix)
            self.log_fix = None
        if self.state.generation:
            self._write_best()

    def done(self) -> str | None:
        """Why the run is complete ("generations" or "cpu_seconds"), or None."""
        st, s = self.state, self.settings
        if s.generations is not None and st.generation >= s.generations:
            return "generations"
        if s.cpu_seconds is not None and st.cpu >= s.cpu_seconds:
            return "cpu_seconds"
        return None

    def _write_best(self) -> None:
        st = self.state
        meta = {
            "fitness": st.best_fitness,
            "generation": st.best_generation,
            "run": self.index,
            "seed": self.seed,
            "algorithm": self.params.algorithm,
            "trial_seeds": st.best_seeds,
            "command": st.best_command,
            "version": swarmjoco.__version__,
            "fingerprint": fingerprint(self.identity),
            "config": {**self.settings.to_dict(), "seed": self.seed},
        }
        ctl.save_genotype(self.dir / BEST, st.best_genes, **meta)

    def step(self, algo, map_fn, session_start: float, elapsed0: float) -> GenerationReport:
        """Evaluate one generation, then log it, update best.json and replace the checkpoint."""
        t0 = time.perf_counter()
        st, p = self.state, self.params
        g = st.generation
        seeds = trial_seeds(self.seed, g, p.trials)
        genes = algo.ask(st)
        chunks = int(getattr(map_fn, "parallelism", 1))
        ev = evaluate(genes, seeds, p.task, map_fn, chunks)
        extra = algo.tell(st, genes, ev.fitness)
        f = ev.fitness
        ib = int(np.argmax(f))
        st.cpu += ev.cpu
        st.elapsed = elapsed0 + (time.perf_counter() - session_start)
        record = {
            "generation": g,
            "best": float(f[ib]),
            "mean": float(np.mean(f)),
            "std": float(np.std(f)),
            "min": float(np.min(f)),
            "elapsed_seconds": st.elapsed,
            "cpu_seconds": st.cpu,
            **extra,
            "seeds": seeds,
            "genes": [float(x) for x in genes[ib]],
        }
        st.generation = g + 1
        st.evaluated, st.evaluated_fitness = np.array(genes, dtype=float), f
        st.history_best.append(record["best"])
        st.history_mean.append(record["mean"])
        with open(self.dir / LOG, "ab") as fh:
            fh.write(_json_line(record))
            fh.flush()
            os.fsync(fh.fileno())
        if record["best"] > st.best_fitness:
            st.best_fitness, st.best_generation = record["best"], g
            st.best_genes, st.best_seeds = np.array(genes[ib], dtype=float), seeds
            st.best_command = self.command
            self._write_best()
        save_checkpoint(self.dir / CHECKPOINT, st)
        return GenerationReport(
            self.index, record, time.perf_counter() - t0, ev.wall, ev.task_wall, ev.cpu, chunks
        )

    def plot(self) -> None:
        st = self.state
        plot_fitness(
            self.dir / PLOT,
            {f"run {self.index} (seed {self.seed})": (st.history_best, st.history_mean)},
            mean=True,
        )


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} there, {b!r} here")
    return out


def run_directory(out: Path, index: int) -> Path:
    return Path(out) / f"run-{index:02d}"


# ----------------------------------------------------------------------------------------------
# Plots (matplotlib's Agg through Figure: no pyplot, no global backend)
def plot_fitness(path: Path, curves: dict, mean: bool = False) -> None:
    """Best (and mean) fitness per generation; one colour per run, like the paper's Fig. 4."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    for i, (label, (best, avg)) in enumerate(curves.items()):
        colour = f"C{i % 10}"
        x = np.arange(len(best))
        dot = "." if len(best) <= 50 else None  # short runs: show the points
        ax.plot(x, best, color=colour, lw=1.2, marker=dot, label=f"{label} best" if mean else label)
        if mean:
            ax.plot(
                x, avg, color=colour, lw=1.0, ls="--", marker=dot, alpha=0.7, label=f"{label} mean"
            )
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (cm, mean of the trials)")
    ax.set_title("best group per generation" + (" and population mean" if mean else ""))
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=7, ncols=2 if len(curves) > 5 else 1)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(Path(path), buf.getvalue())


# ----------------------------------------------------------------------------------------------
# The job
PLOT_INTERVAL = 30.0  # s of wall time between two refreshes of fitness.png during a run


def prepare(out: str | Path, settings: Settings, command: str = "") -> list[RunFolder]:
    """Check every run folder of `out` against `settings`; raise before any work if one is bad."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise EvolutionError(f"--out {out} exists and is not a folder")
    folders = [RunFolder(run_directory(out, k), k, settings, command) for k in range(settings.runs)]
    for f in folders:
        f.prepare()
    return folders


def evolve(
    out: str | Path,
    settings: Settings,
    map: Callable | None = None,  # noqa: A002 - DEAP's name for it
    command: str = "",
    progress: bool = True,
    observer: Callable[[GenerationReport], None] | None = None,
    folders: list[RunFolder] | None = None,
) -> list[RunResult]:
    """Run (or resume) `settings.runs` evolutions into `out/run-XX/`.

    Args:
      out: the output folder.
      settings: parameters, seed, stopping rules (workers/scheduler are the caller's business:
        pass the matching `map`, e.g. from `evaluation_map`).
      map: a map(func, *iterables) for evaluation tasks; it may have a `parallelism` attribute
        (the number of chunks per generation). Default: this process.
      command: the command line, recorded in best.json.
      progress: show a tqdm bar per run on stderr.
      observer: called with a GenerationReport after every generation.
      folders: the result of `prepare(out, settings, command)` if already done.
    """
    map_fn = map if map is not None else SerialMap()
    if folders is None:
        folders = prepare(out, settings, command)
    results = []
    for folder in folders:
        results.append(
            _evolve_run(folder, make_algorithm(settings.params), map_fn, progress, observer)
        )
        if settings.runs > 1:
            plot_fitness(
                Path(out) / PLOT,
                {
                    f"run {f.index}": (f.state.history_best, f.state.history_mean)
                    for f in folders
                    if f.state
                },
            )
    return results


def _result(folder: RunFolder, stopped: str) -> RunResult:
    st = folder.state
    return RunResult(
        folder.index,
        folder.seed,
        folder.dir,
        st.generation,
        st.best_fitness,
        st.best_generation,
        stopped,
    )


def _evolve_run(folder: RunFolder, algo, map_fn, progress: bool, observer) -> RunResult:
    from tqdm import tqdm

    folder.open()
    st, s = folder.state, folder.settings
    folder.session_first_generation = st.generation
    stopped = folder.done()
    if stopped is not None:
        folder.plot()
        return _result(folder, "already complete")
    bar = tqdm(
        total=s.generations,
        initial=st.generation,
        desc=f"{folder.dir.name}",
        unit="gen",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    start, elapsed0, cpu0 = time.perf_counter(), st.elapsed, st.cpu
    last_plot = time.perf_counter()
    try:
        while stopped is None:
            rep = folder.step(algo, map_fn, start, elapsed0)
            stopped = folder.done()
            bar.update(1)
            bar.set_postfix_str(
                f"gen {rep.record['generation']} best {rep.record['best']:.2f} "
                f"mean {rep.record['mean']:.2f} left {_time_left(folder, start, cpu0)}"
            )
            if observer is not None:
                observer(rep)
            if stopped is None and time.perf_counter() - last_plot > PLOT_INTERVAL:
                folder.plot()
                last_plot = time.perf_counter()
    finally:
        bar.close()
    folder.plot()
    return _result(folder, stopped)


def _time_left(folder: RunFolder, start: float, cpu0: float) -> str:
    """Wall time left at this session's pace: to the generation limit or the CPU budget."""
    st, s = folder.state, folder.settings
    wall = time.perf_counter() - start
    options = []
    if s.generations is not None:
        done_here = max(1, st.generation - folder.session_first_generation)
        options.append(wall / done_here * max(0, s.generations - st.generation))
    if s.cpu_seconds is not None and st.cpu > cpu0:
        options.append(wall * max(0.0, s.cpu_seconds - st.cpu) / (st.cpu - cpu0))
    if not options:
        return "?"
    secs = int(round(min(options)))
    return f"{secs // 3600}:{secs % 3600 // 60:02d}:{secs % 60:02d}"


# ----------------------------------------------------------------------------------------------
# Cost of evolution (scripts/bench_evolution.py; docs/performance.md)
def benchmark(
    population: int = 80,
    cycles: int = 4000,
    generations: int = 3,
    workers: int = 2,
    backends: Sequence[str] = ("serial", "processes", "dask"),
    algorithm: str = "ga",
    seed: int = 0,
) -> dict:
    """Seconds per generation and the share of a generation spent outside evaluation.

    Each backend evolves the same run (same seed, so the same trials) in a temporary folder;
    generation 0 (pool start, scene build) is reported apart and left out of the means.
    Per generation: `ga_overhead` = (generation - evaluation) / generation: selection, variation,
    log, best.json, checkpoint; `map_overhead` = (evaluation - longest task) / generation: sending
    chunks and gathering results (process pool or Dask); `imbalance` = longest task / mean task - 1.
    """
    import tempfile

    if generations < 2:
        raise EvolutionError("benchmark needs generations >= 2 (generation 0 is warm-up)")
    settings = build_settings(
        None,
        {
            "population": population,
            "cycles": cycles,
            "generations": generations,
            "seed": seed,
            "algorithm": algorithm,
        },
    )
    out: dict[str, Any] = {
        "population": population,
        "trials": settings.params.trials,
        "cycles": cycles,
        "generations": generations,
        "workers": workers,
        "cpu_count": os.cpu_count(),
        "backends": {},
    }
    for backend in backends:
        if backend == "serial":
            ctx, n = evaluation_map(1), 1
        elif backend == "processes":
            ctx, n = evaluation_map(workers), workers
        elif backend == "dask":
            ctx, n = evaluation_map(workers, "local"), workers
        else:
            raise EvolutionError(f"unknown backend {backend!r}: serial, processes or dask")
        reports: list[GenerationReport] = []
        with tempfile.TemporaryDirectory() as tmp, ctx as map_fn:
            evolve(tmp, settings, map=map_fn, progress=False, observer=reports.append)
        steady = reports[1:]
        gen = np.array([r.generation_wall for r in steady])
        ev = np.array([r.evaluation_wall for r in steady])
        longest = np.array([max(r.task_wall) for r in steady])
        mean_task = np.array([np.mean(r.task_wall) for r in steady])
        out["backends"][backend] = {
            "workers": n,
            "seconds_per_generation": float(gen.mean()),
            "evaluation_seconds": float(ev.mean()),
            "cpu_seconds_per_generation": float(np.mean([r.cpu for r in steady])),
            "ga_overhead": float(np.mean((gen - ev) / gen)),
            "ga_overhead_seconds": float(np.mean(gen - ev)),
            "map_overhead": float(np.mean((ev - longest) / gen)),
            "map_overhead_seconds": float(np.mean(ev - longest)),
            "imbalance": float(np.mean(longest / mean_task - 1.0)),
            "first_generation_seconds": float(reports[0].generation_wall),
            "best": [r.record["best"] for r in reports],
        }
    b = out["backends"]
    if "serial" in b:
        for v in b.values():
            v["speedup"] = b["serial"]["seconds_per_generation"] / v["seconds_per_generation"]
    if "dask" in b and "processes" in b:
        d, p = b["dask"]["seconds_per_generation"], b["processes"]["seconds_per_generation"]
        out["dask_vs_processes_overhead"] = (d - p) / d
    return out

"""Evolution parameters: what decides a run's results, how long it runs, the TOML config file."""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swarmjoco.controllers import ctrnn
from swarmjoco.errors import ParameterError
from swarmjoco.symmetry import SYMMETRIES, search_dimension
from swarmjoco.task import EVOLUTION, POSTEVALUATION_CYCLES, TaskConfig, task_fields

ALGORITHMS = ("ga", "cmaes", "openai-es", "cma-mae", "nsga2")
RESTARTS = ("none", "ipop", "bipop")
# a genotype's fitness from its trials: the paper's mean over all of them, or the lower of its
# Env. L mean and its Env. R mean (a search setting: a group that makes one turn only scores
# what it scores in the other environment; docs/search.md)
FITNESS_OVER_ENVS = ("mean", "worse")
# genotypes per generation when `population` is not given: the paper's 80 for the GA, pycma's
# 4 + floor(3 ln 84) = 17 for CMA-ES, evorobotpy2's 20 antithetic pairs for OpenAI-ES; CMA-MAE's
# emitters sample 80 (plus mae_resamples re-evaluations), NSGA-II 40 parents + 40 offspring
DEFAULT_POPULATION = {
    "ga": 80,
    "cmaes": 4 + int(3 * math.log(84)),
    "openai-es": 40,
    "cma-mae": 80,
    "nsga2": 80,
}
# CMA-MAE's archive axes (docs/search.md, cma-mae): a genotype descriptor and its range; the
# turn contingency's bins follow the trials (one per multiple of 1/(trials/2)), the others have
# mae_bins bins
MAE_MEASURES = {
    "turn_contingency": (-1.0, 1.0),
    "eta_emitted": (0.0, 1.0),
    "eta_IR": (0.0, 1.0),
    "eta_AL": (0.0, 1.0),
    "cohesive_share": (0.0, 1.0),
    "al_ahead": (-0.3, 0.3),
}
DEFAULT_ELITISM = 3  # the paper's (sec. 7)
DEFAULT_GENERATIONS = 3  # when neither generations nor cpu_seconds is given: a short visible run
# The "checkpoint_version" of a run's identity (so named since the first runs, and in every
# fingerprint): the version of the rules its results follow (bumping it would refuse every
# earlier run). The checkpoint's file layout has a version of its own (checkpoint.py), and so
# has the scheme that makes the identity and its fingerprint (FINGERPRINT_SCHEMES, below).
RESULTS_VERSION = 1
# The fingerprint scheme of new runs; the checkpoint records each run's ("fingerprint_version").
FINGERPRINT_VERSION = 1


class EvolutionError(ParameterError):
    """A user-fixable problem with an evolution: bad parameters, a foreign or damaged run folder
    (its text may name parameters: swarmjoco.errors)."""


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise EvolutionError(f"{name} must be an integer, not {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise EvolutionError(f"{name} must be {rng}, not {value}")
    return int(value)


def check_float(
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


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise EvolutionError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
    return value


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise EvolutionError(f"{name} must be true or false, not {value!r}")
    return value


@dataclass(frozen=True)
class EvolutionParams:
    """Everything that decides a run's results besides its seed (docs/search.md).

    Keys are grouped by algorithm; only the chosen algorithm's keys enter a run's identity.
    """

    algorithm: str = "ga"
    population: int | None = None  # genotypes per generation; None: DEFAULT_POPULATION
    trials: int = 12  # per genotype and generation; the first half in Env. L
    fitness_over_envs: str = "mean"  # FITNESS_OVER_ENVS; "mean" is the paper's
    # where the search starts (84 genes in [0, 1]); None: at random, the paper's. The GA's first
    # individual (the others are it mutated), CMA-ES's first mean, OpenAI-ES's centre.
    initial_genotype: tuple[float, ...] | None = None
    # the genotypes searched: "none" (the paper's: all 84 genes free) or "mirror" (only
    # mirror-symmetric genotypes, 46 free genes: swarmjoco.symmetry, docs/search.md)
    symmetry: str = "none"
    # symmetry "release" (CMA-ES only): the first step in the 38 antisymmetric directions of the
    # release coordinates, as a multiple of cmaes_sigma (docs/search.md, The release)
    release_ratio: float = 0.1
    # ga: the paper's (sec. 7); None: DEFAULT_ELITISM, or population - 1 if that is fewer
    elitism: int | None = None
    crossover: float = 0.3  # probability per pair (tools.cxOnePoint)
    mutation_sigma: float = 0.1  # tools.mutGaussian
    mutation_indpb: float = 0.15  # probability per gene
    # cmaes: pycma
    cmaes_sigma: float = 0.25  # initial step size, in gene units (genes span [0, 1])
    cmaes_diagonal: bool = False  # separable CMA-ES (diagonal covariance)
    cmaes_restarts: str = "ipop"  # "none", "ipop" or "bipop"
    cmaes_stagnation: int | None = None  # pycma's tolstagnation; None: pycma's default
    cmaes_max_restarts: int = 9
    # openai-es: Salimans et al. 2017 as in evorobotpy2
    es_sigma: float = 0.02  # sample noise, in gene units
    es_learning_rate: float = 0.01  # Adam step size
    es_weight_decay: float = 0.005  # L2 pull of the centre towards the middle of each gene range
    # cma-mae: pyribs (ribs), a grid archive over two descriptors, CMA-ES emitters
    mae_measures: tuple[str, ...] = ("turn_contingency", "eta_emitted")  # MAE_MEASURES keys
    mae_bins: int = 10  # bins of an archive axis other than the turn contingency
    mae_emitters: int = 5  # CMA-ES emitters; population is split evenly among them
    mae_sigma: float = 0.25  # the emitters' initial step size, in gene units
    mae_learning_rate: float = 0.01  # CMA-MAE's archive learning rate alpha (1: CMA-ME)
    mae_resamples: int = 16  # elites and challengers re-evaluated per generation
    mae_max_evaluations: int = 8  # evaluations an elite's mean is taken over, at most
    # nsga2: DEAP's selNSGA2 with the GA's operators (crossover, mutation_sigma, mutation_indpb)
    nsga2_k: int = 15  # nearest neighbours of the behavioural-diversity objective
    nsga2_archive_add: int = 2  # offspring added to the behaviour archive per generation
    nsga2_archive_size: int = 1000  # the archive keeps its newest entries
    task: TaskConfig = EVOLUTION

    def __post_init__(self) -> None:
        check_choice("algorithm", self.algorithm, ALGORITHMS)
        check_choice("symmetry", self.symmetry, SYMMETRIES)
        if self.population is None:
            default = DEFAULT_POPULATION[self.algorithm]
            if self.algorithm == "cmaes":  # pycma's 4 + floor(3 ln n) for the searched n
                default = 4 + int(3 * math.log(search_dimension(self.symmetry)))
            object.__setattr__(self, "population", default)
        check_int("population", self.population, 2)
        check_float("release_ratio", self.release_ratio, 0.0, 1.0, open_low=True)
        if self.symmetry == "release" and self.algorithm != "cmaes":
            raise EvolutionError(
                f"symmetry release needs algorithm cmaes (its step per direction), not "
                f"{self.algorithm!r}"
            )
        if self.algorithm == "openai-es" and self.population % 2:
            raise EvolutionError(
                f"population must be even for openai-es (antithetic pairs), not {self.population}"
            )
        check_int("trials", self.trials, 2)
        if self.trials % 2:
            raise EvolutionError(
                f"trials must be even (half in Env. L, half in Env. R), not {self.trials}"
            )
        check_choice("fitness_over_envs", self.fitness_over_envs, FITNESS_OVER_ENVS)
        if self.initial_genotype is not None:
            try:
                genes = ctrnn.validate_genes(self.initial_genotype, source="initial_genotype")
            except ctrnn.GenotypeError as exc:
                raise EvolutionError(str(exc)) from None
            object.__setattr__(self, "initial_genotype", tuple(float(x) for x in genes))
        if self.elitism is None:  # the default never refuses a small population
            object.__setattr__(self, "elitism", min(DEFAULT_ELITISM, self.population - 1))
        check_int("elitism", self.elitism, 0, self.population - 1)
        check_float("crossover", self.crossover, 0.0, 1.0)
        check_float("mutation_sigma", self.mutation_sigma, 0.0)
        check_float("mutation_indpb", self.mutation_indpb, 0.0, 1.0)
        check_float("cmaes_sigma", self.cmaes_sigma, 0.0, 1.0, open_low=True)
        check_bool("cmaes_diagonal", self.cmaes_diagonal)
        check_choice("cmaes_restarts", self.cmaes_restarts, RESTARTS)
        if self.cmaes_stagnation is not None:
            check_int("cmaes_stagnation", self.cmaes_stagnation, 1)
        check_int("cmaes_max_restarts", self.cmaes_max_restarts, 0)
        check_float("es_sigma", self.es_sigma, 0.0, 1.0, open_low=True)
        check_float("es_learning_rate", self.es_learning_rate, 0.0, open_low=True)
        check_float("es_weight_decay", self.es_weight_decay, 0.0)
        self._check_cma_mae()
        self._check_nsga2()
        if not isinstance(self.task, TaskConfig):
            raise EvolutionError("task must be a swarmjoco.task.TaskConfig")
        if self.task.mode != "evolution":
            raise EvolutionError(f"task.mode must be 'evolution' to evolve, not {self.task.mode!r}")
        if self.task.controller != "ctrnn":  # the heuristic's rules are written, not evolved
            raise EvolutionError(
                f"task.controller must be 'ctrnn' to evolve, not {self.task.controller!r}"
            )

    def _check_cma_mae(self) -> None:
        m = self.mae_measures
        if isinstance(m, str) or not isinstance(m, list | tuple) or len(m) != 2:
            raise EvolutionError(
                f"mae_measures must be two of {', '.join(MAE_MEASURES)}, not {m!r}"
            )
        for name in m:
            check_choice("mae_measures", name, tuple(MAE_MEASURES))
        if m[0] == m[1]:
            raise EvolutionError(f"mae_measures must be two different descriptors, not {m!r}")
        object.__setattr__(self, "mae_measures", tuple(m))
        check_int("mae_bins", self.mae_bins, 2, 1000)
        check_int("mae_emitters", self.mae_emitters, 1)
        check_float("mae_sigma", self.mae_sigma, 0.0, 1.0, open_low=True)
        check_float("mae_learning_rate", self.mae_learning_rate, 0.0, 1.0, open_low=True)
        check_int("mae_resamples", self.mae_resamples, 0)
        check_int("mae_max_evaluations", self.mae_max_evaluations, 1)
        if self.algorithm == "cma-mae" and (
            self.population % self.mae_emitters or self.population // self.mae_emitters < 2
        ):
            raise EvolutionError(
                f"population ({self.population}) must be a multiple of mae_emitters "
                f"({self.mae_emitters}) with at least 2 samples per emitter"
            )

    def _check_nsga2(self) -> None:
        check_int("nsga2_k", self.nsga2_k, 1)
        check_int("nsga2_archive_add", self.nsga2_archive_add, 0)
        check_int("nsga2_archive_size", self.nsga2_archive_size, 0)
        if self.algorithm == "nsga2" and self.population % 8:
            raise EvolutionError(
                "population must be a multiple of 8 for nsga2 (half parents, half offspring; "
                f"DEAP's selTournamentDCD takes the parents in fours), not {self.population}"
            )

    def identity(self, seed: int, version: int = FINGERPRINT_VERSION) -> dict:
        """The parameters a run's results depend on (the other algorithms' left out), as
        fingerprint scheme `version` writes them (FINGERPRINT_SCHEMES)."""
        return FINGERPRINT_SCHEMES[check_fingerprint_version(version)].identity(self, seed)


# ----------------------------------------------------------------------------------------------
# A run's identity and fingerprint, by a versioned scheme (docs/search.md, Checkpoint versions).
# The checkpoint records the version that made them; a run is checked and resumed by that
# version's functions, so that a later scheme never changes an earlier run's fingerprint.
# Each algorithm's own parameters in a run's identity, in the identity's order, and the library
# whose sampling is part of its results (its version is in the identity: key, module).
ALGORITHM_KEYS = {
    "ga": ("elitism", "crossover", "mutation_sigma", "mutation_indpb"),
    "cmaes": ("cmaes_sigma", "cmaes_diagonal", "cmaes_restarts", "cmaes_stagnation",
              "cmaes_max_restarts"),
    "cma-mae": ("mae_measures", "mae_bins", "mae_emitters", "mae_sigma", "mae_learning_rate",
                "mae_resamples", "mae_max_evaluations"),
    "nsga2": ("crossover", "mutation_sigma", "mutation_indpb", "nsga2_k", "nsga2_archive_add",
              "nsga2_archive_size"),
    "openai-es": ("es_sigma", "es_learning_rate", "es_weight_decay"),
}  # fmt: skip
LIBRARY_VERSIONS = {"cmaes": ("pycma", "cma"), "cma-mae": ("ribs", "ribs")}


def _identity_v1(p: EvolutionParams, seed: int) -> dict:
    """Version 1, every run's until now: a key added after the first runs is in the identity
    only where its value differs from the default (fitness_over_envs, initial_genotype, symmetry;
    release_ratio only with symmetry "release"; in the task's dict, TaskConfig.to_dict()'s
    omit_default fields), so that the runs made before it keep their fingerprints."""
    d: dict[str, Any] = {
        "checkpoint_version": RESULTS_VERSION,
        "algorithm": p.algorithm,
        "seed": int(seed),
        "population": p.population,
        "trials": p.trials,
    }
    if p.fitness_over_envs != "mean":  # absent in the paper's setting: earlier runs resume
        d["fitness_over_envs"] = p.fitness_over_envs
    if p.initial_genotype is not None:  # absent when the search starts at random
        d["initial_genotype"] = list(p.initial_genotype)
    if p.symmetry != "none":  # absent in the paper's setting: earlier runs resume
        d["symmetry"] = p.symmetry
    if p.symmetry == "release":
        d["release_ratio"] = p.release_ratio
    for key in ALGORITHM_KEYS[p.algorithm]:
        value = getattr(p, key)
        d[key] = list(value) if isinstance(value, tuple) else value
    if p.algorithm in LIBRARY_VERSIONS:  # its sampling (and archive) are part of the results
        name, module = LIBRARY_VERSIONS[p.algorithm]
        d[name] = importlib.import_module(module).__version__
    d["task"] = p.task.to_dict()
    return d


def _fingerprint_v1(identity: dict) -> str:
    """Version 1: the first 16 hex digits of the SHA-256 of the identity as JSON, keys sorted."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]


class FingerprintScheme(NamedTuple):
    """One version of the scheme: a run's identity from its parameters and seed, and the
    fingerprint of an identity."""

    identity: Callable[[EvolutionParams, int], dict]
    fingerprint: Callable[[dict], str]


FINGERPRINT_SCHEMES = {1: FingerprintScheme(_identity_v1, _fingerprint_v1)}
FINGERPRINT_VERSIONS = tuple(FINGERPRINT_SCHEMES)  # the versions a run may have been made by


def check_fingerprint_version(version: Any) -> int:
    """`version` if it is one of FINGERPRINT_VERSIONS, else EvolutionError."""
    if isinstance(version, bool) or version not in FINGERPRINT_VERSIONS:
        raise EvolutionError(
            f"fingerprint version {version!r} is not one of the supported "
            f"{', '.join(map(str, FINGERPRINT_VERSIONS))} (a newer swarmjoco made it?)"
        )
    return int(version)


def fingerprint(identity: dict, version: int = FINGERPRINT_VERSION) -> str:
    """A run's fingerprint: its identity's digest, by fingerprint scheme `version`."""
    return FINGERPRINT_SCHEMES[check_fingerprint_version(version)].fingerprint(identity)


def genotype_digest(genes: list[float]) -> str:
    """A short name for an identity's initial_genotype (its 84 genes are too long to print)."""
    return hashlib.sha256(json.dumps(list(genes)).encode()).hexdigest()[:8]


@dataclass(frozen=True)
class ValidationParams:
    """Champion validation (docs/search.md): when, on how many trials, how long.

    Validation never changes what evolution does, so these are not part of a run's identity.
    The schedule is counted in simulated trial-cycles, not in measured CPU time, so that the same
    seed validates at the same generations on any machine and with any number of workers:
    `interval` CPU-seconds are NOMINAL_TRIAL_CYCLE_SECONDS each.
    """

    interval: float = 900.0  # nominal evaluation CPU-seconds between two validations; 0: never
    repeats: int = 4  # of each start P1..P12 in each environment (96 trials)
    cycles: int = POSTEVALUATION_CYCLES  # per validation trial (the postevaluation's length)

    def __post_init__(self) -> None:
        check_float("validation_interval", self.interval, 0.0)
        check_int("validation_repeats", self.repeats, 1)
        check_int("validation_cycles", self.cycles, 1)


# What one trial-cycle costs on the reference machine (docs/performance.md: 16.7-19.3 us per
# trial-cycle on one core); it converts the validation interval into trial-cycles.
NOMINAL_TRIAL_CYCLE_SECONDS = 17e-6


@dataclass(frozen=True)
class Settings:
    """One `evolve` call: parameters, seeds, stopping rules, validation, where evaluation runs."""

    params: EvolutionParams = field(default_factory=EvolutionParams)
    validation: ValidationParams = field(default_factory=ValidationParams)
    seed: int = 0  # run k uses seed + k
    runs: int = 1
    generations: int | None = None  # total per run; None with cpu_seconds: no generation limit
    cpu_seconds: float | None = None  # evaluation CPU seconds per run (the paper: 86,400)
    workers: int | None = None  # local processes; None: all cores
    scheduler: str | None = None  # a Dask scheduler address, or "local" for a LocalCluster

    def __post_init__(self) -> None:
        check_int("seed", self.seed, 0, 2**63 - 1)
        check_int("runs", self.runs, 1, 1000)
        if self.generations is None and self.cpu_seconds is None:
            object.__setattr__(self, "generations", DEFAULT_GENERATIONS)
        if self.generations is not None:
            check_int("generations", self.generations, 1)
        if self.cpu_seconds is not None:
            object.__setattr__(
                self,
                "cpu_seconds",
                check_float("cpu_seconds", self.cpu_seconds, 0.0, open_low=True),
            )
        if self.workers is not None:
            check_int("workers", self.workers, 1)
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
        if p.symmetry != "release":  # its one use: the files of other runs keep their bytes
            del d["release_ratio"]
        d.update(
            seed=self.seed,
            runs=self.runs,
            generations=self.generations,
            cpu_seconds=self.cpu_seconds,
            validation_interval=self.validation.interval,
            validation_repeats=self.validation.repeats,
            validation_cycles=self.validation.cycles,
        )
        d["task"] = p.task.to_dict()
        return d


PARAM_KEYS = tuple(f.name for f in fields(EvolutionParams) if f.name != "task")
VALIDATION_KEYS = {f"validation_{f.name}": f.name for f in fields(ValidationParams)}
SETTING_KEYS = ("seed", "runs", "generations", "cpu_seconds", "workers", "scheduler")
TASK_KEYS = tuple(f.name for f in task_fields())  # the keys of a config's [task] table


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
    known = set(PARAM_KEYS) | set(SETTING_KEYS) | set(VALIDATION_KEYS) | {"task"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise EvolutionError(
            f"{path}: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))} "
            f"and, in [task], {', '.join(TASK_KEYS)}"
        )
    task = raw.get("task", {})
    if not isinstance(task, dict):
        raise EvolutionError(f"{path}: 'task' must be a table ([task])")
    unknown = sorted(set(task) - set(TASK_KEYS))
    if unknown:
        raise EvolutionError(
            f"{path}: unknown key {unknown[0]!r} in [task]; known: {', '.join(TASK_KEYS)}"
        )
    return raw


def read_initial_genotype(value: Any, base: Path | None) -> tuple[float, ...]:
    """The genes of the genotype file `value` (relative to `base` unless absolute)."""
    if not isinstance(value, str | Path) or not str(value):
        raise EvolutionError(f"initial_genotype must be a genotype file's path, not {value!r}")
    path = Path(value)
    if base is not None and not path.is_absolute():
        path = Path(os.path.normpath(base / path))  # "run/../x.json" though run/ is not made yet
    try:
        genes, _ = ctrnn.load_genotype(path)
    except ctrnn.GenotypeError as exc:
        raise EvolutionError(f"initial_genotype: {exc}") from None
    return tuple(float(x) for x in genes)


def build_settings(config: str | Path | None = None, overrides: dict | None = None) -> Settings:
    """Settings from defaults, then a TOML file, then `overrides` (None values are ignored).

    `overrides` may hold any top-level key and any TaskConfig field (a [task] key). Every value
    is checked here, before any work starts; errors are EvolutionError (a ValueError).
    """
    raw = read_config(config) if config is not None else {}
    if "initial_genotype" in raw:  # a file named relative to the config file's folder
        start = raw["initial_genotype"]
        raw["initial_genotype"] = read_initial_genotype(start, Path(config).parent)
    task = dict(raw.pop("task", {}))
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        if key in TASK_KEYS:
            task[key] = value
        elif key == "initial_genotype":  # a file named relative to the working folder
            raw[key] = read_initial_genotype(value, None)
        elif key in PARAM_KEYS or key in SETTING_KEYS or key in VALIDATION_KEYS:
            raw[key] = value
        else:
            raise EvolutionError(f"unknown setting {key!r}")
    for f in task_fields():  # TOML's true/false, not 1/0, for the switches
        if isinstance(f.default, bool) and f.name in task and not isinstance(task[f.name], bool):
            raise EvolutionError(f"task.{f.name} must be true or false, not {task[f.name]!r}")
    try:
        task_config = replace(EVOLUTION, **task)
    except (TypeError, ValueError) as exc:
        raise EvolutionError(f"task: {exc}") from None
    params = EvolutionParams(**{k: raw[k] for k in PARAM_KEYS if k in raw}, task=task_config)
    validation = ValidationParams(**{v: raw[k] for k, v in VALIDATION_KEYS.items() if k in raw})
    return Settings(
        params=params, validation=validation, **{k: raw[k] for k in SETTING_KEYS if k in raw}
    )

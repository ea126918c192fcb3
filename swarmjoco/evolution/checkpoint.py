"""A run's state and its checkpoint file: everything needed to go on as if never stopped.

`RunState` is the run's: identity, history, best, costs, champion; its `optimiser` field is the
optimiser's state, one class per algorithm (GAState, CMAESState, OpenAIESState, CMAMAEState,
NSGA2State), which the optimisers of swarmjoco.evolution.optimisers take and return at every
call.

The checkpoint is an .npz written atomically after every generation (and once before the first).
Arrays hold the genotypes and the optimiser's vectors; one JSON string ("meta") holds the rest:
the run's identity and fingerprint, completed generations, every random state, the best so far,
the per-generation history, costs, the champion and the machines the run ran on (not part of
its identity: swarmjoco.machine). The CMA-ES state is pycma's own object, pickled into a byte
array with its SHA-256 beside it (which catches a damaged file, not a crafted one). A checkpoint
is data: loading one never runs code from it. The npz is read with allow_pickle=False, and
pycma's bytes only by `restricted_loads`, which builds nothing but the exact pycma and numpy
classes such a state holds (the Python docs' pickle "Restricting Globals", and more: no pycma
class is called, its instances are created bare and their saved attributes written in; the only
calls are numpy's rebuilders of arrays, scalars and dtypes, and `range`) and refuses anything
else in one line.

Versions (docs/search.md, Checkpoint versions). `format_version` is the file's layout: 2 (every
committed run's: all optimisers' states with Python `random`'s), 3 (Python `random`'s state only
where an optimiser draws from it, the GA's and NSGA-II's; `fingerprint_version` recorded); both
are read. `fingerprint_version` is the scheme that made the run's identity and fingerprint
(params.FINGERPRINT_VERSIONS); a format 2 file was made by version 1. The reader checks the
fingerprint with that version's function, and a run resumes under the scheme that made it.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import pickle
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import swarmjoco
from swarmjoco import symmetry
from swarmjoco.controllers import ctrnn
from swarmjoco.errors import Param, parts
from swarmjoco.evolution.params import (
    FINGERPRINT_VERSION,
    EvolutionError,
    check_fingerprint_version,
    fingerprint,
)
from swarmjoco.io import atomic_write_bytes

CHECKPOINT_FORMAT = "swarmjoco-evolution-checkpoint"
FORMAT_VERSION = 3  # the layout written
READABLE_VERSIONS = (2, 3)  # the layouts read (the module's docstring)
_HINT = (
    "it was left untouched: move it (or its folder) away to start afresh, or choose another ",
    Param("out"),
)  # the end of an error's parts (swarmjoco.errors)


# ----------------------------------------------------------------------------------------------
# The optimisers' states (swarmjoco.evolution.optimisers): each is the whole of an optimiser
# between two calls, and the checkpoint saves it. On file they share one layout: the genotypes
# to evaluate next ("population", the GA's and NSGA-II's), the run's numpy Generator ("rng"),
# Python `random` ("py_random", the GA's and NSGA-II's), numpy's legacy generator ("np_legacy",
# pycma's), a JSON object ("algo") and named arrays ("algo_arrays").
@dataclass
class OptimiserState:
    """What every optimiser's state holds: the run's numpy Generator and its count of tells."""

    rng: dict  # the run's numpy Generator (bit_generator.state)
    generation: int = 0  # tells so far: the run's completed generations (not saved: RunState's)

    def record(self) -> tuple[np.ndarray, dict | None, dict, dict]:
        """The file's optimiser part: population, np_legacy, algo (JSON), algo_arrays."""
        return np.zeros((0, ctrnn.N_GENES)), None, {}, {}

    @classmethod
    def from_record(cls, base: dict, population, np_legacy, meta: dict, arrays: dict):
        return cls(**base)


@dataclass
class DEAPState(OptimiserState):
    """The state of an optimiser whose DEAP operators draw from Python's `random`."""

    py_random: tuple = field(kw_only=True)  # Python `random`'s state (random.getstate())


@dataclass
class GAState(DEAPState):
    population: np.ndarray = field(default_factory=lambda: np.zeros((0, ctrnn.N_GENES)))

    def record(self):
        return self.population, None, {}, {}

    @classmethod
    def from_record(cls, base, population, np_legacy, meta, arrays):
        return cls(**base, population=population)


@dataclass
class CMAESState(OptimiserState):
    strategy: Any = None  # pycma's CMAEvolutionStrategy (pickled on file, read restricted)
    np_legacy: dict | None = None  # numpy's legacy generator, which pycma samples from
    restarts: dict = field(default_factory=dict)  # the restart schedule's bookkeeping (JSON)
    samples: list | None = None  # asked, not yet told
    mean: np.ndarray | None = None  # the distribution's mean at the last tell (a candidate)

    def record(self):
        data = pickled(self.strategy)
        meta = {**self.restarts, "cma_sha256": digest(data)}
        return np.zeros((0, ctrnn.N_GENES)), self.np_legacy, meta, {"cma": data}

    @classmethod
    def from_record(cls, base, population, np_legacy, meta, arrays):
        meta = dict(meta)
        strategy = unpickled(arrays["cma"], str(meta.pop("cma_sha256", None)))
        return cls(**base, strategy=strategy, np_legacy=np_legacy, restarts=meta)


@dataclass
class OpenAIESState(OptimiserState):
    centre: np.ndarray = field(default_factory=lambda: np.zeros(0))
    m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # Adam's first moment
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))  # Adam's second moment
    adam_steps: int = 0
    eps: np.ndarray | None = None  # the directions asked, not yet told

    def record(self):
        arrays = {"centre": self.centre, "m": self.m, "v": self.v}
        return np.zeros((0, ctrnn.N_GENES)), None, {"adam_steps": self.adam_steps}, arrays

    @classmethod
    def from_record(cls, base, population, np_legacy, meta, arrays):
        a = {k: np.asarray(arrays[k], dtype=float) for k in ("centre", "m", "v")}
        return cls(**base, **a, adam_steps=int(meta["adam_steps"]))


@dataclass
class CMAMAEState(OptimiserState):
    meta: dict = field(default_factory=dict)  # ribs seeds, restarts, ribs's JSON state
    arrays: dict = field(default_factory=dict)  # starts, elite archive, challengers, ribs's
    pending: tuple | None = None  # (ribs archive, emitters, scheduler, samples, plan) asked

    def record(self):
        return np.zeros((0, ctrnn.N_GENES)), None, self.meta, self.arrays

    @classmethod
    def from_record(cls, base, population, np_legacy, meta, arrays):
        return cls(**base, meta=dict(meta), arrays=dict(arrays))


@dataclass
class NSGA2State(DEAPState):
    population: np.ndarray = field(default_factory=lambda: np.zeros((0, ctrnn.N_GENES)))
    behaviour_archive: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    front: list = field(default_factory=list)  # the last tell's first front (candidates)

    def record(self):
        return self.population, None, {}, {"behaviour_archive": self.behaviour_archive}

    @classmethod
    def from_record(cls, base, population, np_legacy, meta, arrays):
        archive = np.asarray(arrays["behaviour_archive"], dtype=float)
        return cls(**base, population=population, behaviour_archive=archive)


STATE_CLASSES: dict[str, type[OptimiserState]] = {
    "ga": GAState,
    "cmaes": CMAESState,
    "openai-es": OpenAIESState,
    "cma-mae": CMAMAEState,
    "nsga2": NSGA2State,
}


@dataclass
class RunState:
    """Everything a run needs to go on; what the checkpoint holds."""

    identity: dict
    generation: int = 0  # completed generations
    optimiser: OptimiserState | None = None  # the optimiser's state (its class: STATE_CLASSES)
    # the scheme that made the identity and its fingerprint (params.FINGERPRINT_VERSIONS)
    fingerprint_version: int = FINGERPRINT_VERSION
    evaluated: np.ndarray = field(default_factory=lambda: np.zeros((0, ctrnn.N_GENES)))
    evaluated_fitness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    best_fitness: float = -math.inf
    best_genes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    best_generation: int = -1
    best_seeds: list = field(default_factory=list)
    best_command: str = ""
    history_best: list = field(default_factory=list)
    history_mean: list = field(default_factory=list)
    elapsed: float = 0.0
    cpu: float = 0.0  # evaluation CPU seconds (validation's apart)
    trial_cycles: int = 0  # simulated by evaluation
    validation_cpu: float = 0.0
    validation_trial_cycles: int = 0
    next_validation: int = 0  # trial-cycles of evaluation at which the next validation is due
    champion: dict | None = None  # {"genes": [...], "validation": {...}, ...}
    # the machines the run ran on, each from the generation it started there:
    # {"generation": g, "machine": swarmjoco.machine.machine()}
    machines: list = field(default_factory=list)


def save_checkpoint(path: Path, st: RunState) -> None:
    """Write the run state atomically (.npz; only pycma's state is a pickle, read restricted)."""
    opt = st.optimiser
    population, np_legacy, algo_meta, algo_arrays = opt.record()
    meta = {
        "format": CHECKPOINT_FORMAT,
        "format_version": FORMAT_VERSION,
        "swarmjoco_version": swarmjoco.__version__,
        "identity": st.identity,
        "fingerprint_version": st.fingerprint_version,
        "fingerprint": fingerprint(st.identity, st.fingerprint_version),
        "generation": st.generation,
        "rng": opt.rng,
        "best_fitness": st.best_fitness if math.isfinite(st.best_fitness) else None,
        "best_generation": st.best_generation,
        "best_seeds": st.best_seeds,
        "best_command": st.best_command,
        "history_best": st.history_best,
        "history_mean": st.history_mean,
        "elapsed": st.elapsed,
        "cpu": st.cpu,
        "trial_cycles": st.trial_cycles,
        "validation_cpu": st.validation_cpu,
        "validation_trial_cycles": st.validation_trial_cycles,
        "next_validation": st.next_validation,
        "champion": st.champion,
        "machines": st.machines,
        "algo": algo_meta,
        "algo_arrays": sorted(algo_arrays),
    }
    arrays = {
        "population": population,
        "evaluated": st.evaluated,
        "evaluated_fitness": st.evaluated_fitness,
        "best_genes": st.best_genes,
    }
    if isinstance(opt, DEAPState):
        version, key, gauss_next = opt.py_random
        meta.update(py_random_version=version, py_gauss_next=gauss_next)
        arrays["py_random_key"] = np.array(key, dtype=np.int64)
    if np_legacy is not None:
        legacy = dict(np_legacy)
        inner = legacy.pop("state")
        arrays["np_legacy_key"] = np.asarray(inner["key"], dtype=np.uint32)
        meta["np_legacy"] = {**legacy, "pos": int(inner["pos"])}
    for name, value in algo_arrays.items():
        arrays[f"algo_{name}"] = np.asarray(value)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta, allow_nan=False)), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def pickled(obj: Any) -> np.ndarray:
    """An object as a byte array for the checkpoint (see `unpickled`)."""
    return np.frombuffer(pickle.dumps(obj, protocol=4), dtype=np.uint8)


def unpickled(data: np.ndarray, sha256: str) -> Any:
    """The object of `pickled`, after checking the bytes against the digest saved beside them;
    read by `restricted_loads` (EvolutionError if they hold anything else than pycma's state)."""
    raw = np.asarray(data, dtype=np.uint8).tobytes()
    if hashlib.sha256(raw).hexdigest() != sha256:
        raise EvolutionError("optimiser state does not match its digest")
    return restricted_loads(raw)


# What the pickle of a pycma CMAEvolutionStrategy (full or diagonal, BoundTransform, our options)
# holds, and nothing more: the classes it instantiates, ...
_PICKLE_CLASSES = frozenset(
    {
        ("cma.boundary_handler", "BoundTransform"),
        ("cma.evolution_strategy", "CMAEvolutionStrategy"),
        ("cma.evolution_strategy", "_CMASolutionDict_empty"),  # its archive from popsize 33
        ("cma.evolution_strategy", "_CMASolutionDict_functional"),
        ("cma.evolution_strategy", "_CMAStopDict"),
        ("cma.evolution_strategy", "_StopTolXStagnation"),
        ("cma.logger", "CMADataLogger"),
        ("cma.optimization_tools", "BestSolution"),
        ("cma.options_parameters", "CMAOptions"),
        ("cma.options_parameters", "CMAParameters"),
        ("cma.recombination_weights", "RecombinationWeights"),
        ("cma.sampler", "GaussFullSampler"),
        ("cma.sampler", "GaussStandardConstant"),
        ("cma.sigma_adaptation", "CMAAdaptSigmaCSA"),
        ("cma.transformations", "BoxConstraintsLinQuadTransformation"),
        ("cma.transformations", "DiagonalDecoding"),
        ("cma.transformations", "GenoPheno"),
        ("cma.transformations", "RoundIntegerVariables"),
        ("cma.utilities.utils", "BlancClass"),
        ("cma.utilities.utils", "DictFromTagsInString"),
        ("cma.utilities.utils", "ElapsedWCTime"),
        ("cma.utilities.utils", "MoreToWrite"),
        ("cma.utilities.utils", "SolutionDict"),
    }
)
# ... the functions its options and records refer to (as values: the pickle never calls them),
_PICKLE_FUNCTIONS = frozenset(
    {
        ("cma.evolution_strategy", "_cc_from_c1"),
        ("cma.evolution_strategy", "_pass"),
        ("cma.options_parameters", "is_feasible"),
        ("numpy.linalg", "eigh"),
        ("swarmjoco.evolution.optimisers.randomness", "legacy_randn"),  # its sampler
        ("numpy", "ndarray"),  # the class an array is rebuilt as, passed to _reconstruct
    }
)
# ... where a name of the package's is found now that the pickles written before name it (pycma's
# sampler, in swarmjoco.evolution.algorithms until the optimisers had a module each), ...
_PICKLE_MOVED = {
    ("swarmjoco.evolution.algorithms", "legacy_randn"): (
        "swarmjoco.evolution.optimisers.randomness",
        "legacy_randn",
    ),
}
# ... and the only callables it calls: numpy's reconstructors of arrays, scalars and dtypes
# (numpy 2 names, and numpy 1's for a file written under it), and `range` (pycma keeps index
# ranges, e.g. with a small population)
_PICKLE_CALLS = frozenset(
    {
        ("builtins", "range"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy", "dtype"),
    }
)


class _RestrictedUnpickler(pickle._Unpickler):
    """Python's own unpickler (the pure-Python one, whose opcodes can be overridden) that finds
    only the names above, calls only numpy's reconstructors (REDUCE), creates instances only of
    the classes above and only by `cls.__new__(cls)` (NEWOBJ: no __init__ runs), and refuses the
    opcodes that would call a class (INST, OBJ) or look up a persistent id."""

    dispatch = dict(pickle._Unpickler.dispatch)

    def find_class(self, module: str, name: str) -> Any:
        key = _PICKLE_MOVED.get((module, name), (module, name))
        if key not in _PICKLE_CLASSES | _PICKLE_FUNCTIONS | _PICKLE_CALLS:
            raise EvolutionError(
                f"the optimiser state names {module}.{name}, which no CMA-ES state holds: "
                "refused, nothing from it was run"
            )
        obj = super().find_class(*key)
        self._names[id(obj)] = key
        return obj

    def _name(self, obj: Any) -> tuple:
        return self._names.get(id(obj), ("", type(obj).__name__))

    def load_reduce(self) -> None:
        func = self.stack[-2]
        if self._name(func) not in _PICKLE_CALLS:
            raise EvolutionError(
                f"the optimiser state calls {'.'.join(self._name(func))}, which no CMA-ES state "
                "does: refused, nothing from it was run"
            )
        super().load_reduce()

    def load_newobj(self) -> None:
        args, cls = self.stack[-1], self.stack[-2]
        if self._name(cls) not in _PICKLE_CLASSES or args != ():
            raise EvolutionError(
                f"the optimiser state creates {'.'.join(self._name(cls))}"
                f"{'' if args == () else ' with arguments'}, which no CMA-ES state does: "
                "refused, nothing from it was run"
            )
        super().load_newobj()

    def _refuse(self) -> None:
        raise EvolutionError(
            "the optimiser state uses a pickle opcode that no CMA-ES state uses: refused, "
            "nothing from it was run"
        )

    dispatch[pickle.REDUCE[0]] = load_reduce
    dispatch[pickle.NEWOBJ[0]] = load_newobj
    for _op in (pickle.NEWOBJ_EX, pickle.INST, pickle.OBJ, pickle.PERSID, pickle.BINPERSID):
        dispatch[_op[0]] = _refuse
    del _op


def restricted_loads(raw: bytes) -> Any:
    """Unpickle pycma's state without running anything that a crafted file could choose:
    EvolutionError (one line) for any other name, call or object creation in the bytes."""
    up = _RestrictedUnpickler(io.BytesIO(raw))
    up._names = {}
    try:
        return up.load()
    except EvolutionError:
        raise
    except Exception as exc:  # a truncated or malformed pickle
        raise EvolutionError(
            f"the optimiser state is not a readable pickle ({type(exc).__name__}: {exc})"
        ) from None


def digest(data: np.ndarray) -> str:
    return hashlib.sha256(np.asarray(data, dtype=np.uint8).tobytes()).hexdigest()


def read_meta(path: Path) -> dict:
    """Only the checkpoint's JSON part (identity, history, costs, champion): cheap to read."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"][()]))
    except Exception as exc:
        raise EvolutionError(
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc}); ", *_HINT
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise EvolutionError(f"{path}: not a swarmjoco evolution checkpoint; ", *_HINT)
    return meta


def load_checkpoint(path: Path) -> RunState:
    """Read a checkpoint, or raise EvolutionError saying why it cannot be used."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")[()]))
        if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
            raise EvolutionError(f"{path}: not a swarmjoco evolution checkpoint; ", *_HINT)
        fv = meta.get("format_version")
        if fv not in READABLE_VERSIONS:
            raise EvolutionError(
                f"{path}: checkpoint format {fv!r} is not one of the supported "
                f"{', '.join(map(str, READABLE_VERSIONS))}; ", *_HINT,
            )  # fmt: skip
        # a format 2 file records no fingerprint version: version 1 made every one of them
        version = meta["fingerprint_version"] if fv >= 3 else 1
        try:
            check_fingerprint_version(version)
        except EvolutionError as exc:
            raise EvolutionError(f"{path}: ", *parts(exc), "; ", *_HINT) from None
        st = RunState(identity=meta["identity"], fingerprint_version=version)
        if fingerprint(st.identity, version) != meta["fingerprint"]:
            raise EvolutionError(
                f"{path}: checkpoint parameters do not match its fingerprint; ", *_HINT
            )
        st.generation = int(meta["generation"])
        population = np.asarray(data["population"], dtype=float)
        st.evaluated = np.asarray(data["evaluated"], dtype=float)
        st.evaluated_fitness = np.asarray(data["evaluated_fitness"], dtype=float)
        st.best_genes = np.asarray(data["best_genes"], dtype=float)
        rng = meta["rng"]
        np.random.Generator(np.random.PCG64()).bit_generator.state = rng  # validates
        np_legacy = None
        if "np_legacy" in meta:
            legacy = dict(meta["np_legacy"])
            pos = legacy.pop("pos")
            np_legacy = {**legacy, "state": {"key": data.pop("np_legacy_key"), "pos": pos}}
            np.random.RandomState().set_state(np_legacy)  # validates
        algo_meta = dict(meta["algo"])
        algo_arrays = {name: data[f"algo_{name}"] for name in meta["algo_arrays"]}
        kind = STATE_CLASSES.get(st.identity.get("algorithm"))
        if kind is None:
            raise EvolutionError(
                f"{path}: a run of algorithm {st.identity.get('algorithm')!r}, which this "
                f"version does not know; ",
                *_HINT,
            )
        base = {"rng": rng, "generation": st.generation}
        if issubclass(kind, DEAPState):  # (a format 2 file holds it for every optimiser)
            key = tuple(int(x) for x in data["py_random_key"])
            base["py_random"] = (int(meta["py_random_version"]), key, meta["py_gauss_next"])
            random.Random().setstate(base["py_random"])  # validates
        try:  # pycma's state is read now: a crafted one is refused before any write
            st.optimiser = kind.from_record(base, population, np_legacy, algo_meta, algo_arrays)
        except EvolutionError as exc:
            raise EvolutionError(f"{path}: ", *parts(exc), "; ", *_HINT) from None
        st.best_fitness = -math.inf if meta["best_fitness"] is None else float(meta["best_fitness"])
        st.best_generation = int(meta["best_generation"])
        st.best_seeds = list(meta["best_seeds"])
        st.best_command = str(meta["best_command"])
        st.history_best = [float(x) for x in meta["history_best"]]
        st.history_mean = [float(x) for x in meta["history_mean"]]
        st.elapsed, st.cpu = float(meta["elapsed"]), float(meta["cpu"])
        st.trial_cycles = int(meta["trial_cycles"])
        st.validation_cpu = float(meta["validation_cpu"])
        st.validation_trial_cycles = int(meta["validation_trial_cycles"])
        st.next_validation = int(meta["next_validation"])
        st.champion = meta["champion"]
        st.machines = list(meta.get("machines", []))  # none before machines were recorded
    except EvolutionError:
        raise
    except Exception as exc:  # zip, JSON, key, shape or state errors: all mean "unusable"
        raise EvolutionError(
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc}); ", *_HINT
        ) from None
    n = st.identity.get("population")
    problems = []
    dim = symmetry.search_dimension(st.identity.get("symmetry", "none"))  # the GA's searched genes
    if isinstance(st.optimiser, GAState) and population.shape != (n, dim):
        problems.append(f"population shape {population.shape}")
    if len(st.history_best) != st.generation or len(st.history_mean) != st.generation:
        problems.append("history length")
    if population.size and not np.all((population >= 0) & (population <= 1)):
        problems.append("genes outside [0, 1]")
    if problems:
        raise EvolutionError(f"{path}: inconsistent checkpoint ({', '.join(problems)}); ", *_HINT)
    return st

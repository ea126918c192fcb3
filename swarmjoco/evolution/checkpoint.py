"""A run's state and its checkpoint file: everything needed to go on as if never stopped.

The checkpoint is an .npz written atomically after every generation (and once before the first).
Arrays hold the genotypes and the optimiser's vectors; one JSON string ("meta") holds the rest:
the run's identity and fingerprint, completed generations, every random state, the best so far,
the per-generation history, costs, the champion and the machines the run ran on (not part of
its identity: swarmjoco.machine). The CMA-ES state is pycma's own object,
pickled into a byte array whose SHA-256 is checked before it is unpickled (npz is read with
allow_pickle=False: no other pickled object is ever loaded). Format version 1 (the GA before
champion validation and cost accounting) is still read; it resumes with those counters at 0.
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
from swarmjoco import controller as ctl
from swarmjoco import symmetry as sym
from swarmjoco.evolution.params import EvolutionError, fingerprint
from swarmjoco.io import atomic_write_bytes

CHECKPOINT_FORMAT = "swarmjoco-evolution-checkpoint"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
_HINT = (
    "it was left untouched: move it (or its folder) away to start afresh, or choose another --out"
)


@dataclass
class RunState:
    """Everything a run needs to go on; what the checkpoint holds."""

    identity: dict
    generation: int = 0  # completed generations
    # GA: the genotypes to evaluate next (the other optimisers sample theirs in `ask`)
    population: np.ndarray = field(default_factory=lambda: np.zeros((0, ctl.N_GENES)))
    evaluated: np.ndarray = field(default_factory=lambda: np.zeros((0, ctl.N_GENES)))
    evaluated_fitness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    py_random: tuple = ()  # Python `random` state (DEAP's operators)
    rng: dict = field(default_factory=dict)  # numpy Generator state (bit_generator.state)
    np_legacy: dict | None = None  # numpy RandomState state (pycma samples from it)
    algo_meta: dict = field(default_factory=dict)  # the optimiser's JSON-able state
    algo_arrays: dict = field(default_factory=dict)  # the optimiser's vectors (and pycma's bytes)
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
    """Write the run state atomically (.npz; only pycma's state is a pickle, hash-checked)."""
    version, key, gauss_next = st.py_random
    meta = {
        "format": CHECKPOINT_FORMAT,
        "format_version": FORMAT_VERSION,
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
        "trial_cycles": st.trial_cycles,
        "validation_cpu": st.validation_cpu,
        "validation_trial_cycles": st.validation_trial_cycles,
        "next_validation": st.next_validation,
        "champion": st.champion,
        "machines": st.machines,
        "algo": st.algo_meta,
        "algo_arrays": sorted(st.algo_arrays),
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
    for name, value in st.algo_arrays.items():
        arrays[f"algo_{name}"] = np.asarray(value)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta, allow_nan=False)), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def pickled(obj: Any) -> np.ndarray:
    """An object as a byte array for the checkpoint (see `unpickled`)."""
    return np.frombuffer(pickle.dumps(obj, protocol=4), dtype=np.uint8)


def unpickled(data: np.ndarray, sha256: str) -> Any:
    """The object of `pickled`, after checking the bytes against the digest saved beside them."""
    raw = np.asarray(data, dtype=np.uint8).tobytes()
    if hashlib.sha256(raw).hexdigest() != sha256:
        raise EvolutionError("optimiser state does not match its digest")
    return pickle.loads(raw)  # noqa: S301 - our own bytes, digest-checked


def digest(data: np.ndarray) -> str:
    return hashlib.sha256(np.asarray(data, dtype=np.uint8).tobytes()).hexdigest()


def read_meta(path: Path) -> dict:
    """Only the checkpoint's JSON part (identity, history, costs, champion): cheap to read."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"][()]))
    except Exception as exc:
        raise EvolutionError(
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc}); {_HINT}"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise EvolutionError(f"{path}: not a swarmjoco evolution checkpoint; {_HINT}")
    return meta


def load_checkpoint(path: Path) -> RunState:
    """Read a checkpoint, or raise EvolutionError saying why it cannot be used."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")[()]))
        if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
            raise EvolutionError(f"{path}: not a swarmjoco evolution checkpoint; {_HINT}")
        fv = meta.get("format_version")
        if fv not in READABLE_VERSIONS:
            raise EvolutionError(
                f"{path}: checkpoint format {fv!r} is not one of the supported "
                f"{', '.join(map(str, READABLE_VERSIONS))}; {_HINT}"
            )
        if fv == 1 and "cma" in meta:
            raise EvolutionError(
                f"{path}: a DEAP CMA-ES run of an earlier version, which is no longer available "
                f"(use --algorithm cmaes for pycma's); {_HINT}"
            )
        st = RunState(identity=meta["identity"])
        if fingerprint(st.identity) != meta["fingerprint"]:
            raise EvolutionError(
                f"{path}: checkpoint parameters do not match its fingerprint; {_HINT}"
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
        st.algo_meta = dict(meta.get("algo", {}))
        st.algo_arrays = {name: data[f"algo_{name}"] for name in meta.get("algo_arrays", [])}
        st.best_fitness = -math.inf if meta["best_fitness"] is None else float(meta["best_fitness"])
        st.best_generation = int(meta["best_generation"])
        st.best_seeds = list(meta["best_seeds"])
        st.best_command = str(meta["best_command"])
        st.history_best = [float(x) for x in meta["history_best"]]
        st.history_mean = [float(x) for x in meta["history_mean"]]
        st.elapsed, st.cpu = float(meta["elapsed"]), float(meta["cpu"])
        st.trial_cycles = int(meta.get("trial_cycles", 0))
        st.validation_cpu = float(meta.get("validation_cpu", 0.0))
        st.validation_trial_cycles = int(meta.get("validation_trial_cycles", 0))
        st.next_validation = int(meta.get("next_validation", 0))
        st.champion = meta.get("champion")
        st.machines = list(meta.get("machines", []))  # none before machines were recorded
    except EvolutionError:
        raise
    except Exception as exc:  # zip, JSON, key, shape or state errors: all mean "unusable"
        raise EvolutionError(
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc}); {_HINT}"
        ) from None
    n = st.identity.get("population")
    problems = []
    dim = sym.search_dimension(st.identity.get("symmetry", "none"))  # the GA's searched genes
    if st.identity.get("algorithm") == "ga" and st.population.shape != (n, dim):
        problems.append(f"population shape {st.population.shape}")
    if len(st.history_best) != st.generation or len(st.history_mean) != st.generation:
        problems.append("history length")
    if st.population.size and not np.all((st.population >= 0) & (st.population <= 1)):
        problems.append("genes outside [0, 1]")
    if problems:
        raise EvolutionError(f"{path}: inconsistent checkpoint ({', '.join(problems)}); {_HINT}")
    return st

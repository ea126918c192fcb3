"""The state of pyribs objects (CMA-MAE's archive and emitters) as arrays and JSON, and back.

Every attribute of an archive, emitter, ES or ranker that is an array, a number, a string, a
numpy Generator, or a dict/list of those, found by walking the objects, is recorded under its
dotted path ("archive._store._fields[solution]"); what is not (dtypes, modules, the archive an
emitter refers to) is rebuilt by the constructors. Restoring writes the values into freshly
built objects: nothing from the file is ever executed or unpickled, and a bit generator is only
ever one of numpy's.
"""

from __future__ import annotations

import math

import numpy as np

from swarmjoco.evolution.params import EvolutionError

_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def record_ribs(obj, path: str, arrays: dict, meta: dict, skip: tuple) -> None:
    """Write the state of ribs object `obj` into `arrays` (its arrays) and `meta` (a JSON tag per
    attribute), under `path`; the objects in `skip` (by identity) are left out."""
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
        record_ribs(value, key, arrays, meta, skip)
        return {"object": type(value).__name__}
    return None  # rebuilt by the constructor (dtypes, modules, functions)


def _json_number(v):
    """A value for JSON without NaN or infinities (those become the strings "nan", "inf")."""
    return str(v) if isinstance(v, float) and not math.isfinite(v) else v


def _number(tag):
    v = tag["value"]
    return float(v) if v in ("nan", "inf", "-inf") else v


def restore_value(current, key: str, arrays: dict, meta: dict):
    """The value recorded under `key`; `current` (the constructor's) is updated in place where
    it is a ribs object or a dict. EvolutionError if the record names anything but data."""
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
        old.update({k: restore_value(old.get(k), f"{key}[{k}]", arrays, meta) for k in tag["dict"]})
        return old
    if "list" in tag:
        return list(tag["list"])
    if "tuple" in tag:
        return tuple(tag["tuple"])
    if type(current).__name__ != tag["object"]:
        raise EvolutionError(f"checkpoint: {key} is a {tag['object']}, not {type(current)}")
    restore_ribs(current, key, arrays, meta)
    return current


def restore_ribs(obj, path: str, arrays: dict, meta: dict) -> None:
    """Write the state recorded under `path` (record_ribs) into the freshly built ribs `obj`."""
    prefix = f"{path}."
    names = {k[len(prefix) :].split(".")[0].split("[")[0] for k in meta if k.startswith(prefix)}
    for name in names:
        if name.startswith("__"):  # only the objects' own attributes, never Python's
            raise EvolutionError(f"checkpoint: {path}.{name} is not a ribs attribute")
        key = f"{path}.{name}"
        if key in meta:  # object.__setattr__: some of ribs's records are frozen dataclasses
            value = restore_value(getattr(obj, name, None), key, arrays, meta)
            object.__setattr__(obj, name, value)

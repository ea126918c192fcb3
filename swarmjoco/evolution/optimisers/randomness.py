"""The optimisers' random generators: each is the run's own state, switched in around every
call that draws from it and written back to the state, which the checkpoint saves.

The GA's and NSGA-II's operators draw from Python's `random` (DEAP's), pycma from numpy's legacy
global generator, OpenAI-ES, the starts and CMA-ES's restarts from the run's numpy Generator.
Switched in and out like this, other users of those generators neither disturb nor see a run's
draws, and a resumed run draws what the uninterrupted one would have. Every stream is one of the
run seed's own (swarmjoco.seeds.run_stream), so no two share draws.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from swarmjoco import seeds
from swarmjoco.evolution.checkpoint import OptimiserState


def init_rng(seed: int) -> np.random.Generator:
    """The run's numpy generator: initial genes, CMA-ES restart points, OpenAI-ES samples."""
    return np.random.default_rng(seeds.run_stream(seed, seeds.INITIAL_GENES))


def python_random_state(seed: int) -> tuple:
    """The run's first state of Python's `random` (the GA's and NSGA-II's DEAP operators)."""
    words = seeds.run_stream(seed, seeds.PYTHON_RANDOM).generate_state(4, dtype=np.uint64)
    return random.Random(int.from_bytes(words.tobytes(), "little")).getstate()


def numpy_legacy_state(seed: int) -> dict:
    """The run's first state of numpy's legacy generator (pycma's samples)."""
    legacy = seeds.run_stream(seed, seeds.NUMPY_LEGACY).generate_state(1)[0]
    return np.random.RandomState(int(legacy)).get_state(legacy=False)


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
    """Python's global `random` set to `holder.py_random`, which gets its state afterwards; the
    caller's state of `random` is put back."""
    outer = random.getstate()
    random.setstate(holder.py_random)
    try:
        yield
    finally:
        holder.py_random = random.getstate()
        random.setstate(outer)


@contextmanager
def numpy_legacy_random(holder) -> Iterator[None]:
    """numpy's legacy global generator set to `holder.np_legacy`, which gets its state
    afterwards; the caller's state of that generator is put back."""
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
    of the run's state switched in by `numpy_legacy_random`. A CMA-ES checkpoint's pickle names
    this function (checkpoint.py reads it there, and at its earlier place).
    """
    return np.random.randn(*shape)  # noqa: NPY002

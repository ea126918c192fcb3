"""A checkpoint is data: a crafted pickle is refused before it runs anything, pycma's state is
read back exactly, every optimiser keeps its whole state in the state object it returns, and the
file says which layout and which fingerprint scheme made it."""

from __future__ import annotations

import copy
import hashlib
import io
import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import cli
from swarmjoco import evolution as evo
from swarmjoco.evolution import optimisers as opt
from swarmjoco.evolution.checkpoint import restricted_loads
from swarmjoco.evolution.generation import Evaluation
from swarmjoco.evolution.optimisers.cmaes import CMAES
from swarmjoco.evolution.optimisers.randomness import legacy_randn, numpy_legacy_random
from swarmjoco.evolution.optimisers.ribs_state import restore_ribs, restore_value

FLAGS = ["--algorithm", "cmaes", "--population", "4", "--cycles", "20", "--generations", "1",
         "--seed", "7", "--validation-interval", "0", "--workers", "1", "--quiet"]  # fmt: skip
SETTINGS = dict(algorithm="cmaes", population=4, cycles=20, generations=1, seed=7,
                validation_interval=0)  # fmt: skip


class RunsACommand:
    """What a crafted checkpoint would hold: unpickling it calls os.system."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class CallsAnAllowedClass:
    """A class the state holds, called with arguments the file chooses (REDUCE)."""

    def __reduce__(self):
        import cma

        return (cma.CMAEvolutionStrategy, (np.zeros(2), 0.5, {"verbose": -9}))


def _short(s: str) -> bytes:
    b = s.encode()
    return pickle.SHORT_BINUNICODE + bytes([len(b)]) + b


def _stack_global(module: str, name: str) -> bytes:
    """A protocol 4 pickle of just one global name, written by hand."""
    return (
        pickle.PROTO + b"\x04" + _short(module) + _short(name) + pickle.STACK_GLOBAL + pickle.STOP
    )


def _newobj_with_arguments() -> bytes:
    """A class the state holds, created with an argument (NEWOBJ with a non-empty tuple), by hand:
    cls.__new__(cls, 1)."""
    cls = _short("cma.optimization_tools") + _short("BestSolution") + pickle.STACK_GLOBAL
    args = pickle.BININT1 + b"\x01" + pickle.TUPLE1
    return pickle.PROTO + b"\x04" + cls + args + pickle.NEWOBJ + pickle.STOP


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _craft(ckpt: Path, payload: bytes) -> None:
    """Put `payload` where pycma's state is, with its digest recomputed as a forger would."""
    with np.load(ckpt, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data.pop("meta")[()]))
    meta["algo"]["cma_sha256"] = hashlib.sha256(payload).hexdigest()
    data["algo_cma"] = np.frombuffer(payload, dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **data)
    ckpt.write_bytes(buf.getvalue())


@pytest.mark.parametrize("kind", ["system", "class call", "newobj args"])
def test_a_crafted_checkpoint_is_refused_in_one_line_and_runs_nothing(tmp_path, capsys, kind):
    out, marker = tmp_path / "out", tmp_path / "marker"
    s = evo.build_settings(None, SETTINGS)
    (folder,) = evo.prepare(out, s)
    folder.open(opt.make_algorithm(s.params))  # generation 0: a start, no evaluation
    if kind == "newobj args":
        raw = _newobj_with_arguments()
    else:  # inside an otherwise harmless structure, as a forger would hide it
        payload = RunsACommand(marker) if kind == "system" else CallsAnAllowedClass()
        raw = pickle.dumps({"mean": np.zeros(3), "x": [payload]}, protocol=4)
    _craft(folder.dir / evo.CHECKPOINT, raw)
    before = _snapshot(folder.dir)
    rc = cli.main(["evolve", "--out", str(out), *FLAGS])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err, err
    assert "refused, nothing from it was run" in err and "checkpoint.npz" in err
    assert not marker.exists()
    assert _snapshot(folder.dir) == before  # the checkpoint and its folder untouched
    # what the same bytes would do with an ordinary unpickler: the command runs
    if kind == "system":
        pickle.loads(raw)  # noqa: S301 - the point of the test
        assert marker.exists()


@pytest.mark.parametrize(
    "module, name",
    [
        ("builtins", "eval"),
        ("os", "system"),
        ("numpy", "load"),
        ("cma.evolution_strategy", "CMAEvolutionStrategy.__init__"),  # a dotted lookup
        ("cma.options_parameters", "CMAOptions.eval"),
        ("swarmjoco.evolution.optimisers.randomness", "python_random"),
    ],
)
def test_names_outside_the_strategys_own_are_refused(module, name):
    with pytest.raises(evo.EvolutionError, match=f"names {module}.{name}, which no CMA-ES"):
        restricted_loads(_stack_global(module, name))


def test_pycmas_sampler_is_found_where_it_is_now_under_the_name_earlier_pickles_give_it():
    # every CMA-ES checkpoint before the optimisers had a module each names it there
    assert restricted_loads(_stack_global("swarmjoco.evolution.algorithms", "legacy_randn")) is (
        legacy_randn
    )
    raw = _stack_global("swarmjoco.evolution.optimisers.randomness", "legacy_randn")
    assert restricted_loads(raw) is legacy_randn


def test_a_truncated_pickle_is_one_clear_error():
    raw = pickle.dumps({"a": np.arange(5.0)}, protocol=4)
    with pytest.raises(evo.EvolutionError, match="not a readable pickle"):
        restricted_loads(raw[: len(raw) // 2])


def test_pycmas_state_is_read_back_exactly():
    """A strategy after 3 generations on the sphere, read back by the restricted loader, is the
    same object: same distribution, and with the same generator state the same next samples."""
    algo = CMAES(evo.EvolutionParams(algorithm="cmaes", population=6))
    st = algo.init(seed=5)
    for _ in range(3):
        genes, st = algo.ask(st)
        st, _ = algo.tell(st, genes, -np.sum((genes - 0.3) ** 2, axis=1))
    raw = pickle.dumps(st.strategy, protocol=4)
    a, b = pickle.loads(raw), restricted_loads(raw)  # noqa: S301 - our own bytes
    assert b.countiter == a.countiter == 3 and b.sigma == a.sigma
    np.testing.assert_array_equal(b.mean, a.mean)
    np.testing.assert_array_equal(b.C, a.C)
    np.testing.assert_array_equal(b.pc, a.pc)
    legacy = copy.deepcopy(st.np_legacy)
    holder_a, holder_b = type("H", (), {})(), type("H", (), {})()
    holder_a.np_legacy, holder_b.np_legacy = legacy, copy.deepcopy(legacy)
    with numpy_legacy_random(holder_a):
        xa = np.array(a.ask())
    with numpy_legacy_random(holder_b):
        xb = np.array(b.ask())
    np.testing.assert_array_equal(xa, xb)


def test_ribs_state_names_data_never_what_is_called():
    meta = {"x.rng": {"rng": {"bit_generator": "RandomState", "state": {}}}}
    with pytest.raises(evo.EvolutionError, match="bit generator"):
        restore_value(None, "x.rng", {}, meta)

    class Obj:
        pass

    with pytest.raises(evo.EvolutionError, match="not a ribs attribute"):
        restore_ribs(Obj(), "o", {}, {"o.__class__": {"value": 1}})


# ----------------------------------------------------------------------------------------------
# The optimiser protocol: init -> state, ask(state) -> (genes, state),
# tell(state, genes, fitness, ev) -> (state, fields); nothing kept in the optimiser object
PROTOCOL = {
    "ga": dict(population=6),
    "cmaes": dict(population=6),
    "openai-es": dict(population=6),
    "cma-mae": dict(population=8, mae_emitters=2, mae_resamples=2),
    "nsga2": dict(population=8),
}


def _evaluation(genes: np.ndarray) -> Evaluation:
    """Made-up scores of a generation: fitness = 100 x the mean gene, Env. R at half of Env. L,
    every trial reaching the light first on the left; enough for every optimiser's tell."""
    n = len(genes)
    f = 100.0 * genes.mean(axis=1)
    z = np.zeros((n, 12))
    return Evaluation(
        f, z.astype(int), np.full((n, 12, 3), 0.5), 0, 0.0, 0.0, [],
        env_fitness=np.column_stack([f, f / 2]), first_leg=z.astype(int), cohesive_share=z,
        al_ahead=z,
    )  # fmt: skip


def _members(algo) -> dict:
    inner = getattr(algo, "inner", algo)
    return {k: id(v) for k, v in vars(inner).items()}


@pytest.mark.parametrize("symmetry", ["none", "mirror"])
@pytest.mark.parametrize("algorithm", list(PROTOCOL))
def test_state_is_explicit_and_survives_the_checkpoint(tmp_path, algorithm, symmetry):
    params = evo.EvolutionParams(algorithm=algorithm, symmetry=symmetry, **PROTOCOL[algorithm])
    algo = opt.make_algorithm(params)
    members = _members(algo)
    st = algo.init(seed=11)
    for _ in range(2):
        genes, st = algo.ask(st)
        ev = _evaluation(genes)
        st, fields = algo.tell(st, genes, ev.fitness, ev)
        assert isinstance(fields, dict) and algo.candidates(st, genes, ev.fitness)
    assert st.generation == 2
    assert _members(algo) == members  # no member added or replaced between the calls
    # the state through a checkpoint file and back: the same next generation
    identity = params.identity(11)
    ckpt = tmp_path / "checkpoint.npz"
    evo.save_checkpoint(
        ckpt,
        evo.RunState(
            identity=identity,
            generation=2,
            optimiser=st,
            history_best=[0.0, 0.0],
            history_mean=[0.0, 0.0],
        ),
    )
    loaded = evo.load_checkpoint(ckpt).optimiser
    assert type(loaded) is type(st) and loaded.generation == 2
    ga, st = algo.ask(st)
    gb, loaded = algo.ask(loaded)
    np.testing.assert_array_equal(ga, gb)
    ev = _evaluation(ga)
    st, fa = algo.tell(st, ga, ev.fitness, ev)
    loaded, fb = algo.tell(loaded, gb, ev.fitness, ev)
    assert fa == fb
    np.testing.assert_array_equal(algo.ask(st)[0], algo.ask(loaded)[0])


@pytest.mark.parametrize("restarts", ["ipop", "bipop"])
def test_cmaes_restarts_live_in_the_state_and_survive_the_checkpoint(tmp_path, restarts):
    """Flat fitness stops pycma after its first iterations (tolflatfitness): each restart is
    recorded in the state (IPOP doubles the population), and the state read back from a
    checkpoint asks what the live one asks."""
    params = evo.EvolutionParams(algorithm="cmaes", population=6, cmaes_restarts=restarts)
    algo = opt.make_algorithm(params)
    st = algo.init(seed=2)
    restarted = []
    for _ in range(3):
        genes, st = algo.ask(st)
        st, fields = algo.tell(st, genes, np.zeros(len(genes)))
        restarted.append("restarted" in fields)
    assert any(restarted) and st.restarts["restart"] == sum(restarted)
    assert st.restarts["stops"][0]["generation"] == restarted.index(True)
    m = st.restarts
    assert m["large_popsize"] == 6 * 2 ** m["large_restarts"]  # doubled at each large restart
    if restarts == "ipop":
        assert m["large_restarts"] == m["restart"] and m["regime"] == "large"
    assert st.strategy.popsize == m["popsize"]
    ckpt = tmp_path / "checkpoint.npz"
    run = evo.RunState(identity=params.identity(2), generation=3, optimiser=st,
                       history_best=[0.0] * 3, history_mean=[0.0] * 3)  # fmt: skip
    evo.save_checkpoint(ckpt, run)
    loaded = evo.load_checkpoint(ckpt).optimiser
    assert loaded.restarts == st.restarts
    np.testing.assert_array_equal(algo.ask(st)[0], algo.ask(loaded)[0])


# ----------------------------------------------------------------------------------------------
# Versions: the file's layout (format_version) and the scheme of its fingerprint
def _rewrite(ckpt: Path, edit) -> None:
    """The checkpoint with `edit(meta, arrays)` applied, as an older or newer writer would have
    written it."""
    with np.load(ckpt, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data.pop("meta")[()]))
    edit(meta, data)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **data)
    ckpt.write_bytes(buf.getvalue())


def _saved(tmp_path: Path, algorithm: str) -> tuple[Path, dict]:
    params = evo.EvolutionParams(algorithm=algorithm, population=6)
    st = opt.make_algorithm(params).init(seed=3)
    ckpt = tmp_path / f"{algorithm}.npz"
    evo.save_checkpoint(ckpt, evo.RunState(identity=params.identity(3), optimiser=st))
    return ckpt, params.identity(3)


@pytest.mark.parametrize("algorithm, draws_python_random", [("ga", True), ("cmaes", False)])
def test_a_checkpoint_names_its_versions_and_python_random_only_where_drawn(
    tmp_path, algorithm, draws_python_random
):
    ckpt, identity = _saved(tmp_path, algorithm)
    meta = evo.read_meta(ckpt)
    assert meta["format_version"] == 3 and meta["fingerprint_version"] == 1
    # version 1: the first 16 hex digits of the SHA-256 of the identity's JSON, keys sorted
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]
    assert meta["fingerprint"] == digest == evo.fingerprint(identity, 1)
    # Python's random: the GA's operators draw from it, pycma never does
    with np.load(ckpt, allow_pickle=False) as z:
        assert ("py_random_key" in z.files) is draws_python_random
    assert ("py_random_version" in meta) is draws_python_random
    assert evo.load_checkpoint(ckpt).fingerprint_version == 1


def test_a_format_2_checkpoint_is_read_as_made_by_fingerprint_version_1(tmp_path):
    """Every committed run's layout: no fingerprint_version, Python random's state for every
    optimiser (pycma's unused)."""
    ckpt, identity = _saved(tmp_path, "cmaes")
    ga_ckpt, _ = _saved(tmp_path, "ga")
    with np.load(ga_ckpt, allow_pickle=False) as z:
        key = z["py_random_key"]
    ga_meta = evo.read_meta(ga_ckpt)

    def as_format_2(meta, data):
        meta["format_version"] = 2
        del meta["fingerprint_version"]
        meta["py_random_version"], meta["py_gauss_next"] = ga_meta["py_random_version"], None
        data["py_random_key"] = key

    _rewrite(ckpt, as_format_2)
    st = evo.load_checkpoint(ckpt)
    assert st.fingerprint_version == 1 and st.identity == identity
    assert not hasattr(st.optimiser, "py_random")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda m, d: m.update(fingerprint_version=2), "fingerprint version 2 is not one of the "
         "supported 1"),
        (lambda m, d: m.pop("fingerprint_version"), "corrupt or unreadable checkpoint (KeyError"),
        (lambda m, d: m.update(format_version=1), "checkpoint format 1 is not one of the "
         "supported 2, 3"),
        (lambda m, d: m["identity"].update(population=7), "do not match its fingerprint"),
    ],
)  # fmt: skip
def test_an_unknown_version_or_a_fingerprint_that_does_not_match_is_refused(
    tmp_path, edit, message
):
    ckpt, _ = _saved(tmp_path, "ga")
    _rewrite(ckpt, edit)
    with pytest.raises(evo.EvolutionError) as exc:
        evo.load_checkpoint(ckpt)
    text = str(exc.value)
    assert message in text and "left untouched" in text and "\n" not in text, text

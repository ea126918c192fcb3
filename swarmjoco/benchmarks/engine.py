"""The engine benchmark of issue 3: pipeline vs the MuJoCo-only limit vs a naive loop.

All three run the paper's generation workload (80 genotypes x 12 trials x 4,000 cycles, early
ends disabled so that the work is fixed) or a scaled copy of it, and report group-cycles per
second (one group-cycle = one control cycle of one trial: three robots).

The machine's speed drifts by tens of percent within minutes, so the pipeline and MuJoCo-only
legs are interleaved (A B A B ...) and reported as medians with their spread (issue 9): a drift
then moves both legs alike instead of one of them. The engine's compiled kernels
(`swarmjoco.kernels`) are compiled or loaded from their disk cache in every worker before any
clock starts, and that first call's time is reported apart, with the time a compilation from
an empty cache takes.
"""

from __future__ import annotations

import contextlib
import os
import resource
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from swarmjoco import sensors
from swarmjoco.controllers import ctrnn
from swarmjoco.engine import NOISE_PER_CYCLE, Engine, genotype_trials, process_engine
from swarmjoco.geometry import MAX_WHEEL_SPEED
from swarmjoco.parallel import ProcessMap
from swarmjoco.physics import SwarmPhysics
from swarmjoco.scene import cached_scene
from swarmjoco.task import TaskConfig, random_start
from swarmjoco.team import PAPER
from swarmjoco.trials import start_pose, trial_streams


def workload(genotypes: int, trials_per_genotype: int, seed: int = 0) -> tuple[np.ndarray, list]:
    rng = np.random.default_rng(seed)
    genes = rng.uniform(size=(genotypes, ctrnn.N_GENES))
    seeds = [int(s) for s in rng.integers(0, 2**31, size=trials_per_genotype)]
    return genes, genotype_trials(genotypes, seeds)


def _split(n: int, parts: int) -> list[slice]:
    bounds = np.linspace(0, n, parts + 1).astype(int)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


@contextlib.contextmanager
def _engine_path(kernels: bool):
    """This process's engine, on its kernel path (True) or numpy path for the duration."""
    engine = process_engine()
    saved, engine.kernels = engine.kernels, kernels
    try:
        yield engine
    finally:
        engine.kernels = saved


def _pipeline_part(
    genes: np.ndarray, trials: list, cycles: int, kernels: bool = True
) -> tuple[float, int, int, int]:
    cfg = TaskConfig(cycles=cycles, early_end=False)
    with _engine_path(kernels) as engine:
        cpu0 = time.process_time()
        res = engine.run(genes, trials, cfg)
        cpu = time.process_time() - cpu0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return cpu, int(res.cycles.sum()), rss, os.getpid()


def _record_part(genes: np.ndarray, trials: list, cycles: int, kernels: bool = True) -> tuple:
    """One worker's chunk run once with the batch recording what MuJoCo is handed: the start
    state, the joint velocities of every step (cycles, n, nv) and the final joint positions."""
    cfg = TaskConfig(cycles=cycles, early_end=False)
    with _engine_path(kernels):
        _, rec = _engine_with_timed_batch(genes, trials, cfg, record=True)
    return rec.qpos0, np.stack(rec.qvel_log), np.array(rec._batch.bind("qpos"))


def record(genes: np.ndarray, trials: list, cycles: int, pool: _Pool, kernels: bool = True):
    """The pipeline's own physics, for the replay leg: every worker runs its chunk once (as a
    pipeline leg splits it) and records it; the chunks are joined in trial order."""
    chunks = [trials[s] for s in _split(len(trials), pool.workers)]
    k = len(chunks)
    parts = pool.map(_record_part, [genes] * k, chunks, [cycles] * k, [kernels] * k)
    qpos0 = np.concatenate([p[0] for p in parts])
    qvel = np.concatenate([p[1] for p in parts], axis=1)
    return qpos0, qvel, np.concatenate([p[2] for p in parts])


def _warm(_: int) -> tuple[int, float]:
    """Build this process's scene and compile or load the kernels; (pid, the kernels' seconds)."""
    from swarmjoco import kernels

    process_engine()
    seconds = kernels.warm_up()
    time.sleep(0.2)  # let the other workers take the other warm-up tasks
    return os.getpid(), seconds


def cold_compile_seconds() -> float:
    """Seconds the kernels' first call takes from an empty cache (a fresh process and cache
    directory; the import of numba and swarmjoco is not counted)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = "from swarmjoco import kernels; print(kernels.warm_up())"
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
    return float(out.stdout.split()[-1])


class _Pool:
    """A warmed-up worker pool that the pipeline legs of one benchmark share."""

    def __init__(self, workers: int):
        self.workers = workers
        self.map = ProcessMap(workers)
        # every worker builds its scene and loads the kernels before any clock starts; the
        # first call per worker is kept (compilation, or a load from the disk cache)
        self.first_call: dict[int, float] = {}
        for _ in range(5):
            for pid, seconds in self.map(_warm, range(workers)):
                self.first_call.setdefault(pid, seconds)
            if len(self.first_call) >= workers:
                break

    def close(self) -> None:
        self.map.close()


def pipeline(
    genes: np.ndarray, trials: list, cycles: int, workers: int, pool=None, kernels: bool = True
) -> dict:
    """(a) The batched engine, trials split over `workers` processes (one part each); `kernels`
    False: the engine's numpy path."""
    own = pool is None
    pool = _Pool(workers) if own else pool
    try:
        chunks = [trials[s] for s in _split(len(trials), workers)]
        k = len(chunks)
        t0 = time.perf_counter()
        parts = pool.map(_pipeline_part, [genes] * k, chunks, [cycles] * k, [kernels] * k)
        wall = time.perf_counter() - t0
    finally:
        if own:
            pool.close()
    group_cycles = sum(p[1] for p in parts)
    return {
        "seconds": wall,
        "group_cycles": group_cycles,
        "group_cycles_per_s": group_cycles / wall,
        "cpu_seconds": sum(p[0] for p in parts),
        "worker_pids": len({p[3] for p in parts}),
        "peak_rss_mb_per_worker": max(p[2] for p in parts) / 1024.0,
        "peak_rss_mb_total": sum(p[2] for p in parts) / 1024.0,
    }


def mujoco_only(n_trials: int, cycles: int, nthread: int, seed: int = 0) -> dict:
    """(b) The same physics (a step without sensors, then the sensors at the new state) for the
    same trials and cycles, with velocities precomputed from random wheel commands: no Python
    work per trial or per robot, only one call per batch and cycle."""
    scene = cached_scene("L")
    rng = np.random.default_rng(seed)
    b = mjbatch.Batch(scene.model, nsim=n_trials, nthread=nthread)
    qpos = np.zeros((n_trials, scene.model.nq))
    qpos[:, scene.qpos_adr] = np.stack([random_start(rng) for _ in range(n_trials)])
    b.qpos[:] = qpos
    qvel = b.bind("qvel")
    chunk = 100
    pos = mujoco.mjtStage.mjSTAGE_POS.value
    stepped = 0
    with sensors.sensor_callback_suspended():
        b.forward(stage=pos)
        elapsed = 0.0
        for start in range(0, cycles, chunk):
            k = min(chunk, cycles - start)
            wheels = rng.uniform(-MAX_WHEEL_SPEED, MAX_WHEEL_SPEED, size=(k, n_trials, 3, 2))
            heading = rng.uniform(-np.pi, np.pi, size=(k, n_trials, 3))
            vel = np.zeros((k, n_trials, scene.model.nv))
            vel[:, :, scene.qvel_adr] = sensors.wheel_velocity(wheels, heading)
            t0 = time.perf_counter()
            for c in range(k):
                qvel[:] = vel[c]
                b.set_models(scene.nosensor_model)
                b.step()
                b.set_models(None)
                b.forward(stage=pos)
            elapsed += time.perf_counter() - t0
            stepped += k * n_trials
    return {"seconds": elapsed, "group_cycles": stepped, "group_cycles_per_s": stepped / elapsed}


def naive(genes: np.ndarray, trials: list, cycles: int) -> dict:
    """(c) One trial at a time, Python every cycle, light and sound through the sensor callback."""
    net_all = ctrnn.decode(genes)
    slots = PAPER.noise_slices  # where each quantity's draws sit in a cycle's row
    t0 = time.perf_counter()
    for trial in trials:
        phys = SwarmPhysics(trial.env)
        start_rng, noise_rng, _ = trial_streams(trial.seed)
        phys.reset(start_pose(trial, start_rng))
        net = net_all.take(np.array([trial.genotype]))
        y = np.zeros((1, 3, ctrnn.N_NEURONS))
        for _ in range(cycles):
            u = noise_rng.uniform(-0.1, 0.1, size=NOISE_PER_CYCLE)
            ir = np.clip(phys.ir_readings() * (1 + u[slots["ir"]].reshape(2, 12)), 0, 1)
            light = np.clip(phys.light() * (1 + u[slots["light"]]), 0, 1)
            sound = np.clip(phys.sound() * (1 + u[slots["sound"]].reshape(3, 2)), 0, 1)
            inputs = sensors.network_inputs(ir, light, sound)[None]
            y = ctrnn.ctrnn_step(y, inputs, net)
            wheels, eta = ctrnn.motor_outputs(y, net)
            wheels = wheels[0] * (1 + u[slots["wheel"]].reshape(3, 2))
            phys.step(wheels, eta[0], displacement_noise=u[slots["displacement"]].reshape(3, 3))
    wall = time.perf_counter() - t0
    return {"seconds": wall, "group_cycles_per_s": len(trials) * cycles / wall}


LEGS = ("pipeline", "mujoco_only", "replay")
REFERENCES = ("mujoco_only", "replay")  # the limits the pipeline is measured against


def summarize(legs: list[dict]) -> dict:
    """Medians and spreads of the interleaved legs, and the pipeline's ratio to each limit.

    `legs` is the list of recorded legs, each {"leg": "pipeline", "mujoco_only" or "replay",
    "round": r, "group_cycles_per_s": ...}; a kind of leg that is absent is left out. The spread
    of a leg is its (min, max) rate and (max - min) / median. The headline ratio to a limit is
    the median pipeline rate over the limit's median rate; the ratio of each round (its pipeline
    leg over the limit's leg of the same round) shows how far drift moves a ratio measured in
    one go.
    """
    out: dict = {}
    for name in LEGS:
        rates = [x["group_cycles_per_s"] for x in legs if x["leg"] == name]
        if not rates:
            continue
        med = float(np.median(rates))
        out[name] = {
            "legs": len(rates),
            "median_group_cycles_per_s": med,
            "min_group_cycles_per_s": float(min(rates)),
            "max_group_cycles_per_s": float(max(rates)),
            "spread": float((max(rates) - min(rates)) / med),
        }
    rounds = sorted({x["round"] for x in legs})
    rate = {(x["leg"], x["round"]): x["group_cycles_per_s"] for x in legs}
    for ref in REFERENCES:
        if ref not in out:
            continue
        per_round = [rate["pipeline", r] / rate[ref, r] for r in rounds]
        key = "" if ref == "mujoco_only" else "_replay"
        out[f"ratio_pipeline_to_{ref}"] = (
            out["pipeline"]["median_group_cycles_per_s"] / out[ref]["median_group_cycles_per_s"]
        )
        out[f"ratio_per_round{key}"] = per_round
        out[f"ratio_per_round{key}_min"] = float(min(per_round))
        out[f"ratio_per_round{key}_max"] = float(max(per_round))
    return out


def run(
    genotypes: int = 80,
    trials_per_genotype: int = 12,
    cycles: int = 4000,
    workers: int | None = None,
    naive_trials: int = 8,
    naive_cycles: int = 500,
    seed: int = 0,
    repeats: int = 3,
    progress=None,
    kernels: bool = True,
) -> dict:
    """The pipeline, MuJoCo-only and replay legs interleaved (A B C A B C ..., `repeats` of
    each) on one warmed-up worker pool, then the naive baseline once, on a subset, reported as a
    rate, and the kernels' compile time from an empty cache. `kernels` False: the engine's numpy
    path.

    The MuJoCo-only leg steps the same number of trials and cycles from random wheel commands;
    the replay leg steps exactly the pipeline's own physics (its start states and, cycle by
    cycle, the joint velocities it handed to MuJoCo, recorded once before the legs), so that
    pipeline / replay is the share of the pipeline's time that MuJoCo needs for that work.
    Both run in one process on `workers` threads.

    `progress(leg)`, if given, is called after the recording and as each of the 3 * repeats + 1
    legs finishes."""
    done = progress or (lambda leg: None)
    workers = workers or os.cpu_count() or 1
    genes, trials = workload(genotypes, trials_per_genotype, seed)
    legs: list[dict] = []
    pool = _Pool(workers)
    first_call = sorted(pool.first_call.values())
    try:
        qpos0, qvel, qpos_end = record(genes, trials, cycles, pool, kernels=kernels)
        done("record")
        same_physics = True
        for r in range(repeats):
            a = pipeline(genes, trials, cycles, workers, pool=pool, kernels=kernels)
            legs.append({"leg": "pipeline", "round": r, **a})
            done("pipeline")
            b = mujoco_only(len(trials), cycles, nthread=workers, seed=seed)
            legs.append({"leg": "mujoco_only", "round": r, **b})
            done("mujoco_only")
            replay = physics_replay(qpos0, qvel, nthread=workers)
            same_physics = same_physics and bool(np.array_equal(replay.pop("qpos"), qpos_end))
            legs.append({"leg": "replay", "round": r, **replay})
            done("replay")
    finally:
        pool.close()
    del qvel
    c = naive(genes, trials[:naive_trials], naive_cycles)
    done("naive")
    cold = cold_compile_seconds()
    summary = summarize(legs)
    pipe = [x for x in legs if x["leg"] == "pipeline"]
    median_pipeline = summary["pipeline"]["median_group_cycles_per_s"]
    return {
        "workload": {
            "genotypes": genotypes,
            "trials_per_genotype": trials_per_genotype,
            "cycles": cycles,
            "group_cycles": len(trials) * cycles,
            "workers": workers,
            "repeats": repeats,
            "naive_subset": {"trials": naive_trials, "cycles": naive_cycles},
            "engine": "kernels" if kernels else "numpy",
        },
        "kernels": {
            "compile_seconds_empty_cache": cold,
            "first_call_seconds_per_worker": first_call,
        },
        "pipeline_group_cycles_per_s": median_pipeline,
        "mujoco_only_group_cycles_per_s": summary["mujoco_only"]["median_group_cycles_per_s"],
        "replay_group_cycles_per_s": summary["replay"]["median_group_cycles_per_s"],
        "naive_group_cycles_per_s": c["group_cycles_per_s"],
        "ratio_pipeline_to_mujoco_only": summary["ratio_pipeline_to_mujoco_only"],
        "ratio_pipeline_to_replay": summary["ratio_pipeline_to_replay"],
        "replay_ends_where_the_pipeline_did": same_physics,
        "ratio_pipeline_to_naive": median_pipeline / c["group_cycles_per_s"],
        "generation_seconds": float(np.median([x["seconds"] for x in pipe])),
        "pipeline_cpu_seconds": float(np.median([x["cpu_seconds"] for x in pipe])),
        "peak_rss_mb_per_worker": max(x["peak_rss_mb_per_worker"] for x in pipe),
        "peak_rss_mb_total": max(x["peak_rss_mb_total"] for x in pipe),
        "summary": summary,
        "legs": legs,
    }


class _TimedBatch:
    """A `mujoco.batch.Batch` that adds up the time of its step and forward calls and can
    record the joint velocities every step starts from (for `physics_share`)."""

    def __init__(self, *args, **kwargs):
        self._batch = mjbatch.Batch(*args, **kwargs)
        self.seconds = 0.0
        self.qpos0: np.ndarray | None = None
        self.qvel_log: list[np.ndarray] | None = None

    def __getattr__(self, name):
        return getattr(self._batch, name)

    def step(self, **kwargs):
        if self.qvel_log is not None:
            if self.qpos0 is None:
                self.qpos0 = np.array(self._batch.bind("qpos"))
            self.qvel_log.append(np.array(self._batch.bind("qvel")))
        t0 = time.perf_counter()
        self._batch.step(**kwargs)
        self.seconds += time.perf_counter() - t0

    def forward(self, **kwargs):
        t0 = time.perf_counter()
        self._batch.forward(**kwargs)
        self.seconds += time.perf_counter() - t0


def _engine_with_timed_batch(genes, trials, cfg, record: bool) -> tuple[float, _TimedBatch]:
    made: list[_TimedBatch] = []

    def factory(*args, **kwargs):
        made.append(_TimedBatch(*args, **kwargs))
        if record:
            made[-1].qvel_log = []
        return made[-1]

    # this process's engine path (kernels or numpy, `_engine_path`), on batches of `factory`
    engine = Engine(kernels=process_engine().kernels, batch_factory=factory)
    t0 = time.perf_counter()
    engine.run(genes, trials, cfg)
    wall = time.perf_counter() - t0
    return wall, made[-1]


def physics_replay(qpos0: np.ndarray, qvel_log, nthread: int = 1) -> dict:
    """MuJoCo alone on the pipeline's own physics: the same start state and, cycle by cycle, the
    same joint velocities the engine handed to MuJoCo (step without sensors, then the sensor
    pass), on `nthread` threads, nothing else between the calls. Engine trials that run all
    their cycles (early ends off) go through exactly these states. `qvel_log`: a list of (n, nv)
    arrays or one (cycles, n, nv) array."""
    scene = cached_scene("L")
    n = qpos0.shape[0]
    b = mjbatch.Batch(scene.model, nsim=n, nthread=nthread)
    b.qpos[:] = qpos0
    qvel = b.bind("qvel")
    pos = mujoco.mjtStage.mjSTAGE_POS.value
    elapsed = 0.0
    with sensors.sensor_callback_suspended():
        b.forward(stage=pos)
        for v in qvel_log:
            qvel[:] = v
            t0 = time.perf_counter()
            b.set_models(scene.nosensor_model)
            b.step()
            b.set_models(None)
            b.forward(stage=pos)
            elapsed += time.perf_counter() - t0
    cycles = len(qvel_log)
    return {
        "seconds": elapsed,
        "group_cycles": n * cycles,
        "group_cycles_per_s": n * cycles / elapsed,
        "qpos": np.array(b.bind("qpos")),
    }


def physics_share(n_trials: int = 480, cycles: int = 1000, repeats: int = 3, seed: int = 0) -> dict:
    """Where one worker's time goes, in one process on one thread (microseconds per trial-cycle).

    Interleaved `repeats` times: (i) the engine on `n_trials` trials of the benchmark workload
    (one worker's share of a generation), with the time inside MuJoCo's step and forward calls
    summed, the rest being the engine's Python and numpy; (ii) `replay` of the velocities that
    engine run handed to MuJoCo; (iii) the MuJoCo-only leg of `run` (random velocities) on as
    many trials and cycles. (i)'s MuJoCo time against (ii) shows whether the numpy work slows the
    physics down; (ii) against (iii) whether the pipeline's own states cost what the MuJoCo-only
    leg's do.
    """
    genes, trials = workload(80, 12, seed)
    trials = trials[:n_trials]
    n = len(trials)
    cfg = TaskConfig(cycles=cycles, early_end=False)
    _, rec = _engine_with_timed_batch(genes, trials, cfg, record=True)
    engine_qpos = np.array(rec._batch.bind("qpos"))
    per = 1e6 / (n * cycles)
    same_physics = True
    legs: list[dict] = []
    for r in range(repeats):
        wall, tb = _engine_with_timed_batch(genes, trials, cfg, record=False)
        legs.append(
            {
                "leg": "pipeline",
                "round": r,
                "us_per_trial_cycle": wall * per,
                "mujoco_us_per_trial_cycle": tb.seconds * per,
                "python_us_per_trial_cycle": (wall - tb.seconds) * per,
            }
        )
        replay = physics_replay(rec.qpos0, rec.qvel_log)
        same_physics = same_physics and bool(np.array_equal(replay["qpos"], engine_qpos))
        legs.append({"leg": "replay", "round": r, "us_per_trial_cycle": replay["seconds"] * per})
        mo = mujoco_only(n, cycles, nthread=1, seed=seed)
        legs.append({"leg": "mujoco_only", "round": r, "us_per_trial_cycle": mo["seconds"] * per})

    def med(leg: str, key: str = "us_per_trial_cycle") -> float:
        return float(np.median([x[key] for x in legs if x["leg"] == leg]))

    out = {
        "trials": n,
        "cycles": cycles,
        "repeats": repeats,
        "replay_ends_where_the_engine_did": same_physics,
        "pipeline_us": med("pipeline"),
        "pipeline_mujoco_us": med("pipeline", "mujoco_us_per_trial_cycle"),
        "pipeline_python_us": med("pipeline", "python_us_per_trial_cycle"),
        "replay_us": med("replay"),
        "mujoco_only_us": med("mujoco_only"),
        "legs": legs,
    }
    out["ratio_pipeline_to_replay"] = out["replay_us"] / out["pipeline_us"]
    out["ratio_pipeline_to_mujoco_only"] = out["mujoco_only_us"] / out["pipeline_us"]
    out["ratio_replay_to_mujoco_only"] = out["mujoco_only_us"] / out["replay_us"]
    return out


def cycle_cost(cycles: int = 2000, batch: int = 480, seed: int = 0) -> dict:
    """Cost of one control cycle of the composed scene, split into its parts (microseconds).

    Single MjData (the callback path, as `SwarmPhysics` runs it): the physics step in C, the
    position-stage sensor pass in C (rangefinders, contact sensors) and the Python sensor
    callback (light and sound). Batched (the engine's path): the same step and sensor pass per
    trial on `mujoco.batch` with one thread, without any callback.
    """
    scene = cached_scene("L")
    m = scene.model
    rng = np.random.default_rng(seed)
    starts = [random_start(rng) for _ in range(16)]
    wheels = rng.uniform(-MAX_WHEEL_SPEED, MAX_WHEEL_SPEED, size=(cycles, 3, 2))

    def loop(callback: bool) -> tuple[float, float]:
        d = mujoco.MjData(m)
        d.qpos[scene.qpos_adr] = starts[0]
        step = fwd = 0.0
        if callback:
            sensors.install_sensor_callback()
        else:
            mujoco.set_mjcb_sensor(None)
        try:
            for c in range(cycles):
                d.qvel[scene.qvel_adr] = sensors.wheel_velocity(
                    wheels[c], d.qpos[scene.qpos_adr][:, 2]
                )
                t0 = time.perf_counter()
                mujoco.mj_step(scene.nosensor_model, d)
                t1 = time.perf_counter()
                mujoco.mj_forward(m, d)
                fwd += time.perf_counter() - t1
                step += t1 - t0
        finally:
            mujoco.set_mjcb_sensor(None)
        return step / cycles * 1e6, fwd / cycles * 1e6

    step_c, forward_c = loop(callback=False)
    _, forward_cb = loop(callback=True)
    # batched: the engine's per-trial physics cost
    b = mjbatch.Batch(m, nsim=batch, nthread=1)
    q = np.zeros((batch, m.nq))
    q[:, scene.qpos_adr] = np.stack([starts[i % len(starts)] for i in range(batch)])
    b.qpos[:] = q
    qvel = b.bind("qvel")
    n_batch = max(1, cycles // 10)
    pos = mujoco.mjtStage.mjSTAGE_POS.value
    with sensors.sensor_callback_suspended():
        t_step = t_fwd = 0.0
        for c in range(n_batch):
            v = np.zeros((batch, m.nv))
            hd = b.qpos[:, scene.qpos_adr[:, 2]]
            v[:, scene.qvel_adr] = sensors.wheel_velocity(
                np.broadcast_to(wheels[c], (batch, 3, 2)), hd
            )
            qvel[:] = v
            t0 = time.perf_counter()
            b.set_models(scene.nosensor_model)
            b.step()
            b.set_models(None)
            t1 = time.perf_counter()
            b.forward(stage=pos)
            t_fwd += time.perf_counter() - t1
            t_step += t1 - t0
    per = 1e6 / (n_batch * batch)
    return {
        "single_step_c_us": step_c,
        "single_sensor_pass_c_us": forward_c,
        "single_sensor_callback_python_us": forward_cb - forward_c,
        "single_cycle_total_us": step_c + forward_cb,
        "batch_step_us_per_trial": t_step * per,
        "batch_sensor_pass_us_per_trial": t_fwd * per,
        "batch_cycle_us_per_trial": (t_step + t_fwd) * per,
        "cycles": cycles,
        "batch": batch,
    }

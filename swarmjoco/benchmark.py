"""The engine benchmark of issue 3: pipeline vs the MuJoCo-only limit vs a naive loop.

All three run the paper's generation workload (80 genotypes x 12 trials x 4,000 cycles, early
ends disabled so that the work is fixed) or a scaled copy of it, and report group-cycles per
second (one group-cycle = one control cycle of one trial: three robots).
"""

from __future__ import annotations

import os
import resource
import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from swarmjoco import controller as ctl
from swarmjoco import engine as en
from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco.parallel import ProcessMap
from swarmjoco.physics import SwarmPhysics
from swarmjoco.scene import cached_scene


def workload(genotypes: int, trials_per_genotype: int, seed: int = 0) -> tuple[np.ndarray, list]:
    rng = np.random.default_rng(seed)
    genes = rng.uniform(size=(genotypes, ctl.N_GENES))
    seeds = [int(s) for s in rng.integers(0, 2**31, size=trials_per_genotype)]
    return genes, en.genotype_trials(genotypes, seeds)


def _split(n: int, parts: int) -> list[slice]:
    bounds = np.linspace(0, n, parts + 1).astype(int)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def _pipeline_part(genes: np.ndarray, trials: list, cycles: int) -> tuple[float, float, int]:
    cfg = tk.TaskConfig(cycles=cycles, early_end=False)
    cpu0 = time.process_time()
    en.run_trials(genes, trials, cfg)
    cpu = time.process_time() - cpu0
    return cpu, 0.0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def pipeline(genes: np.ndarray, trials: list, cycles: int, workers: int) -> dict:
    """(a) The batched engine, trials split over `workers` processes."""
    pool = ProcessMap(workers)
    try:
        # warm up: every worker builds its scene before the clock starts
        pool(_warm, range(workers))
        t0 = time.perf_counter()
        parts = pool(
            _pipeline_part,
            [genes] * workers,
            [trials[s] for s in _split(len(trials), workers)],
            [cycles] * workers,
        )
        wall = time.perf_counter() - t0
    finally:
        pool.close()
    return {
        "seconds": wall,
        "group_cycles_per_s": len(trials) * cycles / wall,
        "cpu_seconds": sum(p[0] for p in parts),
        "peak_rss_mb_per_worker": max(p[2] for p in parts) / 1024.0,
        "peak_rss_mb_total": sum(p[2] for p in parts) / 1024.0,
    }


def _warm(_: int) -> int:
    en.process_engine()
    return os.getpid()


def mujoco_only(n_trials: int, cycles: int, nthread: int, seed: int = 0) -> dict:
    """(b) The same physics (a step without sensors, then the sensors at the new state) for the
    same trials and cycles, with velocities precomputed from random wheel commands: no Python
    work per trial or per robot, only one call per batch and cycle."""
    sc = cached_scene("L")
    rng = np.random.default_rng(seed)
    b = mjbatch.Batch(sc.model, nsim=n_trials, nthread=nthread)
    qpos = np.zeros((n_trials, sc.model.nq))
    qpos[:, sc.qpos_adr] = np.stack([tk.random_start(rng) for _ in range(n_trials)])
    b.qpos[:] = qpos
    qvel = b.bind("qvel")
    chunk = 100
    pos = mujoco.mjtStage.mjSTAGE_POS.value
    with sn.sensor_callback_suspended():
        b.forward(stage=pos)
        elapsed = 0.0
        for start in range(0, cycles, chunk):
            k = min(chunk, cycles - start)
            wheels = rng.uniform(-g.MAX_WHEEL_SPEED, g.MAX_WHEEL_SPEED, size=(k, n_trials, 3, 2))
            heading = rng.uniform(-np.pi, np.pi, size=(k, n_trials, 3))
            vel = np.zeros((k, n_trials, sc.model.nv))
            vel[:, :, sc.qvel_adr] = sn.wheel_velocity(wheels, heading)
            t0 = time.perf_counter()
            for c in range(k):
                qvel[:] = vel[c]
                b.set_models(sc.nosensor_model)
                b.step()
                b.set_models(None)
                b.forward(stage=pos)
            elapsed += time.perf_counter() - t0
    return {"seconds": elapsed, "group_cycles_per_s": n_trials * cycles / elapsed}


def naive(genes: np.ndarray, trials: list, cycles: int) -> dict:
    """(c) One trial at a time, Python every cycle, light and sound through the sensor callback."""
    net_all = ctl.decode(genes)
    t0 = time.perf_counter()
    for trial in trials:
        phys = SwarmPhysics(trial.env)
        start_rng, noise_rng, _ = en.trial_streams(trial.seed)
        phys.reset(en.start_pose(trial, start_rng))
        net = net_all.take(np.array([trial.genotype]))
        y = np.zeros((1, 3, ctl.N_NEURONS))
        for _ in range(cycles):
            u = noise_rng.uniform(-0.1, 0.1, size=en.NOISE_PER_CYCLE)
            ir = np.clip(phys.ir_readings() * (1 + u[en._IR].reshape(2, 12)), 0, 1)
            light = np.clip(phys.light() * (1 + u[en._LIGHT]), 0, 1)
            sound = np.clip(phys.sound() * (1 + u[en._SOUND].reshape(3, 2)), 0, 1)
            inputs = sn.network_inputs(ir, light, sound)[None]
            y = ctl.ctrnn_step(y, inputs, net)
            wheels, eta = ctl.motor_outputs(y, net)
            wheels = wheels[0] * (1 + u[en._WHEEL].reshape(3, 2))
            phys.step(wheels, eta[0], displacement_noise=u[en._DISP].reshape(3, 3))
    wall = time.perf_counter() - t0
    return {"seconds": wall, "group_cycles_per_s": len(trials) * cycles / wall}


def run(
    genotypes: int = 80,
    trials_per_genotype: int = 12,
    cycles: int = 4000,
    workers: int | None = None,
    naive_trials: int = 8,
    naive_cycles: int = 500,
    seed: int = 0,
) -> dict:
    """All three measurements; the naive baseline runs on a subset and is reported as a rate."""
    workers = workers or os.cpu_count() or 1
    genes, trials = workload(genotypes, trials_per_genotype, seed)
    a = pipeline(genes, trials, cycles, workers)
    b = mujoco_only(len(trials), cycles, nthread=workers, seed=seed)
    c = naive(genes, trials[:naive_trials], naive_cycles)
    return {
        "workload": {
            "genotypes": genotypes,
            "trials_per_genotype": trials_per_genotype,
            "cycles": cycles,
            "group_cycles": len(trials) * cycles,
            "workers": workers,
            "naive_subset": {"trials": naive_trials, "cycles": naive_cycles},
        },
        "pipeline_group_cycles_per_s": a["group_cycles_per_s"],
        "mujoco_only_group_cycles_per_s": b["group_cycles_per_s"],
        "naive_group_cycles_per_s": c["group_cycles_per_s"],
        "ratio_pipeline_to_mujoco_only": a["group_cycles_per_s"] / b["group_cycles_per_s"],
        "ratio_pipeline_to_naive": a["group_cycles_per_s"] / c["group_cycles_per_s"],
        "generation_seconds": a["seconds"],
        "pipeline_cpu_seconds": a["cpu_seconds"],
        "peak_rss_mb_per_worker": a["peak_rss_mb_per_worker"],
        "peak_rss_mb_total": a["peak_rss_mb_total"],
    }


def cycle_cost(cycles: int = 2000, batch: int = 480, seed: int = 0) -> dict:
    """Cost of one control cycle of the composed scene, split into its parts (microseconds).

    Single MjData (the callback path, as `SwarmPhysics` runs it): the physics step in C, the
    position-stage sensor pass in C (rangefinders, contact sensors) and the Python sensor
    callback (light and sound). Batched (the engine's path): the same step and sensor pass per
    trial on `mujoco.batch` with one thread, without any callback.
    """
    sc = cached_scene("L")
    m = sc.model
    rng = np.random.default_rng(seed)
    starts = [tk.random_start(rng) for _ in range(16)]
    wheels = rng.uniform(-g.MAX_WHEEL_SPEED, g.MAX_WHEEL_SPEED, size=(cycles, 3, 2))

    def loop(callback: bool) -> tuple[float, float]:
        d = mujoco.MjData(m)
        d.qpos[sc.qpos_adr] = starts[0]
        step = fwd = 0.0
        if callback:
            sn.install_sensor_callback()
        else:
            mujoco.set_mjcb_sensor(None)
        try:
            for c in range(cycles):
                d.qvel[sc.qvel_adr] = sn.wheel_velocity(wheels[c], d.qpos[sc.qpos_adr][:, 2])
                t0 = time.perf_counter()
                mujoco.mj_step(sc.nosensor_model, d)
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
    q[:, sc.qpos_adr] = np.stack([starts[i % len(starts)] for i in range(batch)])
    b.qpos[:] = q
    qvel = b.bind("qvel")
    n_batch = max(1, cycles // 10)
    pos = mujoco.mjtStage.mjSTAGE_POS.value
    with sn.sensor_callback_suspended():
        t_step = t_fwd = 0.0
        for c in range(n_batch):
            v = np.zeros((batch, m.nv))
            hd = b.qpos[:, sc.qpos_adr[:, 2]]
            v[:, sc.qvel_adr] = sn.wheel_velocity(np.broadcast_to(wheels[c], (batch, 3, 2)), hd)
            qvel[:] = v
            t0 = time.perf_counter()
            b.set_models(sc.nosensor_model)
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

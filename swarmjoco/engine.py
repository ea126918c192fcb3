"""The batched trial engine: many (genotype, env, start, seed) trials stepped together.

Per control cycle the engine reads every active trial's sensors with numpy (IR from MuJoCo's
rangefinders; light and sound from `swarmjoco.sensors`), updates every CTRNN at once, and hands
the joint velocities of the differential drive to `mujoco.batch.Batch`, which steps the physics of
all trials in C on its thread pool. A trial that ends leaves the batch and costs nothing more.

A trial's result depends only on its genotype, env, start and seed: all its random draws come
from its own `numpy.random.SeedSequence`, and MuJoCo's batch is bit-identical to stepping each
simulation alone. The single-trial path is this engine with a batch of one.

The engine steps physics and sensors; the rules of a trial (its start, end, fitness and
success) are those of a `swarmjoco.task.Task` made from its config. What an analysis changes in
what the robots sense (the sound disruptions of sec. 8.4-8.5) comes in as a `Perturbation`: a
hook the engine calls where the sound is computed, in the manner of Brax's environment wrappers.
The paper's path calls no hook.

`Engine.run` runs trials to their end, calling a controller (swarmjoco.controllers) each cycle;
`Engine.start` returns the same run with the controller's call taken out, stepped one cycle at a
time with commands from outside (`swarmjoco.stepping.Stepping`, which swarmjoco.envs drives).

The state of one run and its control cycle are a `swarmjoco.cycle.BatchRun`. For the paper's
team without perturbations or observers, the per-cycle work between the MuJoCo calls runs in the
compiled kernels of `swarmjoco.kernels` (the same operations as the numpy functions, fused per
trial); `Engine(kernels=False)`, or SWARMJOCO_KERNELS=0 in the environment, keeps it on the
numpy path, which every other setting takes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from mujoco import batch as mjbatch

from swarmjoco import controllers, task
from swarmjoco.cycle import BatchRun
from swarmjoco.scene import Scene, cached_scene
from swarmjoco.sensors import sensor_callback_suspended
from swarmjoco.stepping import Stepping
from swarmjoco.team import PAPER, Layout
from swarmjoco.trials import Observer, Perturbation, Results, Trial, trial_streams

# Noise draws per cycle, laid out by swarmjoco.team.NOISE_TABLE (team.Layout.noise_slices); for
# the paper's team: 24 IR, 2 light, 6 sound, 6 wheel speeds, 9 displacement.
NOISE_PER_CYCLE = PAPER.noise_per_cycle  # 47
# The compiled kernels are the default; SWARMJOCO_KERNELS=0 makes the numpy path the default
KERNELS = os.environ.get("SWARMJOCO_KERNELS", "1") != "0"


class Engine:
    """Runs batches of trials on one scene's physics (Env. L and R differ only in the light).

    `kernels`: the paper's team without perturbations or observers runs its per-cycle work in
    the compiled kernels (None: KERNELS, True unless SWARMJOCO_KERNELS=0); False: on the numpy
    path. `batch_factory`: makes the batch of simulations, called as mujoco.batch.Batch(model,
    nsim=..., nthread=...) is (default that class; the benchmark passes a timed one).
    """

    def __init__(
        self,
        nthread: int = 1,
        kernels: bool | None = None,
        batch_factory: Callable[..., Any] | None = None,
    ):
        self.nthread = int(nthread)
        self.kernels = KERNELS if kernels is None else bool(kernels)
        self.batch_factory = mjbatch.Batch if batch_factory is None else batch_factory
        self.scene: Scene = cached_scene("L")

    def scene_for(self, layout: Layout) -> Scene:
        """The scene of a team and its hardware (the paper's is made once, at start)."""
        return self.scene if layout == PAPER else cached_scene("L", layout=layout)

    def run(
        self,
        genotypes: np.ndarray,
        trials: Sequence[Trial],
        config: task.TaskConfig = task.EVOLUTION,
        perturbation: Perturbation | None = None,
        observer: Observer | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Results:
        """Run `trials` to their end and return their results.

        Args:
          genotypes: (G, 84) genes; each trial names one by index. With another controller
            (`config.controller`, swarmjoco.controllers) its parameters, (G, n_params).
          trials: the trials.
          config: task rules (evolution or postevaluation, noise, length, ...).
          perturbation: optional hooks that change what the robots sense (the sound
            disruptions of sec. 8.4-8.5: swarmjoco.analysis.disruption.Disruption).
          observer: called as observer(cycle, info) at the end of every cycle with the active
            trials' state (for recordings; None costs nothing): "trials" (their indices),
            "pose" (n, 3, 3) at the start of the cycle, "eta_heard" (the eta its sound readings
            used), "ir", "light", "sound" (after noise), "sound_self", "sound_nonself"
            (noise-free), "inputs", "neurons" (the controller's state after the update: the
            CTRNN's cell potentials), "wheels" (commanded, m/s),
            "eta" (emitted this cycle), "pose_after" (after the physics step), "collisions" (C
            after the cycle) and "end" (the end code of trials that end now, else -1).
          progress: called with the number of trials that just ended.
        """
        genotypes = np.atleast_2d(np.asarray(genotypes, dtype=float))
        n = len(trials)
        if n == 0:
            return Results.empty(config.layout.n)
        controller = controllers.get(config.controller)
        if genotypes.shape[1] != controller.n_params:
            raise ValueError(
                f"the {controller.name} controller takes {controller.n_params} parameters per "
                f"genotype, got {genotypes.shape[1]}"
            )
        for t in trials:
            if not 0 <= t.genotype < genotypes.shape[0]:
                raise IndexError(f"trial names genotype {t.genotype} of {genotypes.shape[0]}")
        _check_starts(trials, config.layout)
        with sensor_callback_suspended():
            run = self._batch_run(
                genotypes, trials, config, controller, perturbation, observer, progress
            )
            return run.go()

    def start(
        self,
        trials: Sequence[Trial],
        config: task.TaskConfig = task.EVOLUTION,
        perturbation: Perturbation | None = None,
        observer: Observer | None = None,
    ) -> Stepping:
        """Start `trials` to be stepped one cycle at a time with commands from outside.

        The trials' start poses, noise and rules are those `run` gives them (their genotype
        index is ignored: no controller runs); `Stepping.step` takes every robot's wheel speeds
        and eta in each cycle. `perturbation` and `observer` are those of `run`.
        """
        if not trials:
            raise ValueError("Engine.start needs at least one trial")
        _check_starts(trials, config.layout)
        trials = [replace(t, genotype=0) for t in trials]
        with sensor_callback_suspended():
            run = self._batch_run(
                np.zeros((1, 0)), trials, config, controllers.EXTERNAL, perturbation, observer
            )
        return Stepping(run)

    def _batch_run(
        self,
        genotypes: np.ndarray,
        trials: Sequence[Trial],
        config: task.TaskConfig,
        controller: controllers.Controller,
        perturbation: Perturbation | None,
        observer: Observer | None,
        progress: Callable[[int], None] | None = None,
    ) -> BatchRun:
        """The BatchRun of `trials` before their first cycle: their streams drawn from their
        seeds (`trial_streams`), their results not yet filled in."""
        streams = [trial_streams(t.seed) for t in trials]
        out = Results.unfinished(len(trials), config.layout.n)
        return BatchRun(
            self, genotypes, list(trials), streams, out, config, controller, perturbation,
            observer, progress,
        )  # fmt: skip


def _check_starts(trials: Sequence[Trial], layout: Layout) -> None:
    n_starts = layout.n_starts
    for t in trials:
        if t.start is not None and t.start >= n_starts:
            raise ValueError(
                f"start index {t.start} (P{t.start + 1}): this team has P1..P{n_starts}"
            )


# ----------------------------------------------------------------------------------------------
# Process-level entry points (picklable, module-level: for process pools and Dask workers)
_ENGINE: Engine | None = None


def process_engine() -> Engine:
    """This process's engine, made once (one MuJoCo scene per process)."""
    global _ENGINE
    if _ENGINE is None:
        _ENGINE = Engine(nthread=1)
    return _ENGINE


def run_trials(
    genotypes: np.ndarray,
    trials: Sequence[Trial],
    config: task.TaskConfig = task.EVOLUTION,
    perturbation: Perturbation | None = None,
) -> Results:
    """Run `trials` on this process's engine (parallel.run_chunk, the worker task, calls it)."""
    return process_engine().run(genotypes, trials, config, perturbation=perturbation)


def genotype_trials(n_genotypes: int, trial_seeds: Sequence[int]) -> list[Trial]:
    """Evolution's trials: every genotype meets the same seeds; the first half in Env. L.

    With the paper's 12 seeds per generation this is 6 trials in Env. L and 6 in Env. R per
    genotype, shared by the whole population (docs/model.md section 11).
    """
    k = len(trial_seeds)
    envs = ["L" if j < k // 2 else "R" for j in range(k)]
    return [
        Trial(genotype=i, env=envs[j], seed=int(trial_seeds[j]))
        for i in range(n_genotypes)
        for j in range(k)
    ]

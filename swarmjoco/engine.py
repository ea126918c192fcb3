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
`Engine.start` returns a `Stepping` instead, the same run with the controller's call taken out:
it hands out each cycle's network inputs and takes every robot's wheel speeds and eta from
outside, one cycle at a time (the environments of swarmjoco.envs drive it).

For the paper's team without perturbations or observers, the per-cycle work between the MuJoCo
calls runs in the compiled kernels of `swarmjoco.kernels` (the same operations as the numpy
functions, fused per trial); `Engine(kernels=False)`, or SWARMJOCO_KERNELS=0 in the environment,
keeps it on the numpy path, which every other setting takes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple, Protocol

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from swarmjoco import controllers as cs
from swarmjoco import geometry as g
from swarmjoco import sensors as sn
from swarmjoco import task as tk
from swarmjoco import team as tm
from swarmjoco.controllers import ctrnn
from swarmjoco.scene import Scene, cached_scene, check_env

NOISE_CHUNK = 100  # cycles of noise drawn at once per trial (the stream is the same for any chunk)
# Noise draws per cycle, laid out by swarmjoco.team.NOISE_TABLE (team.Layout.noise_slices); for
# the paper's team: 24 IR, 2 light, 6 sound, 6 wheel speeds, 9 displacement.
NOISE_PER_CYCLE = tm.PAPER.noise_per_cycle  # 47
_POS = mujoco.mjtStage.mjSTAGE_POS.value
# The compiled kernels are the default; SWARMJOCO_KERNELS=0 makes the numpy path the default
KERNELS = os.environ.get("SWARMJOCO_KERNELS", "1") != "0"


@dataclass(frozen=True)
class Trial:
    """One trial: which genotype (index into the genotype array), where, from where, which seed."""

    genotype: int
    env: str
    seed: int
    start: int | None = None  # None: random start (sec. 3); 0..11: postevaluation start P1..P12

    def __post_init__(self) -> None:
        check_env(self.env)
        if self.start is not None and not 0 <= self.start:
            raise ValueError(f"start index must be >= 0 (0..11: P1..P12) or None, not {self.start}")


class PerturbationRun:
    """What one `Engine.run` calls of a perturbation, over its active trials (arrays of n).

    Each method is a hook at the point where the engine computes what it changes; this base
    class changes nothing, so a perturbation overrides only the hooks it needs.
    """

    def sound_sources(self, t: int, centres: np.ndarray) -> np.ndarray | None:
        """Where each robot hears each other robot in cycle t: (n, N receivers, N emitters, 2)
        positions (sensors.sound_components' `source_xy`), from the centres (n, N, 2); None:
        at their centres."""
        return None

    def sound(self, t: int, sound: np.ndarray) -> np.ndarray:
        """The sound readings (n, N, 2: S1, S2) the robots' networks take in cycle t, given the
        readings after noise."""
        return sound

    def keep(self, mask: np.ndarray) -> None:
        """Trials end: keep the state of the trials where `mask` (n,) is True, in order."""


class Perturbation(Protocol):
    """A change of what the robots sense, supplied by an analysis (swarmjoco.analysis.disruption).

    It is data (frozen, picklable: it goes to worker processes with its trials); `start` makes
    the state of one run from each trial's perturbation stream (`trial_streams`), or returns
    None if it changes nothing (the engine then runs the trials as undisturbed, on the kernels
    where it can).
    """

    def start(
        self, rngs: Sequence[np.random.Generator], layout: tm.Layout
    ) -> PerturbationRun | None: ...


@dataclass
class Results:
    """Per-trial outcome arrays, in the order of the trials given to `run`."""

    fitness: np.ndarray  # cm
    gain_sum: np.ndarray  # cm, with the dispersal factor
    P: np.ndarray
    K: np.ndarray
    collisions: np.ndarray  # C (a robot-robot contact counts 2)
    robot_wall: np.ndarray  # robot-wall collision onsets
    robot_robot: np.ndarray  # robot-robot collision onsets (pairs)
    end: np.ndarray  # end cause codes (swarmjoco.task END_NAMES)
    cycles: np.ndarray  # T, the last cycle
    final_distance: np.ndarray  # m, centroid to light at the end
    eta_emitted_mean: np.ndarray  # (n, 3): each robot's mean emitted eta over the trial's cycles
    # behaviour descriptors (docs/model.md, Behaviour descriptors)
    first_leg: np.ndarray  # the leg the centroid entered first (task.LEG_NAMES codes)
    cohesive_share: np.ndarray  # share of the trial's cycles with S_t = 0
    al_ahead: np.ndarray  # m, mean over the cycles of R_AL's lead on the R_IR towards the light

    @property
    def success(self) -> np.ndarray:
        """Whether each trial succeeded (task.success, the one success rule)."""
        return tk.success(self.end, self.collisions)

    @staticmethod
    def empty(n_robots: int = 3) -> Results:
        """The results of no trials."""
        e = np.zeros(0)
        i = e.astype(int)
        return Results(e, e, e, e, e, e, e, i, i, e, np.zeros((0, n_robots)), i, e, e)

    def record(self, i: int) -> dict:
        return {
            "fitness": float(self.fitness[i]),
            "parts": {
                "gain_sum": float(self.gain_sum[i]),
                "P": float(self.P[i]),
                "K": float(self.K[i]),
                "collisions": int(self.collisions[i]),
                "robot_wall": int(self.robot_wall[i]),
                "robot_robot": int(self.robot_robot[i]),
            },
            "end": tk.END_NAMES[int(self.end[i])],
            "cycles": int(self.cycles[i]),
            "final_distance": float(self.final_distance[i]),
        }

    def select(self, index) -> Results:
        """The results of the trials `index` (a slice, indices or a mask) picks."""
        return Results(**{k: getattr(self, k)[index] for k in Results.__dataclass_fields__})

    @staticmethod
    def concatenate(parts: Sequence[Results]) -> Results:
        names = Results.__dataclass_fields__
        return Results(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in names})


def trial_streams(
    seed: int,
) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The start, noise and perturbation generators of a trial seed."""
    s_start, s_noise, s_disrupt = np.random.SeedSequence(int(seed)).spawn(3)
    return (
        np.random.default_rng(s_start),
        np.random.default_rng(s_noise),
        np.random.default_rng(s_disrupt),
    )


def start_pose(trial: Trial, rng: np.random.Generator, layout: tm.Layout = tm.PAPER) -> np.ndarray:
    """A trial's (N, 3) start pose (task.start_pose)."""
    return tk.start_pose(trial.start, rng, layout)


Observer = Callable[[int, dict], None]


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
        self._light = {env: np.array(g.LIGHT_POSITIONS[env], dtype=float) for env in ("L", "R")}

    def scene_for(self, layout: tm.Layout) -> Scene:
        """The scene of a team and its hardware (the paper's is made once, at start)."""
        return self.scene if layout == tm.PAPER else cached_scene("L", layout=layout)

    def run(
        self,
        genotypes: np.ndarray,
        trials: Sequence[Trial],
        config: tk.TaskConfig = tk.EVOLUTION,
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
        controller = cs.get(config.controller)
        if genotypes.shape[1] != controller.n_params:
            raise ValueError(
                f"the {controller.name} controller takes {controller.n_params} parameters per "
                f"genotype, got {genotypes.shape[1]}"
            )
        for t in trials:
            if not 0 <= t.genotype < genotypes.shape[0]:
                raise IndexError(f"trial names genotype {t.genotype} of {genotypes.shape[0]}")
        _check_starts(trials, config.layout)
        with sn.sensor_callback_suspended():
            run = _Run(
                self, genotypes, list(trials), config, controller, perturbation, observer, progress
            )
            return run.go()

    def start(
        self,
        trials: Sequence[Trial],
        config: tk.TaskConfig = tk.EVOLUTION,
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
        with sn.sensor_callback_suspended():
            run = _Run(
                self, np.zeros((1, 0)), trials, config, cs.EXTERNAL, perturbation, observer, None
            )
        return Stepping(run)


def _check_starts(trials: Sequence[Trial], layout: tm.Layout) -> None:
    n_starts = layout.n_starts
    for t in trials:
        if t.start is not None and t.start >= n_starts:
            raise ValueError(
                f"start index {t.start} (P{t.start + 1}): this team has P1..P{n_starts}"
            )


class Sensed(NamedTuple):
    """Step (1) of a cycle over the active trials (docs/model.md, Time step): the poses the
    readings were taken at (n, N, 3), the readings after noise (IR (n, N_IR, 12), light, sound
    (n, N, 2)), the noise-free sound components, the network inputs (n, N, 6) and the robots'
    types in that cycle."""

    pose: np.ndarray
    ir: np.ndarray
    light: np.ndarray
    sound: np.ndarray
    sound_self: np.ndarray
    sound_nonself: np.ndarray
    inputs: np.ndarray
    kinds: tuple[str, ...]

    def take(self, mask: np.ndarray) -> Sensed:
        """The readings of the trials where `mask` (n,) is True, in order."""
        return Sensed(*(v[mask] for v in self[:-1]), self.kinds)


class _Run:
    """The state of one `Engine.run`: arrays over the active trials, compacted as trials end."""

    def __init__(
        self, engine, genotypes, trials, config, controller, perturbation, observer, progress
    ):
        self.task = tk.Task(config)
        lay = self.layout = config.layout
        sc = engine.scene_for(lay)
        self.paper = lay == tm.PAPER
        nr = self.nr = lay.n
        sl = lay.noise_slices
        self.s_ir, self.s_light, self.s_sound = sl["ir"], sl["light"], sl["sound"]
        self.s_wheel, self.s_disp = sl["wheel"], sl["displacement"]
        self.noise_per_cycle = lay.noise_per_cycle
        self.ir_range = lay.ir_range
        self.n_ir_sensing, self.n_al_sensing = len(lay.ir_sensing), len(lay.al_sensing)
        # the rows of the network inputs: (R_IR, R_AL, their rows in the IR and light arrays)
        self.rows = {}
        for kinds in {lay.kinds, lay.kinds_at(config.cycles + 1)}:
            ir_now = lay.robots_of(kinds, "IR")
            al_now = lay.robots_of(kinds, "AL")
            self.rows[kinds] = (
                ir_now,
                al_now,
                [lay.ir_sensing.index(i) for i in ir_now],
                [lay.al_sensing.index(i) for i in al_now],
            )
        self.sc, self.config, self.observer, self.progress = sc, config, observer, progress
        n = len(trials)
        self.batch = engine.batch_factory(sc.model, nsim=n, nthread=engine.nthread)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.sensordata = self.batch.bind("sensordata")

        # the controller (swarmjoco.controllers); self.net: its decoded parameters per trial
        self.controller = controller
        self.ctrnn = self.controller.name == "ctrnn"
        nets = self.controller.decode(genotypes)
        self.net = nets.take(np.array([t.genotype for t in trials]))
        self.ids = np.arange(n)  # batch simulation of each active trial == its trial index
        self.light_xy = np.stack([engine._light[t.env] for t in trials])
        streams = [trial_streams(t.seed) for t in trials]
        self.noise_rngs = [s[1] for s in streams]
        task = self.task
        pose0 = np.stack([task.start(t.start, s[0]) for t, s in zip(trials, streams, strict=True)])
        # the perturbation's hooks (None: the paper's path, which calls none)
        self.hook = None
        if perturbation is not None:
            self.hook = perturbation.start([s[2] for s in streams], lay)

        q = np.zeros((n, sc.model.nq))
        q[:, sc.qpos_adr] = pose0
        self.qpos[:] = q
        self.qvel[:] = 0.0
        self.ctrl[:] = 0.0
        self.batch.forward(stage=_POS)
        # joint positions and sensor values of the active trials at the current state: read once
        # after each physics step, used by the bookkeeping and then by the next cycle's sensors
        self.pose_now = self.qpos[:, sc.qpos_adr]
        self.sensors_now = self.sensordata.copy()

        self.y = self.controller.initial_state(n, nr)  # the CTRNN's: (n, nr, 14) zeros
        self.eta_prev = np.zeros((n, nr))  # the speakers are silent before the first cycle
        self.contact_prev = self.sensordata[:, sc.contact_adr] > 0
        self.C = np.zeros(n)
        self.n_wall = np.zeros(n)
        self.n_robot = np.zeros(n)
        self.eta_sum = np.zeros((n, nr))
        # descriptors: first leg entered, cycles with S_t = 0, sum of R_AL's lead (m)
        self.first_leg = np.full(n, tk.NO_LEG)
        self.cohesive = np.zeros(n)
        self.ahead_sum = np.zeros(n)
        self.tracker = task.tracker(pose0[:, :, :2].mean(axis=1))
        # the robots' joints are the whole qpos and qvel, robot by robot (swarmjoco's scene): a
        # trial's (3, 3) poses and velocities are then its rows reshaped, no gather or scatter
        plain = np.arange(nr * 3).reshape(nr, 3)
        self._qpos_plain = sc.model.nq == plain.size and np.array_equal(sc.qpos_adr, plain)
        self._qvel_plain = sc.model.nv == plain.size and np.array_equal(sc.qvel_adr, plain)
        self.noise = None
        self.out = {
            "fitness": np.zeros(n),
            "gain_sum": np.zeros(n),
            "P": np.zeros(n),
            "K": np.zeros(n),
            "collisions": np.zeros(n),
            "robot_wall": np.zeros(n),
            "robot_robot": np.zeros(n),
            "end": np.full(n, -1, dtype=int),
            "cycles": np.zeros(n, dtype=int),
            "final_distance": np.zeros(n),
            "eta_emitted_mean": np.zeros((n, nr)),
            "first_leg": np.full(n, tk.NO_LEG),
            "cohesive_share": np.zeros(n),
            "al_ahead": np.full(n, np.nan),
        }
        # the compiled kernels (swarmjoco.kernels) for the paper's team and its CTRNN, when
        # nothing needs the numpy path's intermediate arrays (observers) or calls hooks in it
        self.kernels = None
        if (
            engine.kernels
            and self.ctrnn
            and self.paper
            and self.hook is None
            and observer is None
            and self._qpos_plain
            and self._qvel_plain
        ):
            from swarmjoco import kernels

            self.kernels = kernels
            self.noise_code = kernels.NOISE_MODES[config.noise_mode] if config.noise else 0
            self.no_noise = np.zeros((1, 1, self.noise_per_cycle))  # never read: noise off
            post = config.mode == "postevaluation"
            self.mode_code = kernels.POSTEVALUATION if post else kernels.EVOLUTION
            self.form_code = kernels.DISPERSAL_FORMS[config.dispersal]
            self.constants = kernels.constants(config.max_collisions)
            # exp(-(y + beta)) at the start of the first cycle, as ctrnn.sigmoid takes it
            e = np.add(self.y, self.net.bias[:, None, :])
            np.negative(e, out=e)
            self.e = np.exp(e, out=e)

    # ------------------------------------------------------------------------------------------
    def _draw_noise(self) -> None:
        """The next NOISE_CHUNK cycles of every active trial's noise, U(-0.1, 0.1).

        Generator.uniform(low, high) is low + (high - low) * random(), one double per draw; the
        same two operations on a buffer filled in place by random() give the same numbers from
        the same streams, without a fresh array per trial and a stack of them every chunk.
        """
        n = len(self.noise_rngs)
        if self.noise is None or self.noise.shape[0] != n:
            self.noise = np.empty((n, NOISE_CHUNK, self.noise_per_cycle))
        buf = self.noise
        for i, r in enumerate(self.noise_rngs):
            r.random(out=buf[i])
        if self.kernels is not None:
            return  # the kernels apply low + (high - low) x to each draw they use
        low, high = -sn.NOISE_AMPLITUDE, sn.NOISE_AMPLITUDE
        np.multiply(buf, high - low, out=buf)
        np.add(buf, low, out=buf)

    def _sound(self, pose: np.ndarray, t: int, mics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The self and non-self sound components, where the perturbation says the robots hear
        each other (the sound_sources hook), else at their centres."""
        src = None if self.hook is None else self.hook.sound_sources(t, pose[:, :, :2])
        lay = None if self.paper else self.layout
        return sn.sound_components(pose, self.eta_prev, source_xy=src, mics=mics, layout=lay)

    # ------------------------------------------------------------------------------------------
    def go(self) -> Results:
        cfg = self.config
        cycle = self._numpy_cycle if self.kernels is None else self._kernel_cycle
        for t in range(1, cfg.cycles + 1):
            if cfg.noise and (t - 1) % NOISE_CHUNK == 0:
                self._draw_noise()
            end, centroid, dist_light = cycle(t)
            if self.kernels is None:  # the kernels' bookkeeping adds the descriptors' terms
                self._describe(t, self.pose_now[:, :, :2], centroid, dist_light)
            done = end >= 0
            if done.any():
                self._finish(done, end, t, centroid, dist_light)
                if not self.ids.size:
                    break
        return Results(**self.out)

    def _physics(self, ids: np.ndarray) -> None:
        """(4) One MuJoCo step without sensors, then the sensors at the new state.

        While no trial has ended, the ids are all the batch's simulations: None says so without
        the batch's check of 480 ids per call (every simulation steps alone either way).
        """
        sims = None if len(ids) == self.batch.nsim else ids
        self.batch.set_models(self.sc.nosensor_model)
        self.batch.step(ids=sims)
        self.batch.set_models(None)
        self.batch.forward(ids=sims, stage=_POS)

    def _numpy_cycle(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cycle t with the numpy functions; the end causes, centroids and light distances."""
        sensed = self._sense(t)
        # (2)-(3) every controller once (the CTRNN: ctrnn_step, motor_outputs); wheel speeds
        # and eta of cycle t
        self.y, wheels, eta = self.controller.step(self.y, sensed.inputs, self.net, sensed.kinds)
        return self._act(t, sensed, wheels, eta)

    def _sense(self, t: int) -> Sensed:
        """(1) Every active trial's readings at the current poses, sound with the eta of cycle
        t-1, after noise, and the network inputs they make (what a controller is handed)."""
        sc, cfg = self.sc, self.config
        noise_on = cfg.noise
        mode = cfg.noise_mode
        paper, lay, nr = self.paper, self.layout, self.nr
        n_ir, n_al = self.n_ir_sensing, self.n_al_sensing
        n = len(self.ids)
        pose = self.pose_now
        sd = self.sensors_now
        ir = sn.ir_readings(sd[:, sc.ir_adr], self.ir_range)
        mics, al_points, al_axes = sn.sensor_points(pose, None if paper else lay)
        light = sn.light_readings_at(al_points, al_axes, self.light_xy)
        s_self, s_nonself = self._sound(pose, t, mics)
        sound = sn.sound_readings(s_self, s_nonself)
        if noise_on:
            u = self.noise[:, (t - 1) % NOISE_CHUNK]
            ir = np.clip(sn.apply_noise(ir, u[:, self.s_ir].reshape(n, n_ir, 12), mode), 0.0, 1.0)
            light = np.clip(sn.apply_noise(light, u[:, self.s_light], mode), 0.0, 1.0)
            sound = np.clip(
                sn.apply_noise(sound, u[:, self.s_sound].reshape(n, nr, 2), mode), 0.0, 1.0
            )
        # the perturbation's readings hook (the IID test, sec. 8.5: what a microphone reports,
        # noise included)
        if self.hook is not None:
            sound = self.hook.sound(t, sound)
        kinds = lay.kinds_at(t)
        if paper:
            inputs = sn.network_inputs(ir, light, sound)
        else:
            # the robots' current types choose their inputs (a role change: from cycle k)
            light = light.reshape(n, n_al, 2)
            ir_now, al_now, ir_of, al_of = self.rows[kinds]
            inputs = sn.team_inputs(ir, light, sound, ir_now, al_now, ir_of, al_of)
        return Sensed(pose, ir, light, sound, s_self, s_nonself, inputs, kinds)

    def _act(
        self, t: int, sensed: Sensed, wheels: np.ndarray, eta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(4)-(5) of cycle t from the wheel speeds (n, N, 2) and eta (n, N) commanded after
        the readings `sensed`: the drive, one physics step, collision onsets, fitness terms and
        end rules; the end causes, centroids and light distances."""
        sc, cfg = self.sc, self.config
        noise_on = cfg.noise
        nr = self.nr
        ids = self.ids
        n = len(ids)
        pose = sensed.pose
        drive = wheels
        if noise_on:
            u = self.noise[:, (t - 1) % NOISE_CHUNK]
            drive = wheels * (1.0 + u[:, self.s_wheel].reshape(n, nr, 2))
        vel = sn.wheel_velocity(drive, pose[..., 2])
        if noise_on:
            vel = vel * (1.0 + u[:, self.s_disp].reshape(n, nr, 3))
        if self._qvel_plain:
            qv = vel.reshape(n, sc.model.nv)
        else:
            qv = np.zeros((n, sc.model.nv))
            qv[:, sc.qvel_adr] = vel
        self.qvel[ids] = qv
        self.ctrl[ids[:, None], sc.speaker_ctrl] = eta
        # (4) physics: one MuJoCo step without sensors, then the sensors at the new state
        self._physics(ids)
        eta_heard, self.eta_prev = self.eta_prev, eta
        self.eta_sum += eta
        # (5) collision onsets, fitness terms, end rules
        self.sensors_now = self.sensordata[ids]
        if self._qpos_plain:
            self.pose_now = self.qpos[ids].reshape(n, nr, 3)
        else:
            self.pose_now = self.qpos[ids][:, sc.qpos_adr]
        contact = self.sensors_now[:, sc.contact_adr] > 0
        wall_on, robot_on = tk.collision_onsets(contact, self.contact_prev, nr)
        self.contact_prev = contact
        self.n_wall += wall_on
        self.n_robot += robot_on
        self.C += wall_on + 2 * robot_on
        xy = self.pose_now[:, :, :2]
        centroid = self.tracker.update(xy)
        dist_light = tk.norm2(centroid - self.light_xy)  # = np.linalg.norm(axis=-1)
        end = self.task.end(t, self.C, dist_light, robot_on)
        if self.observer is not None:
            self.observer(
                t,
                {
                    "trials": ids.copy(),
                    "pose": pose,
                    "eta_heard": eta_heard,
                    "ir": sensed.ir,
                    "light": sensed.light,
                    "sound": sensed.sound,
                    "sound_self": sensed.sound_self,
                    "sound_nonself": sensed.sound_nonself,
                    "inputs": sensed.inputs,
                    "neurons": self.y.copy(),
                    "wheels": wheels,
                    "eta": eta,
                    "pose_after": self.pose_now.copy(),
                    "collisions": self.C.copy(),
                    "end": end,
                },
            )
        return end, centroid, dist_light

    def _kernel_cycle(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cycle t in the compiled kernels (the same numbers as `_numpy_cycle`)."""
        kn, sc, cfg, net, tr = self.kernels, self.sc, self.config, self.net, self.tracker
        ids = self.ids
        n = len(ids)
        noise = self.noise if self.noise_code else self.no_noise
        row = (t - 1) % NOISE_CHUNK
        # (1)-(2) sensors at the current poses (sound with the eta of cycle t-1), every CTRNN
        inputs = np.empty((n, 3, ctrnn.N_SENSORY))
        neg = np.empty_like(self.y)
        kn.sense_and_update(
            self.pose_now, self.sensordata, ids, sc.ir_adr, self.light_xy, self.eta_prev, noise,
            row, self.noise_code, self.s_ir.start, self.s_light.start, self.s_sound.start,
            self.ir_range, self.y, self.e, net.w_sensory_inter, net.w_inter_inter,
            net.w_inter_output, net.tau, net.bias, net.gain, inputs, neg, self.constants,
        )  # fmt: skip
        # (3) wheel speeds and eta of cycle t; numpy's exp is the sigmoids' (ctrnn.sigmoid)
        self.e = np.exp(neg, out=neg)
        eta = np.empty((n, 3))
        kn.act(
            self.e, self.pose_now, noise, row, self.noise_code != 0, self.s_wheel.start,
            self.s_disp.start, ids, sc.speaker_ctrl, self.qvel, self.ctrl, eta, self.eta_sum,
            self.constants,
        )  # fmt: skip
        self._physics(ids)
        self.eta_prev = eta
        # (5) collision onsets, fitness terms, end rules, the behaviour descriptors' terms (what
        # _describe does on the numpy path); the kernels read the batch's qpos and sensordata
        # in place (self.sensors_now is the numpy path's copy)
        self.pose_now = np.empty((n, 3, 3))
        centroid = np.empty((n, 2))
        dist_light, gain, dispersal, s_rho = (np.empty(n) for _ in range(4))
        end = np.empty(n, dtype=np.int64)
        spread = kn.bookkeeping(
            self.qpos, self.sensordata, ids, sc.contact_adr, self.contact_prev, tr.c0, tr.best,
            self.light_xy, self.C, self.n_wall, self.n_robot, t, self.mode_code, cfg.early_end,
            t >= cfg.cycles, cfg.collisions_allowed, centroid, dist_light, gain, dispersal,
            s_rho, end, self.pose_now, self.first_leg, self.cohesive, self.ahead_sum,
            self.constants, kn.END_CODES, kn.LEG_CODES,
        )  # fmt: skip
        if spread:  # tanh(0) = 0: only a dispersed group needs numpy's tanh
            np.tanh(s_rho, out=s_rho)
        kn.add_gains(tr.gain_sum, gain, s_rho, self.form_code, spread > 0)
        tr.dispersal = dispersal
        return end, centroid, dist_light

    def _describe(self, t, xy, centroid, dist_light) -> None:
        """This cycle's share of the behaviour descriptors on the numpy path (the kernel path's
        `bookkeeping` does the same operations)."""
        np.copyto(self.first_leg, tk.leg_of(centroid), where=self.first_leg == tk.NO_LEG)
        self.cohesive += self.tracker.dispersal == 0.0
        ir, al = self.rows[self.layout.kinds_at(t)][:2]
        if ir and al:
            self.ahead_sum += tk.al_ahead(xy, centroid, self.light_xy, dist_light, ir, al)

    def _finish(self, done, end, t, centroid, dist_light) -> None:
        idx = self.ids[done]
        tr = self.tracker
        f, k, p = self.task.fitness(
            tr.c0[done], centroid[done], self.light_xy[done], self.C[done], tr.gain_sum[done]
        )
        o = self.out
        o["gain_sum"][idx] = tr.gain_sum[done]
        o["K"][idx] = k
        o["P"][idx] = p
        o["fitness"][idx] = f
        o["collisions"][idx] = self.C[done]
        o["robot_wall"][idx] = self.n_wall[done]
        o["robot_robot"][idx] = self.n_robot[done]
        o["end"][idx] = end[done]
        o["cycles"][idx] = t
        o["final_distance"][idx] = dist_light[done]
        o["eta_emitted_mean"][idx] = self.eta_sum[done] / t
        o["first_leg"][idx] = self.first_leg[done]
        o["cohesive_share"][idx] = self.cohesive[done] / t
        if self.rows[self.layout.kinds][0] and self.rows[self.layout.kinds][1]:
            o["al_ahead"][idx] = self.ahead_sum[done] / t
        keep = ~done
        self.ids = self.ids[keep]
        self.net = self.net.take(keep)
        self.light_xy = self.light_xy[keep]
        self.noise_rngs = [r for r, kk in zip(self.noise_rngs, keep, strict=True) if kk]
        if self.noise is not None:
            self.noise = self.noise[keep]
        if self.hook is not None:
            self.hook.keep(keep)
        self.y, self.eta_prev = self.y[keep], self.eta_prev[keep]
        if self.kernels is not None:
            self.e = self.e[keep]
        self.contact_prev = self.contact_prev[keep]
        self.pose_now = self.pose_now[keep]
        if self.kernels is None:  # the kernels read the batch's sensordata in place
            self.sensors_now = self.sensors_now[keep]
        self.C, self.n_wall, self.n_robot = self.C[keep], self.n_wall[keep], self.n_robot[keep]
        self.eta_sum = self.eta_sum[keep]
        self.first_leg, self.cohesive = self.first_leg[keep], self.cohesive[keep]
        self.ahead_sum = self.ahead_sum[keep]
        self.tracker.keep(keep)
        if self.progress is not None:
            self.progress(int(done.sum()))


@dataclass
class CycleReport:
    """What one `Stepping.step` did to the trials active in that cycle (arrays over them)."""

    trials: np.ndarray  # (n,) their indices in the trials given to Engine.start
    end: np.ndarray  # (n,) end code (task.END_NAMES) of each trial that ended now, else -1
    # the fitness parts after the cycle (docs/model.md, Task): gain_sum (cm) and C so far, K
    # of the centroid now, P of C; fitness = K * P * gain_sum is what the trial would score if
    # it ended now, and for a trial that ended in this cycle its fitness (Results.fitness)
    fitness: np.ndarray
    gain_sum: np.ndarray
    K: np.ndarray
    P: np.ndarray
    collisions: np.ndarray
    pose: np.ndarray  # (n, N, 3) after the physics step
    eta: np.ndarray  # (n, N) emitted in this cycle (heard in the next)
    # (n, N, 6) the network inputs at the poses after the step: step (1) of the next cycle (for
    # a trial that ended now, what its robots would have sensed next)
    inputs: np.ndarray


class Stepping:
    """Trials stepped one control cycle at a time, every robot's wheel speeds and eta handed in
    from outside (the environments of swarmjoco.envs); made by `Engine.start`.

    It is the run `Engine.run` makes, on its numpy path, with the controller's call taken out:
    `inputs` is step (1) of the current cycle (docs/model.md, Time step), what a controller
    would be handed, and `step(wheels, eta)` does steps (4)-(5) with those commands, then
    step (1) of the next cycle. A controller's outputs fed in through `step` give the trials
    `Engine.run` gives with that controller, number for number. Trials that end leave, as in
    `run`; `results()` holds the outcome of those that have ended.
    """

    def __init__(self, run: _Run):
        self._run = run
        self.cycle = 1  # the cycle the next `step` runs
        if run.config.noise:
            run._draw_noise()
        self._sensed = run._sense(1)

    @property
    def trials(self) -> np.ndarray:
        """(n,) indices of the active trials, in the order of every array here."""
        return self._run.ids.copy()

    @property
    def inputs(self) -> np.ndarray:
        """(n, N, 6) the active trials' network inputs of the current cycle (after noise)."""
        return self._sensed.inputs

    @property
    def pose(self) -> np.ndarray:
        """(n, N, 3) the active trials' poses at the start of the current cycle."""
        return self._sensed.pose

    @property
    def eta_heard(self) -> np.ndarray:
        """(n, N) the eta the loudspeakers sound in the current cycle (emitted in the last)."""
        return self._run.eta_prev

    @property
    def done(self) -> bool:
        """Whether every trial has ended."""
        return not self._run.ids.size

    def results(self) -> Results:
        """The outcome of every trial (the entries of trials still running are not final)."""
        return Results(**{k: v.copy() for k, v in self._run.out.items()})

    def step(self, wheels: np.ndarray, eta: np.ndarray) -> CycleReport:
        """Run the current cycle with wheel speeds (n, N, 2) in m/s and eta (n, N) for the
        active trials, as a controller would return them (docs/model.md, Controllers)."""
        run = self._run
        if self.done:
            raise RuntimeError("every trial has ended: start new ones with Engine.start")
        n, nr = len(run.ids), run.nr
        wheels = np.asarray(wheels, dtype=float)
        eta = np.array(eta, dtype=float)  # kept as what the loudspeakers sound next cycle
        if wheels.shape != (n, nr, 2) or eta.shape != (n, nr):
            raise ValueError(
                f"{n} active trials of {nr} robots take wheel speeds ({n}, {nr}, 2) and eta "
                f"({n}, {nr}), not {wheels.shape} and {eta.shape}"
            )
        t = self.cycle
        with sn.sensor_callback_suspended():
            end, centroid, dist_light = run._act(t, self._sensed, wheels, eta)
        run._describe(t, run.pose_now[:, :, :2], centroid, dist_light)
        tr = run.tracker
        fitness, k, p = run.task.fitness(tr.c0, centroid, run.light_xy, run.C, tr.gain_sum)
        ids = run.ids.copy()
        # step (1) of the next cycle, for every trial of this one (those that end now too)
        if run.config.noise and t % NOISE_CHUNK == 0:
            run._draw_noise()
        sensed = run._sense(t + 1)
        report = CycleReport(
            ids, end.copy(), fitness, tr.gain_sum.copy(), k, p, run.C.copy(),
            run.pose_now.copy(), eta.copy(), sensed.inputs,
        )  # fmt: skip
        done = end >= 0
        if done.any():
            run._finish(done, end, t, centroid, dist_light)
            sensed = sensed.take(~done)
        self._sensed = sensed
        self.cycle = t + 1
        return report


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
    config: tk.TaskConfig = tk.EVOLUTION,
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

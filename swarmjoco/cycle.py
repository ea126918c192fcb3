"""One batch of trials under way: its state and its control cycle (docs/model.md, Time step).

A `BatchRun` holds the arrays of one `engine.Engine.run` (or `Engine.start`) over the trials still
active, compacted as trials end, and the `mujoco.batch.Batch` that steps their physics. Its cycle
is the numpy path's (`sense`, the controller, `act`: the functions of swarmjoco.sensors,
controller and task, the model's reference) or, for the paper's team and CTRNN without
perturbations or observers, the compiled kernels' (swarmjoco.kernels: the same operations fused
per trial). `go` runs the trials to their end; a `swarmjoco.stepping.Stepping` calls `sense`,
`act`, `describe` and `finish` with commands from outside instead of a controller's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import mujoco
import numpy as np

from swarmjoco import sensors
from swarmjoco.controllers import ctrnn
from swarmjoco.geometry import LIGHT_POSITIONS
from swarmjoco.task import NO_LEG, Task, TaskConfig, al_ahead, collision_onsets, leg_of, norm2
from swarmjoco.team import PAPER

if TYPE_CHECKING:
    from collections.abc import Sequence

    from swarmjoco.controllers import Controller
    from swarmjoco.scene import Scene
    from swarmjoco.team import Layout
    from swarmjoco.trials import Observer, Perturbation, Results, Trial

NOISE_CHUNK = 100  # cycles of noise drawn at once per trial (the stream is the same for any chunk)
_POS = mujoco.mjtStage.mjSTAGE_POS.value


class EngineParts(Protocol):
    """What a run takes of the engine that starts it (swarmjoco.engine.Engine): the scene of a
    team's layout, the factory of MuJoCo's batch and its threads, and whether the compiled
    kernels may run."""

    kernels: bool
    nthread: int
    batch_factory: Any  # called as mujoco.batch.Batch(model, nsim=..., nthread=...)

    def scene_for(self, layout: Layout) -> Scene: ...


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


class BatchRun:
    """The state of one `Engine.run` or `Engine.start`: arrays over the active trials, compacted
    as trials end. `go` runs them to their end; `sense`, `act`, `describe` and `finish` are the
    parts of a cycle a `swarmjoco.stepping.Stepping` calls with commands from outside."""

    def __init__(
        self,
        engine: EngineParts,
        genotypes: np.ndarray,
        trials: Sequence[Trial],
        streams: Sequence[tuple[np.random.Generator, ...]],
        out: Results,
        config: TaskConfig,
        controller: Controller,
        perturbation: Perturbation | None = None,
        observer: Observer | None = None,
        progress: Callable[[int], None] | None = None,
    ):
        """The trials (trials.Trial) of `engine` before their first cycle, with their streams
        (trials.trial_streams) and their results `out` (Results.unfinished), filled in as they
        end; the controller (swarmjoco.controllers) decodes `genotypes`; the perturbation,
        observer and progress are those of Engine.run."""
        self.task = Task(config)
        self.config, self.observer, self.progress = config, observer, progress
        self.layout = config.layout
        self.scene = engine.scene_for(self.layout)
        self.paper = self.layout == PAPER
        self.n_robots = self.layout.n
        self._read_layout()
        n = len(trials)
        self._make_batch(engine, n)
        # the controller (swarmjoco.controllers); self.net: its decoded parameters per trial
        self.controller = controller
        self.ctrnn = controller.name == "ctrnn"
        self.net = controller.decode(genotypes).take(np.array([t.genotype for t in trials]))
        self.ids = np.arange(n)  # batch simulation of each active trial == its trial index
        self.light_xy = np.array([LIGHT_POSITIONS[t.env] for t in trials], dtype=float)
        self._place(self._draw_streams(trials, streams, perturbation))
        self.noise = None
        self.out = out
        # the compiled kernels (swarmjoco.kernels) for the paper's team and its CTRNN, when
        # nothing needs the numpy path's intermediate arrays (observers) or calls hooks in it
        self.kernels = None
        fused = self.ctrnn and self.paper and self.hook is None and observer is None
        if engine.kernels and fused and self._qpos_plain and self._qvel_plain:
            self._start_kernels()

    def _read_layout(self) -> None:
        """What the team's layout says the cycle reads: where each kind of noise sits in a
        cycle's draws, the IR range, and the rows of the network inputs in every team the
        robots form during the trial (R_IR, R_AL, their rows in the IR and light arrays)."""
        layout, cycles = self.layout, self.config.cycles
        sl = layout.noise_slices
        self.s_ir, self.s_light, self.s_sound = sl["ir"], sl["light"], sl["sound"]
        self.s_wheel, self.s_disp = sl["wheel"], sl["displacement"]
        self.noise_per_cycle = layout.noise_per_cycle
        self.ir_range = layout.ir_range
        self.n_ir_sensing, self.n_al_sensing = len(layout.ir_sensing), len(layout.al_sensing)
        self.rows = {}
        for kinds in {layout.kinds, layout.kinds_at(cycles + 1)}:
            ir_now = layout.robots_of(kinds, "IR")
            al_now = layout.robots_of(kinds, "AL")
            self.rows[kinds] = (
                ir_now,
                al_now,
                [layout.ir_sensing.index(i) for i in ir_now],
                [layout.al_sensing.index(i) for i in al_now],
            )

    def _make_batch(self, engine, n: int) -> None:
        """The n simulations of the batch and their arrays (bound in place: qpos, qvel, ctrl,
        sensordata)."""
        scene = self.scene
        self.batch = engine.batch_factory(scene.model, nsim=n, nthread=engine.nthread)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.sensordata = self.batch.bind("sensordata")
        # the robots' joints are the whole qpos and qvel, robot by robot (swarmjoco's scene): a
        # trial's (3, 3) poses and velocities are then its rows reshaped, no gather or scatter
        plain = np.arange(self.n_robots * 3).reshape(self.n_robots, 3)
        self._qpos_plain = scene.model.nq == plain.size and np.array_equal(scene.qpos_adr, plain)
        self._qvel_plain = scene.model.nv == plain.size and np.array_equal(scene.qvel_adr, plain)

    def _draw_streams(self, trials, streams, perturbation) -> np.ndarray:
        """From each trial's three streams: its start pose drawn from the first (returned,
        (n, N, 3)), its noise generator kept, the perturbation's state made from the third
        (self.hook; None: the paper's path, which calls no hook)."""
        self.noise_rngs = [s[1] for s in streams]
        pose0 = np.stack(
            [self.task.start(t.start, s[0]) for t, s in zip(trials, streams, strict=True)]
        )
        self.hook = None
        if perturbation is not None:
            self.hook = perturbation.start([s[2] for s in streams], self.layout)
        return pose0

    def _place(self, pose0: np.ndarray) -> None:
        """The state before the first cycle: the robots at their start poses (n, N, 3), the
        sensors read there, the controllers at rest, the speakers silent, nothing counted."""
        scene, n, n_robots = self.scene, len(pose0), self.n_robots
        q = np.zeros((n, scene.model.nq))
        q[:, scene.qpos_adr] = pose0
        self.qpos[:] = q
        self.qvel[:] = 0.0
        self.ctrl[:] = 0.0
        self.batch.forward(stage=_POS)
        # joint positions and sensor values of the active trials at the current state: read once
        # after each physics step, used by the bookkeeping and then by the next cycle's sensors
        self.pose_now = self.qpos[:, scene.qpos_adr]
        self.sensors_now = self.sensordata.copy()
        self.y = self.controller.initial_state(n, n_robots)  # the CTRNN's: (n, N, 14) zeros
        self.eta_prev = np.zeros((n, n_robots))  # the speakers are silent before the first cycle
        self.contact_prev = self.sensordata[:, scene.contact_adr] > 0
        self.C = np.zeros(n)
        self.n_wall = np.zeros(n)
        self.n_robot = np.zeros(n)
        self.eta_sum = np.zeros((n, n_robots))
        # descriptors: first leg entered, cycles with S_t = 0, sum of R_AL's lead (m)
        self.first_leg = np.full(n, NO_LEG)
        self.cohesive = np.zeros(n)
        self.ahead_sum = np.zeros(n)
        self.tracker = self.task.tracker(pose0[:, :, :2].mean(axis=1))

    def _start_kernels(self) -> None:
        """Hand the cycle to the compiled kernels: the config's codes, the task's end-rule
        numbers (Task.rule_numbers, packed by kernels.rules) and exp(-(y + beta)) at the start
        of the first cycle, as controller.sigmoid takes it."""
        from swarmjoco import kernels

        cfg = self.config
        self.kernels = kernels
        self.noise_code = kernels.NOISE_MODES[cfg.noise_mode] if cfg.noise else 0
        self.no_noise = np.zeros((1, 1, self.noise_per_cycle))  # never read: noise off
        post = cfg.mode == "postevaluation"
        self.mode_code = kernels.POSTEVALUATION if post else kernels.EVOLUTION
        self.form_code = kernels.DISPERSAL_FORMS[cfg.dispersal]
        self.rules = kernels.rules(self.task)
        e = np.add(self.y, self.net.bias[:, None, :])
        np.negative(e, out=e)
        self.e = np.exp(e, out=e)

    # ------------------------------------------------------------------------------------------
    def draw_noise(self, t: int) -> None:
        """Draw the noise of the cycles from t on when cycle t begins a chunk (noise on)."""
        if self.config.noise and (t - 1) % NOISE_CHUNK == 0:
            self._draw_chunk()

    def _draw_chunk(self) -> None:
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
        low, high = -sensors.NOISE_AMPLITUDE, sensors.NOISE_AMPLITUDE
        np.multiply(buf, high - low, out=buf)
        np.add(buf, low, out=buf)

    def _sound(self, pose: np.ndarray, t: int, mics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The self and non-self sound components, where the perturbation says the robots hear
        each other (the sound_sources hook), else at their centres."""
        src = None if self.hook is None else self.hook.sound_sources(t, pose[:, :, :2])
        layout = None if self.paper else self.layout
        return sensors.sound_components(
            pose, self.eta_prev, source_xy=src, mics=mics, layout=layout
        )

    # ------------------------------------------------------------------------------------------
    def go(self) -> Results:
        """Run every trial to its end (at most cycles 1..T) and return their results."""
        cfg = self.config
        cycle = self._numpy_cycle if self.kernels is None else self._kernel_cycle
        for t in range(1, cfg.cycles + 1):
            self.draw_noise(t)
            end, centroid, dist_light = cycle(t)
            if self.kernels is None:  # the kernels' bookkeeping adds the descriptors' terms
                self.describe(t, self.pose_now[:, :, :2], centroid, dist_light)
            done = end >= 0
            if done.any():
                self.finish(done, end, t, centroid, dist_light)
                if not self.ids.size:
                    break
        return self.out

    def _physics(self, ids: np.ndarray) -> None:
        """(4) One MuJoCo step without sensors, then the sensors at the new state.

        While no trial has ended, the ids are all the batch's simulations: None says so without
        the batch's check of 480 ids per call (every simulation steps alone either way).
        """
        sims = None if len(ids) == self.batch.nsim else ids
        self.batch.set_models(self.scene.nosensor_model)
        self.batch.step(ids=sims)
        self.batch.set_models(None)
        self.batch.forward(ids=sims, stage=_POS)

    def _numpy_cycle(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cycle t with the numpy functions; the end causes, centroids and light distances."""
        sensed = self.sense(t)
        # (2)-(3) every controller once (the CTRNN: ctrnn_step, motor_outputs); wheel speeds
        # and eta of cycle t
        self.y, wheels, eta = self.controller.step(self.y, sensed.inputs, self.net, sensed.kinds)
        return self.act(t, sensed, wheels, eta)

    def sense(self, t: int) -> Sensed:
        """(1) Every active trial's readings at the current poses, sound with the eta of cycle
        t-1, after noise, and the network inputs they make (what a controller is handed)."""
        scene, cfg = self.scene, self.config
        noise_on = cfg.noise
        mode = cfg.noise_mode
        paper, layout, n_robots = self.paper, self.layout, self.n_robots
        n_ir, n_al = self.n_ir_sensing, self.n_al_sensing
        n = len(self.ids)
        pose = self.pose_now
        sd = self.sensors_now
        ir = sensors.ir_readings(sd[:, scene.ir_adr], self.ir_range)
        mics, al_points, al_axes = sensors.sensor_points(pose, None if paper else layout)
        light = sensors.light_readings_at(al_points, al_axes, self.light_xy)
        s_self, s_nonself = self._sound(pose, t, mics)
        sound = sensors.sound_readings(s_self, s_nonself)
        if noise_on:
            u = self.noise[:, (t - 1) % NOISE_CHUNK]
            ir = np.clip(
                sensors.apply_noise(ir, u[:, self.s_ir].reshape(n, n_ir, 12), mode), 0.0, 1.0
            )
            light = np.clip(sensors.apply_noise(light, u[:, self.s_light], mode), 0.0, 1.0)
            sound = np.clip(
                sensors.apply_noise(sound, u[:, self.s_sound].reshape(n, n_robots, 2), mode),
                0.0,
                1.0,
            )
        # the perturbation's readings hook (the IID test, sec. 8.5: what a microphone reports,
        # noise included)
        if self.hook is not None:
            sound = self.hook.sound(t, sound)
        kinds = layout.kinds_at(t)
        if paper:
            inputs = sensors.network_inputs(ir, light, sound)
        else:
            # the robots' current types choose their inputs (a role change: from cycle k)
            light = light.reshape(n, n_al, 2)
            ir_now, al_now, ir_of, al_of = self.rows[kinds]
            inputs = sensors.team_inputs(ir, light, sound, ir_now, al_now, ir_of, al_of)
        return Sensed(pose, ir, light, sound, s_self, s_nonself, inputs, kinds)

    def act(
        self, t: int, sensed: Sensed, wheels: np.ndarray, eta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(4)-(5) of cycle t from the wheel speeds (n, N, 2) and eta (n, N) commanded after
        the readings `sensed`: the drive, one physics step, collision onsets, fitness terms and
        end rules; the end causes, centroids and light distances."""
        scene, cfg = self.scene, self.config
        noise_on = cfg.noise
        n_robots = self.n_robots
        ids = self.ids
        n = len(ids)
        pose = sensed.pose
        drive = wheels
        if noise_on:
            u = self.noise[:, (t - 1) % NOISE_CHUNK]
            drive = wheels * (1.0 + u[:, self.s_wheel].reshape(n, n_robots, 2))
        vel = sensors.wheel_velocity(drive, pose[..., 2])
        if noise_on:
            vel = vel * (1.0 + u[:, self.s_disp].reshape(n, n_robots, 3))
        if self._qvel_plain:
            qv = vel.reshape(n, scene.model.nv)
        else:
            qv = np.zeros((n, scene.model.nv))
            qv[:, scene.qvel_adr] = vel
        self.qvel[ids] = qv
        self.ctrl[ids[:, None], scene.speaker_ctrl] = eta
        # (4) physics: one MuJoCo step without sensors, then the sensors at the new state
        self._physics(ids)
        eta_heard, self.eta_prev = self.eta_prev, eta
        self.eta_sum += eta
        # (5) collision onsets, fitness terms, end rules
        self.sensors_now = self.sensordata[ids]
        if self._qpos_plain:
            self.pose_now = self.qpos[ids].reshape(n, n_robots, 3)
        else:
            self.pose_now = self.qpos[ids][:, scene.qpos_adr]
        contact = self.sensors_now[:, scene.contact_adr] > 0
        wall_on, robot_on = collision_onsets(contact, self.contact_prev, n_robots)
        self.contact_prev = contact
        self.n_wall += wall_on
        self.n_robot += robot_on
        self.C += wall_on + 2 * robot_on
        xy = self.pose_now[:, :, :2]
        centroid = self.tracker.update(xy)
        dist_light = norm2(centroid - self.light_xy)  # = np.linalg.norm(axis=-1)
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
        kernels, scene, cfg, net, tr = self.kernels, self.scene, self.config, self.net, self.tracker
        ids = self.ids
        n = len(ids)
        noise = self.noise if self.noise_code else self.no_noise
        row = (t - 1) % NOISE_CHUNK
        # (1)-(2) sensors at the current poses (sound with the eta of cycle t-1), every CTRNN
        inputs = np.empty((n, 3, ctrnn.N_SENSORY))
        neg = np.empty_like(self.y)
        kernels.sense_and_update(
            self.pose_now, self.sensordata, ids, scene.ir_adr, self.light_xy, self.eta_prev, noise,
            row, self.noise_code, self.s_ir.start, self.s_light.start, self.s_sound.start,
            self.ir_range, self.y, self.e, net.w_sensory_inter, net.w_inter_inter,
            net.w_inter_output, net.tau, net.bias, net.gain, inputs, neg, kernels.CONSTANTS,
        )  # fmt: skip
        # (3) wheel speeds and eta of cycle t; numpy's exp is the sigmoids' (controller.sigmoid)
        self.e = np.exp(neg, out=neg)
        eta = np.empty((n, 3))
        kernels.act(
            self.e, self.pose_now, noise, row, self.noise_code != 0, self.s_wheel.start,
            self.s_disp.start, ids, scene.speaker_ctrl, self.qvel, self.ctrl, eta, self.eta_sum,
            kernels.CONSTANTS,
        )  # fmt: skip
        self._physics(ids)
        self.eta_prev = eta
        # (5) collision onsets, fitness terms, end rules, the behaviour descriptors' terms (what
        # describe does on the numpy path); the kernels read the batch's qpos and sensordata
        # in place (self.sensors_now is the numpy path's copy)
        self.pose_now = np.empty((n, 3, 3))
        centroid = np.empty((n, 2))
        dist_light, gain, dispersal, s_rho = (np.empty(n) for _ in range(4))
        end = np.empty(n, dtype=np.int64)
        spread = kernels.bookkeeping(
            self.qpos, self.sensordata, ids, scene.contact_adr, self.contact_prev, tr.c0, tr.best,
            self.light_xy, self.C, self.n_wall, self.n_robot, t, self.mode_code, cfg.early_end,
            t >= cfg.cycles, centroid, dist_light, gain, dispersal, s_rho, end, self.pose_now,
            self.first_leg, self.cohesive, self.ahead_sum, kernels.CONSTANTS, self.rules,
            kernels.END_CODES, kernels.LEG_CODES,
        )  # fmt: skip
        if spread:  # tanh(0) = 0: only a dispersed group needs numpy's tanh
            np.tanh(s_rho, out=s_rho)
        kernels.add_gains(tr.gain_sum, gain, s_rho, self.form_code, spread > 0, self.rules)
        tr.dispersal = dispersal
        return end, centroid, dist_light

    def describe(self, t, xy, centroid, dist_light) -> None:
        """This cycle's share of the behaviour descriptors on the numpy path (the kernel path's
        `bookkeeping` does the same operations)."""
        np.copyto(self.first_leg, leg_of(centroid), where=self.first_leg == NO_LEG)
        self.cohesive += self.tracker.dispersal == 0.0
        ir, al = self.rows[self.layout.kinds_at(t)][:2]
        if ir and al:
            self.ahead_sum += al_ahead(xy, centroid, self.light_xy, dist_light, ir, al)

    def finish(self, done, end, t, centroid, dist_light) -> None:
        """After cycle t, the trials where `done` (n,) is True have ended with causes `end`:
        their fitness parts (Task.fitness) and descriptors go into the results, and the state
        keeps the other trials only (in order)."""
        idx = self.ids[done]
        tr = self.tracker
        f, k, p = self.task.fitness(
            tr.c0[done], centroid[done], self.light_xy[done], self.C[done], tr.gain_sum[done]
        )
        results = self.out
        results.gain_sum[idx] = tr.gain_sum[done]
        results.K[idx] = k
        results.P[idx] = p
        results.fitness[idx] = f
        results.collisions[idx] = self.C[done]
        results.robot_wall[idx] = self.n_wall[done]
        results.robot_robot[idx] = self.n_robot[done]
        results.end[idx] = end[done]
        results.cycles[idx] = t
        results.final_distance[idx] = dist_light[done]
        results.eta_emitted_mean[idx] = self.eta_sum[done] / t
        results.first_leg[idx] = self.first_leg[done]
        results.cohesive_share[idx] = self.cohesive[done] / t
        if self.rows[self.layout.kinds][0] and self.rows[self.layout.kinds][1]:
            results.al_ahead[idx] = self.ahead_sum[done] / t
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

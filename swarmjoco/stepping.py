"""Trials stepped one control cycle at a time, the robots' commands handed in from outside.

`engine.Engine.start` makes a `Stepping`: the run `Engine.run` makes, on its numpy path, with the
controller's call taken out. It hands out each cycle's network inputs and takes every robot's
wheel speeds and eta, one cycle at a time; the environments of swarmjoco.envs drive it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swarmjoco.sensors import sensor_callback_suspended

if TYPE_CHECKING:
    from swarmjoco.cycle import BatchRun
    from swarmjoco.trials import Results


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
    from outside (the environments of swarmjoco.envs); made by `engine.Engine.start`.

    It is the run `Engine.run` makes, on its numpy path, with the controller's call taken out:
    `inputs` is step (1) of the current cycle (docs/model.md, Time step), what a controller
    would be handed, and `step(wheels, eta)` does steps (4)-(5) with those commands, then
    step (1) of the next cycle. A controller's outputs fed in through `step` give the trials
    `Engine.run` gives with that controller, number for number. Trials that end leave, as in
    `run`; `results()` holds the outcome of those that have ended.
    """

    def __init__(self, run: BatchRun):
        self._run = run
        self.cycle = 1  # the cycle the next `step` runs
        run.draw_noise(1)
        self._sensed = run.sense(1)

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
        return self._run.out.copy()

    def step(self, wheels: np.ndarray, eta: np.ndarray) -> CycleReport:
        """Run the current cycle with wheel speeds (n, N, 2) in m/s and eta (n, N) for the
        active trials, as a controller would return them (docs/model.md, Controllers)."""
        run = self._run
        if self.done:
            raise RuntimeError("every trial has ended: start new ones with Engine.start")
        n, n_robots = len(run.ids), run.n_robots
        wheels = np.asarray(wheels, dtype=float)
        eta = np.array(eta, dtype=float)  # kept as what the loudspeakers sound next cycle
        if wheels.shape != (n, n_robots, 2) or eta.shape != (n, n_robots):
            raise ValueError(
                f"{n} active trials of {n_robots} robots take wheel speeds ({n}, {n_robots}, 2) "
                f"and eta ({n}, {n_robots}), not {wheels.shape} and {eta.shape}"
            )
        t = self.cycle
        with sensor_callback_suspended():
            end, centroid, dist_light = run.act(t, self._sensed, wheels, eta)
        run.describe(t, run.pose_now[:, :, :2], centroid, dist_light)
        tr = run.tracker
        fitness, k, p = run.task.fitness(tr.c0, centroid, run.light_xy, run.C, tr.gain_sum)
        ids = run.ids.copy()
        # step (1) of the next cycle, for every trial of this one (those that end now too)
        run.draw_noise(t + 1)
        sensed = run.sense(t + 1)
        report = CycleReport(
            ids, end.copy(), fitness, tr.gain_sum.copy(), k, p, run.C.copy(),
            run.pose_now.copy(), eta.copy(), sensed.inputs,
        )  # fmt: skip
        done = end >= 0
        if done.any():
            run.finish(done, end, t, centroid, dist_light)
            sensed = sensed.take(~done)
        self._sensed = sensed
        self.cycle = t + 1
        return report

"""The trace of one trial: what the engine's observer saw, cycle by cycle (`TrialTrace`).

One type for every per-trial log: the analyses (sec. 8.2-8.5), the MCAP recorder and the video
renderer take a `TrialTrace` from `trace_trial`, and `swarmjoco.recording.read_mcap` turns a
recording back into one. Row k is cycle t = k + 1:

- `pose` at the start of cycle t (simulated time (t - 1) * 0.1 s), and every reading taken there;
- `eta_heard`: the intensities the loudspeakers emit while those readings are taken, i.e. the
  ones emitted in cycle t - 1 (0 before the first cycle), which the sound readings used;
- `eta_emitted`: the intensities the network outputs in cycle t (heard in cycle t + 1), so
  `eta_heard[k + 1] == eta_emitted[k]`;
- `neurons` after the network update, `wheels` commanded, `collisions` C counted before cycle t.

After the T rows, the trial's end: `end_pose`, the poses after the last cycle's physics step
(simulated time T * 0.1 s), and `end_collisions`, C after it (the count of the trial's result;
the last row's C is the count before the last cycle, so a collision in that cycle shows only
here). No readings are taken there. `snapshot(k)` gives what is seen at row k, or at the end for
k = T: the videos, the viewer and the recordings end on the trial's end, not on its last row.

A trace of a team of N robots (`config.layout`) has N rows per robot axis; the IR readings are
those of the robots carrying IR (`Layout.ir_sensing`) and the light readings those of the robots
carrying light sensors (`Layout.al_sensing`): `ir_of` and `light_of` pick one robot's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarmjoco.engine import Engine, process_engine
from swarmjoco.geometry import CONTROL_DT, LIGHT_POSITIONS
from swarmjoco.task import EVOLUTION, TaskConfig
from swarmjoco.team import Layout
from swarmjoco.trials import Perturbation, Trial

# the observer's keys kept per cycle (engine.Engine.run documents them); "eta" is the emitted one
_OBSERVED = {
    "pose": "pose",
    "eta_heard": "eta_heard",
    "eta_emitted": "eta",
    "ir": "ir",
    "light": "light",
    "sound": "sound",
    "sound_self": "sound_self",
    "sound_nonself": "sound_nonself",
    "inputs": "inputs",
    "neurons": "neurons",
    "wheels": "wheels",
}


@dataclass(frozen=True)
class Snapshot:
    """The group at one moment of a trace: the start of a cycle, or the trial's end.

    `cycle` is the cycle that starts there (T + 1 at the end: none runs), `time` its simulated
    time (s), `pose` (N, 3), `eta` (N,) the intensities the loudspeakers sound there (eta_heard;
    at the end, those emitted in the last cycle), `collisions` C counted by then, `kinds` the
    robots' types, `end` whether this is the state after the last cycle.
    """

    cycle: int
    time: float
    pose: np.ndarray
    eta: np.ndarray
    collisions: int
    kinds: tuple[str, ...]
    end: bool = False


@dataclass
class TrialTrace:
    """Everything the engine's observer saw in one trial, cycle by cycle (arrays over T cycles)."""

    env: str
    seed: int
    start: int | None
    config: TaskConfig
    genes: np.ndarray  # (84,)
    cycle: np.ndarray  # (T,) 1..T
    # N = 3 robots for the paper's team
    pose: np.ndarray  # (T, N, 3) x, y (m), heading (rad, the yaw joint: continuous, not wrapped)
    eta_heard: np.ndarray  # (T, N) eta the sound readings used (emitted in the previous cycle)
    eta_emitted: np.ndarray  # (T, N) eta emitted in this cycle (NaN where unknown)
    ir: np.ndarray  # (T, N_IR, 12) readings of the IR-carrying robots (after noise if on)
    light: np.ndarray  # (T, 2) AL1, AL2 of R_AL; another team: (T, N_AL, 2), light_of
    sound: np.ndarray  # (T, N, 2) S1, S2 (after noise if on)
    sound_self: np.ndarray  # (T, N, 2) noise-free components
    sound_nonself: np.ndarray  # (T, N, 2)
    inputs: np.ndarray  # (T, N, 6)
    neurons: np.ndarray  # (T, N, 14) after the update
    wheels: np.ndarray  # (T, N, 2) commanded m/s
    collisions: np.ndarray  # (T,) C counted before cycle t (at these poses)
    result: dict = field(default_factory=dict)  # trials.Results.record(i) plus "success"
    # after the last cycle (None where unknown: a recording made before they were kept)
    end_pose: np.ndarray | None = None  # (N, 3)
    end_collisions: int | None = None

    @property
    def n_cycles(self) -> int:
        return int(self.cycle.shape[0])

    @property
    def time(self) -> np.ndarray:
        """(T,) simulated time (s) of each row's poses: (t - 1) * 0.1."""
        return (self.cycle - 1) * CONTROL_DT

    @property
    def layout(self) -> Layout:
        """The team and hardware of the trial."""
        return self.config.layout

    @property
    def n_robots(self) -> int:
        return int(self.pose.shape[1])

    @property
    def kinds(self) -> tuple[str, ...]:
        """The robots' types at the start of the trial."""
        return self.layout.kinds

    def ir_of(self, robot: int) -> np.ndarray | None:
        """(T, 12) IR readings of `robot`, None if it carries no IR rangefinders."""
        layout = self.layout
        return self.ir[:, layout.ir_sensing.index(robot)] if robot in layout.ir_sensing else None

    def light_of(self, robot: int) -> np.ndarray | None:
        """(T, 2) AL1, AL2 of `robot`, None if it carries no light sensors."""
        layout = self.layout
        if robot not in layout.al_sensing:
            return None
        return self.light if self.light.ndim == 2 else self.light[:, layout.al_sensing.index(robot)]

    @property
    def has_end(self) -> bool:
        """Whether the state after the last cycle is known (`end_pose`, `end_collisions`)."""
        return self.end_pose is not None and self.end_collisions is not None

    @property
    def n_snapshots(self) -> int:
        """Rows and, if known, the end: what a video or the viewer shows, one after another."""
        return self.n_cycles + int(self.has_end)

    def snapshot(self, k: int) -> Snapshot:
        """What is seen at row k (0 <= k < T), or after the last cycle (k = T, `has_end`)."""
        if 0 <= k < self.n_cycles:
            return Snapshot(
                cycle=int(self.cycle[k]),
                time=float(self.time[k]),
                pose=self.pose[k],
                eta=self.eta_heard[k],
                collisions=int(self.collisions[k]),
                kinds=self.layout.kinds_at(int(self.cycle[k])),
            )
        if k != self.n_cycles or not self.has_end:
            raise IndexError(f"snapshot {k} of a trace with {self.n_snapshots}")
        last = int(self.cycle[-1])
        return Snapshot(
            cycle=last + 1,
            time=last * CONTROL_DT,
            pose=np.asarray(self.end_pose),
            eta=self.eta_emitted[-1],  # what the loudspeakers sound from the last cycle on
            collisions=int(self.end_collisions),
            kinds=self.layout.kinds_at(last),
            end=True,
        )

    @property
    def light_xy(self) -> np.ndarray:
        """(2,) the light's position (m) in this trial's environment."""
        return np.array(LIGHT_POSITIONS[self.env], dtype=float)


class TraceRecorder:
    """Engine observer that keeps the per-cycle state of one trial of a run (by trial index)."""

    def __init__(self, trial_index: int = 0):
        self.trial_index = trial_index
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in _OBSERVED}
        self.cycles: list[int] = []
        self.collisions: list[int] = []
        self._counted = 0  # C after the previous cycle = C before this one
        self._after: np.ndarray | None = None  # the poses after the latest cycle

    def __call__(self, cycle: int, info: dict) -> None:
        hit = np.flatnonzero(info["trials"] == self.trial_index)
        if not hit.size:
            return
        row = int(hit[0])
        self.cycles.append(cycle)
        for key, source in _OBSERVED.items():
            self.rows[key].append(np.array(info[source][row], dtype=float))
        self.collisions.append(self._counted)
        self._counted = int(info["collisions"][row])
        self._after = np.array(info["pose_after"][row], dtype=float)

    def arrays(self) -> dict:
        """The trace's per-cycle arrays and its end (`end_pose`, `end_collisions`)."""
        out: dict = {k: np.stack(v) for k, v in self.rows.items()}
        out["cycle"] = np.array(self.cycles, dtype=int)
        out["collisions"] = np.array(self.collisions, dtype=int)
        out["end_pose"] = self._after
        out["end_collisions"] = self._counted if self._after is not None else None
        return out


def trace_trial(
    genes: np.ndarray,
    trial: Trial,
    config: TaskConfig = EVOLUTION,
    perturbation: Perturbation | None = None,
    engine: Engine | None = None,
) -> TrialTrace:
    """Run one trial alone on the engine and keep everything its observer reports, every cycle.

    Args:
      genes: (84,) genotype.
      trial: env, seed and start of the trial (its genotype index is ignored: 0).
      config: task rules (evolution's, 4,000 cycles, noise on, by default).
      perturbation: optional hooks on what the robots sense (trials.Perturbation: the sound
        disruptions of sec. 8.4-8.5).
      engine: the engine to run it on (default: this process's).
    """
    genes = np.asarray(genes, dtype=float).reshape(-1)
    trial = Trial(0, trial.env, int(trial.seed), trial.start)
    recorder = TraceRecorder(0)
    engine = engine or process_engine()
    results = engine.run(genes[None], [trial], config, perturbation, observer=recorder)
    record = results.record(0)
    record["success"] = bool(results.success[0])  # task.success, the one rule
    return TrialTrace(
        env=trial.env,
        seed=trial.seed,
        start=trial.start,
        config=config,
        genes=genes.copy(),
        result=record,
        **recorder.arrays(),
    )

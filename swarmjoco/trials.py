"""A batch's trials and what comes back: the values the engine (swarmjoco.engine), its run
(swarmjoco.cycle) and its stepping (swarmjoco.stepping) share.

A `Trial` names one trial (genotype, environment, start, seed); `trial_streams` are its random
generators; `Results` are the per-trial outcome arrays of a run; a `Perturbation` (with its
`PerturbationRun`) is an analysis' change of what the robots sense; an `Observer` sees every
cycle's readings. They live below the engine so that the run and the stepping can name them
without importing the engine that makes both.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swarmjoco import task
from swarmjoco.scene import check_env
from swarmjoco.team import PAPER, Layout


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
        self, rngs: Sequence[np.random.Generator], layout: Layout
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
        return task.success(self.end, self.collisions)

    @staticmethod
    def empty(n_robots: int = 3) -> Results:
        """The results of no trials."""
        return Results.unfinished(0, n_robots)

    @staticmethod
    def unfinished(n: int, n_robots: int = 3) -> Results:
        """The results of n trials none of which has ended yet: zeros, end -1, no leg entered,
        al_ahead NaN (it stays NaN for a team without both R_IR and R_AL)."""
        z = np.zeros(n)
        return Results(
            z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
            np.full(n, -1, dtype=int), np.zeros(n, dtype=int), z.copy(), np.zeros((n, n_robots)),
            np.full(n, task.NO_LEG), z.copy(), np.full(n, np.nan),
        )  # fmt: skip

    def copy(self) -> Results:
        """An independent copy."""
        return Results(**{k: getattr(self, k).copy() for k in Results.__dataclass_fields__})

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
            "end": task.END_NAMES[int(self.end[i])],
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


def start_pose(trial: Trial, rng: np.random.Generator, layout: Layout = PAPER) -> np.ndarray:
    """A trial's (N, 3) start pose (task.start_pose)."""
    return task.start_pose(trial.start, rng, layout)


Observer = Callable[[int, dict], None]

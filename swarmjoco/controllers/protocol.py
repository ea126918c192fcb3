"""What the engine calls a controller (docs/model.md, Controllers), and `External`: none at all.

Every cycle the engine hands a controller the six sensory inputs of every robot of every active
trial, (n, N, 6) as `sensors.network_inputs` / `team_inputs` build them (R_IR: N1..N4 = the four
IR groups; R_AL: N1 = N2 = AL1, N3 = N4 = AL2; every robot: N5 = S2, N6 = S1), the robots'
current types, and the state the controller keeps per robot, (n, N, k) with a leading batch
axis over trials; it returns the new state, the wheel speeds (n, N, 2) in m/s within
[-0.065, 0.065] and the emitted intensities eta (n, N) in [0, 1].

A controller's parameters come in as the engine's "genotypes" (G, n_params) and are decoded once
per run into an object with `take(index)` (one row per trial).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class Controller(Protocol):
    """What the engine calls (docs/model.md, Controllers)."""

    name: str
    n_params: int

    def decode(self, params: np.ndarray) -> Any:
        """(G, n_params) parameters -> an object with `take(index)` along the first axis."""
        ...

    def initial_state(self, n_trials: int, n_robots: int) -> np.ndarray:
        """The per-robot state at a trial's start, (n_trials, n_robots, k)."""
        ...

    def step(
        self, state: np.ndarray, inputs: np.ndarray, params: Any, kinds: tuple[str, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control cycle: (state, inputs (n, N, 6), decoded params of the n trials, the
        robots' types) -> (new state, wheel speeds (n, N, 2) m/s, eta (n, N))."""
        ...


# ----------------------------------------------------------------------------------------------
# No controller: the commands come from outside
@dataclass
class NoParams:
    """The parameters of `External`: none, one empty row per genotype (or trial)."""

    values: np.ndarray  # (G, 0)

    def take(self, index: np.ndarray) -> NoParams:
        return NoParams(self.values[index])


class External:
    """The wheel speeds and eta of every cycle come from outside the engine (stepping.Stepping,
    which the environments of swarmjoco.envs drive): no parameters, no state; the engine never
    calls `step`. Not a `TaskConfig.controller`: `Engine.start` uses it."""

    name = "external"
    n_params = 0

    def decode(self, params: np.ndarray) -> NoParams:
        return NoParams(np.zeros((len(np.atleast_2d(params)), 0)))

    def initial_state(self, n_trials: int, n_robots: int) -> np.ndarray:
        return np.zeros((n_trials, n_robots, 0))

    def step(self, state, inputs, params, kinds):
        raise RuntimeError("the external controller's commands come through stepping.Stepping.step")

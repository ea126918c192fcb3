"""The task as n environments stepped together on the engine's batch (docs/envs.md), VMAS-style.

`BatchTaskEnv` runs n episodes as one `stepping.Stepping` of n trials: one MuJoCo batch call and
one pass of the numpy sensor and fitness functions per cycle for all of them. Every array has a
leading axis over the n episodes: actions (n, N, 3), rewards, terminations and truncations
(n, N), each robot's observation (n, d) (the robots' observation sizes differ by type, so they
come as a dict by agent, each the ParallelTaskEnv space with the batch axis in front).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces

from swarmjoco.envs import spaces as sp
from swarmjoco.envs.episodes import Episodes, EpisodeSeeds, batch_trials, parse_options, task_config
from swarmjoco.envs.frames import Frames
from swarmjoco.envs.multiagent import check_render_mode
from swarmjoco.errors import Param, ParameterError
from swarmjoco.geometry import ENVS
from swarmjoco.task import TaskConfig


class BatchTaskEnv:
    """n episodes of the task at once, all started by `reset` and stepped by `step`.

    Args:
      n: episodes.
      render_mode, render_size, config, **task: those of `ParallelTaskEnv`.

    `reset(seed=S)` starts the trials of `swarmjoco evaluate --seed S --trials n` (the first
    half in Env. L, the rest in Env. R, random starts); options "env" ("L", "R" or "both") and
    "start" ("P1".."P{4N}" or "random") as there. An episode that ends keeps its last
    observation, earns reward 0 and ignores its actions until every episode has ended and
    `reset` starts n new ones.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        n: int,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
        config: TaskConfig | None = None,
        **task,
    ):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ParameterError(Param("n"), f" must be an integer >= 1, not {n!r}")
        self.n = n
        self.config = task_config(config, **task)
        self.layout = self.config.layout
        self.render_mode = check_render_mode(render_mode)
        self.possible_agents = list(self.layout.names)
        kinds = sp.observation_kinds(self.layout)
        self.observation_spaces = {
            a: sp.observation_space(k) for a, k in zip(self.possible_agents, kinds, strict=True)
        }
        self.action_spaces = {a: sp.action_space() for a in self.possible_agents}
        self.state_space = sp.state_space(self.layout.n)  # one episode's
        self._episodes = Episodes(self.config)
        self._seeds = EpisodeSeeds()
        self._frames = Frames(self.layout, render_size) if render_mode else None

    def observation_space(self, agent: str) -> spaces.Box:
        """One episode's observation space of `agent` (the arrays carry n of them)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def trials(self) -> list:
        """The engine trials (`trials.Trial`) of the current episodes."""
        return list(self._episodes.trials)

    @property
    def running(self) -> np.ndarray:
        """(n,) whether each episode goes on."""
        return self._episodes.running.copy()

    def reset(
        self, seed: int | None = None, options: Mapping | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        env, start = parse_options(options, self.layout, envs=(*ENVS, "both"))
        trials = batch_trials(self._seeds, self.n, seed, None if env == "both" else env, start)
        self._episodes.start(trials)
        return self._observations(), self._info()

    def step(
        self, actions: np.ndarray | Mapping[str, np.ndarray]
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """One cycle of every running episode: actions (n, N, 3), or a dict agent -> (n, 3).

        Returns the observations (dict agent -> (n, d)), rewards (n, N), terminations and
        truncations (n, N) and an info dict of (n,) arrays (`cycle`, `end` codes of
        task.END_NAMES, -1 while running, `fitness`, `gain_sum`, `K`, `P`, `collisions`).
        """
        if isinstance(actions, Mapping):
            actions = np.stack(
                [np.asarray(actions[a], dtype=float) for a in self.possible_agents], axis=1
            )
        eps = self._episodes
        rewards = eps.step(actions)
        n_robots = self.layout.n
        return (
            self._observations(),
            _per_agent(rewards, n_robots),
            _per_agent(eps.terminated(), n_robots),
            _per_agent(eps.truncated(), n_robots),
            self._info(),
        )

    def _observations(self) -> dict[str, np.ndarray]:
        observed = self._episodes.observations()
        return dict(zip(self.possible_agents, observed, strict=True))

    def _info(self) -> dict[str, np.ndarray]:
        eps = self._episodes
        return {
            "cycle": eps.cycle.copy(),
            "end": eps.end.copy(),
            "fitness": eps.fitness.copy(),
            "gain_sum": eps.gain_sum.copy(),
            "K": eps.K.copy(),
            "P": eps.P.copy(),
            "collisions": eps.collisions.copy(),
        }

    def state(self) -> np.ndarray:
        """(n, 4N) every episode's global state (ParallelTaskEnv.state)."""
        if not self._episodes.trials:
            raise RuntimeError("call reset() before state()")
        return sp.state(self._episodes.pose, self._episodes.eta_heard)

    def render(self, index: int = 0) -> np.ndarray | None:
        """Episode `index`'s current frame with render_mode "rgb_array" (ParallelTaskEnv's)."""
        if self._frames is None:
            return None
        eps = self._episodes
        if not eps.trials:
            raise RuntimeError("call reset() before render()")
        return self._frames.frame(
            eps.trials[index].env,
            eps.pose[index],
            eps.eta_heard[index],
            int(eps.cycle[index]) + 1,
            int(eps.collisions[index]),
        )

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()


def _per_agent(x: np.ndarray, n_robots: int) -> np.ndarray:
    """(n,) values of the team -> (n, N), one per robot (they share them)."""
    return np.repeat(x[:, None], n_robots, axis=1)


def batch_env(n: int, **kwargs) -> BatchTaskEnv:
    """n episodes of the task stepped together (`BatchTaskEnv`'s arguments)."""
    return BatchTaskEnv(n, **kwargs)

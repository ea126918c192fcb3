"""The task as a Gymnasium environment for one central controller of the whole team (docs/envs.md).

`CentralTaskEnv` is a `gymnasium.Env` over `ParallelTaskEnv`: its observation is the dict of
every robot's observation, its action the dict of every robot's action (or, with
`flat_actions=True`, one Box of the N actions in robot order), its reward the team's.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from swarmjoco.envs.frames import RENDER_FPS
from swarmjoco.envs.multiagent import RENDER_MODES, ParallelTaskEnv
from swarmjoco.envs.spaces import ACTION_HIGH, ACTION_LOW
from swarmjoco.task import TaskConfig


class CentralTaskEnv(gymnasium.Env):
    """The team under one controller: ParallelTaskEnv's episodes, seeds, options and infos.

    Args:
      render_mode, render_size, config, **task: those of `ParallelTaskEnv`.
      flat_actions: take the action as one array of 3N numbers (robot0's v_left, v_right, eta,
        then robot1's, ...) instead of a dict by robot.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
        config: TaskConfig | None = None,
        flat_actions: bool = False,
        **task,
    ):
        self.team = ParallelTaskEnv(render_mode, render_size, config, **task)
        self.render_mode = self.team.render_mode
        self.config, self.layout = self.team.config, self.team.layout
        self.agents = list(self.team.possible_agents)
        self.flat_actions = bool(flat_actions)
        self.observation_space = spaces.Dict(
            {a: self.team.observation_space(a) for a in self.agents}
        )
        if self.flat_actions:
            n = len(self.agents)
            self.action_space = spaces.Box(
                np.tile(ACTION_LOW, n), np.tile(ACTION_HIGH, n), dtype=np.float64
            )
        else:
            self.action_space = spaces.Dict({a: self.team.action_space(a) for a in self.agents})

    def reset(
        self, *, seed: int | None = None, options: Mapping | None = None
    ) -> tuple[dict[str, np.ndarray], dict]:
        """ParallelTaskEnv.reset: `seed` is the engine trial seed of the episode."""
        super().reset(seed=seed)  # Gymnasium's np_random; the episodes draw from their own stream
        obs, infos = self.team.reset(seed=seed, options=options)
        return obs, infos[self.agents[0]]

    def step(self, action) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        if self.flat_actions:
            flat = np.asarray(action, dtype=float).reshape(len(self.agents), 3)
            action = dict(zip(self.agents, flat, strict=True))
        obs, rewards, terminated, truncated, infos = self.team.step(action)
        first = self.agents[0]
        return obs, rewards[first], terminated[first], truncated[first], infos[first]

    def render(self) -> np.ndarray | None:
        return self.team.render()

    def close(self) -> None:
        self.team.close()

"""The task as a PettingZoo environment: one agent per robot, all acting in parallel (docs/envs.md).

`ParallelTaskEnv` is a `pettingzoo.ParallelEnv` whose agents robot0..robot{N-1} are the team's
robots (`team`, default the paper's IR,IR,AL); its episodes are engine trials (the paper's world,
noise, starts and end rules: docs/model.md, Task) stepped one control cycle at a time
(`stepping.Stepping`). `env()` is its AEC form (`pettingzoo.utils.parallel_to_aec`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import parallel_to_aec

from swarmjoco.envs import spaces as sp
from swarmjoco.envs.episodes import Episodes, EpisodeSeeds, parse_options, single_trial, task_config
from swarmjoco.envs.frames import RENDER_FPS, Frames
from swarmjoco.errors import Param, ParameterError
from swarmjoco.task import TaskConfig

NAME = "swarmjoco_tuci2008_v0"
RENDER_MODES = ("rgb_array",)


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ParameterError(
            Param("render_mode"), f" must be None or 'rgb_array', not {render_mode!r}"
        )
    return render_mode


class ParallelTaskEnv(ParallelEnv):
    """The task (paper sec. 3-5; docs/model.md, Environment) with one agent per robot.

    Args:
      render_mode: None, or "rgb_array": `render()` returns the current frame (swarmjoco's
        offscreen renderer, docs/model.md; needs OpenGL: EGL or OSMesa).
      render_size: (width, height) of a frame in pixels, even numbers.
      config: a `task.TaskConfig` to start from (default: the preset rules of `mode`).
      **task: any `task.TaskConfig` field: the team (`team="IR,IR,IR,AL"`), the hardware
        (`mic_angles`, `light_angles`, `ir_range`, `start_radius`), a role change, the rules
        (`mode="postevaluation"` for sec. 8.1's, `cycles`, `max_collisions`, `early_end`, ...)
        and the noise (`noise`, `noise_mode`). `controller` stays the default: the agents act.

    `reset(seed=S)` starts the engine trial of seed S (`trials.Trial.seed`, as every trial of
    `swarmjoco evaluate`'s JSON records it); without a seed the next trial seed is drawn from a
    stream seeded by the last seed given (episodes.EpisodeSeeds). Options: "env" ("L" or "R";
    default drawn at random from the same stream) and "start" ("P1".."P{4N}", or "random", the
    default: a random start as evolution draws it, sec. 3).

    Every agent's reward in a cycle is the team's fitness gain (episodes: F_t - F_{t-1}, cm);
    the rewards of an episode sum to the trial's fitness. An episode ends for all agents at
    once: terminated by the end rules (evolution: `light`, `lost`, `collisions`, C > c_max;
    postevaluation: `success`, `robot_robot`, `robot_wall`), truncated at the cycle limit
    (`time`, `timeout`); every info names the end cause ("end") and the fitness parts so far.
    """

    metadata = {
        "name": NAME,
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
        config: TaskConfig | None = None,
        **task,
    ):
        self.config = task_config(config, **task)
        self.layout = self.config.layout
        self.render_mode = check_render_mode(render_mode)
        self.possible_agents = list(self.layout.names)
        self.agents: list[str] = []
        kinds = sp.observation_kinds(self.layout)
        self.observation_spaces = {
            a: sp.observation_space(k) for a, k in zip(self.possible_agents, kinds, strict=True)
        }
        self.action_spaces = {a: sp.action_space() for a in self.possible_agents}
        self.state_space = sp.state_space(self.layout.n)
        self._episodes = Episodes(self.config)
        self._seeds = EpisodeSeeds()
        self._frames = Frames(self.layout, render_size) if render_mode else None

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object on every call)."""
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space: (v_left, v_right) in m/s within +-0.065, and eta in [0, 1]."""
        return self.action_spaces[self._known(agent)]

    def _known(self, agent: str) -> str:
        if agent not in self.observation_spaces:
            raise KeyError(f"no agent {agent!r}: the agents are {', '.join(self.possible_agents)}")
        return agent

    @property
    def trial(self):
        """The engine trial (`trials.Trial`) of the current episode, None before a reset."""
        return self._episodes.trials[0] if self._episodes.trials else None

    def reset(
        self, seed: int | None = None, options: Mapping | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        env, start = parse_options(options, self.layout)
        trial = single_trial(self._seeds, seed, env, start)
        self._episodes.start([trial])
        self.agents = list(self.possible_agents)
        return self._observations(), self._infos()

    def step(self, actions: Mapping[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset() to start another")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}: every live agent acts")
        acts = np.stack([np.asarray(actions[a], dtype=float).reshape(-1) for a in self.agents])
        eps = self._episodes
        reward = float(eps.step(acts[None])[0])
        obs, infos = self._observations(), self._infos()
        rewards = dict.fromkeys(self.agents, reward)
        terminated = dict.fromkeys(self.agents, bool(eps.terminated()[0]))
        truncated = dict.fromkeys(self.agents, bool(eps.truncated()[0]))
        if not eps.running[0]:
            self.agents = []
        return obs, rewards, terminated, truncated, infos

    def _observations(self) -> dict[str, np.ndarray]:
        observed = self._episodes.observations()
        return {
            a: observation[0] for a, observation in zip(self.possible_agents, observed, strict=True)
        }

    def _infos(self) -> dict[str, dict]:
        return {a: self._episodes.info(0) for a in self.possible_agents}

    def state(self) -> np.ndarray:
        """The global state (4N,): every robot's x, y (m), heading (rad) and the eta it sounds,
        at the start of the next cycle (for centralised critics; `state_space`)."""
        eps = self._episodes
        if not eps.trials:
            raise RuntimeError("call reset() before state()")
        return sp.state(eps.pose[0], eps.eta_heard[0])

    def render(self) -> np.ndarray | None:
        """The current frame, (height, width, 3) uint8, with render_mode "rgb_array"; the state
        at the start of the next cycle (after an episode's end: where it ended)."""
        if self._frames is None:
            return None
        eps = self._episodes
        if not eps.trials:
            raise RuntimeError("call reset() before render()")
        cycle = int(eps.cycle[0]) + 1
        return self._frames.frame(
            eps.trials[0].env, eps.pose[0], eps.eta_heard[0], cycle, int(eps.collisions[0])
        )

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()


def parallel_env(**kwargs) -> ParallelTaskEnv:
    """The task as a PettingZoo ParallelEnv (`ParallelTaskEnv`'s arguments)."""
    return ParallelTaskEnv(**kwargs)


def env(**kwargs) -> AECEnv:
    """The task as a PettingZoo AEC environment: `parallel_env(**kwargs)` through PettingZoo's
    `parallel_to_aec` (the robots act in turn; each cycle runs once all have acted)."""
    return parallel_to_aec(parallel_env(**kwargs))

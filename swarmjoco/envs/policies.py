"""The project's controllers as policies of the environments' agents, and one episode's rollout.

`ControllerPolicy` runs a controller of swarmjoco.controllers (the paper's CTRNN of a genotype,
or the heuristic baseline) on the agents' observations, one clone per robot, exactly as the
engine runs it on the same readings (docs/model.md, Controllers): driving an environment with
it gives the trials `swarmjoco evaluate` gives. `rollout` plays one episode of a
`ParallelTaskEnv` with any policy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from swarmjoco import controllers
from swarmjoco.controllers import heuristic
from swarmjoco.envs.multiagent import ParallelTaskEnv
from swarmjoco.envs.spaces import actions_of, network_inputs, observation_kinds
from swarmjoco.team import PAPER, Layout

Policy = Callable[[Mapping[str, np.ndarray]], Mapping[str, np.ndarray]]


class ControllerPolicy:
    """A controller as the team's policy: observations by agent in, actions by agent out.

    Args:
      name: "ctrnn" (the paper's network) or "heuristic" (docs/model.md, Controllers).
      params: its parameters: the 84 genes of a genotype for the CTRNN; the heuristic's nine
        (default controllers.heuristic.default_params()).
      layout: the team the observations come from (an environment's `layout`).

    Observations may be one episode's, each (d,), or a batch's, each (n, d) (BatchTaskEnv);
    the actions have the same leading shape. The controller's state (the CTRNN's cell
    potentials) is kept between calls and cleared by `reset`, at every episode's start.
    """

    def __init__(self, name: str, params=None, layout: Layout = PAPER):
        self.controller = controllers.get(name)
        if params is None:
            if name != "heuristic":
                raise ValueError(f"the {name} controller needs its parameters (84 genes)")
            params = heuristic.default_params()
        self.params = self.controller.decode(np.asarray(params, dtype=float)[None])
        self.layout = layout
        self.kinds = observation_kinds(layout)
        self.names = layout.names
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next call is a trial's first cycle."""
        self.state: np.ndarray | None = None
        self.cycle = 1

    def act(self, inputs: np.ndarray) -> np.ndarray:
        """Actions (n, N, 3) of the network inputs (n, N, 6) of the current cycle."""
        n = inputs.shape[0]
        if self.state is None:
            self.state = self.controller.initial_state(n, self.layout.n)
        params = self.params.take(np.zeros(n, dtype=int))
        kinds = self.layout.kinds_at(self.cycle)
        self.state, wheels, eta = self.controller.step(self.state, inputs, params, kinds)
        self.cycle += 1
        return actions_of(wheels, eta)

    def __call__(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        observed = [np.asarray(observations[a], dtype=float) for a in self.names]
        single = observed[0].ndim == 1
        inputs = network_inputs(
            [observation.reshape(-1, observation.shape[-1]) for observation in observed], self.kinds
        )
        actions = self.act(inputs)
        return {a: actions[0, i] if single else actions[:, i] for i, a in enumerate(self.names)}


def rollout(
    env: ParallelTaskEnv, policy: Policy, seed: int | None = None, options: Mapping | None = None
) -> dict:
    """Play one episode of `env` with `policy` (observations -> actions, both by agent; a
    policy with a `reset` method is reset first).

    Returns the last info (the end cause, cycles run, fitness parts) with "return", the sum of
    the rewards (math.fsum: the trial's fitness), and "steps".
    """
    obs, infos = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    rewards = []
    first = env.possible_agents[0]
    while env.agents:
        obs, reward, _, _, infos = env.step(policy(obs))
        rewards.append(reward[first])
    return {**infos[first], "return": math.fsum(rewards), "steps": len(rewards)}

"""The task as standard environments (docs/envs.md): PettingZoo, Gymnasium and a batched form.

- `parallel_env(**kwargs)`: a `pettingzoo.ParallelEnv`, one agent per robot (robot0..robotN-1);
  `env(**kwargs)` its AEC form; `raw_env` the class (`ParallelTaskEnv`);
- `gym_env(**kwargs)`: a `gymnasium.Env` for one central controller (`CentralTaskEnv`);
- `batch_env(n, **kwargs)`: n episodes stepped together, arrays with a leading batch axis
  (`BatchTaskEnv`);
- `ControllerPolicy`: the CTRNN of a genotype or the heuristic as the agents' policy;
  `rollout(env, policy)`: one episode.

Every environment steps the project's engine (`stepping.Stepping`): the paper's world, noise,
starts and end rules; the keyword arguments are the fields of `task.TaskConfig` (docs/model.md,
Task configuration) and the observations and actions are those of docs/model.md, Environment.
"""

from swarmjoco.envs.batch import BatchTaskEnv, batch_env
from swarmjoco.envs.central import CentralTaskEnv
from swarmjoco.envs.multiagent import ParallelTaskEnv, env, parallel_env
from swarmjoco.envs.policies import ControllerPolicy, rollout

raw_env = ParallelTaskEnv


def gym_env(**kwargs) -> CentralTaskEnv:
    """The task for one central controller as a Gymnasium env (`CentralTaskEnv`'s arguments)."""
    return CentralTaskEnv(**kwargs)


__all__ = [
    "BatchTaskEnv",
    "CentralTaskEnv",
    "ControllerPolicy",
    "ParallelTaskEnv",
    "batch_env",
    "env",
    "gym_env",
    "parallel_env",
    "raw_env",
    "rollout",
]

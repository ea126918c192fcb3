"""The heuristic baseline (docs/model.md, Controllers) driving the task's PettingZoo environment.

Each robot is an agent of `swarmjoco.envs.parallel_env` and the heuristic's rules are their
policy (`swarmjoco.envs.ControllerPolicy`); the trials are those of `swarmjoco evaluate
--controller heuristic --seed SEED --trials N`, and each line printed is one episode: its
environment, seed, end cause, cycles and return (the sum of the rewards: the trial's fitness).

    python scripts/pettingzoo_heuristic.py                  # 2 trials of 300 cycles
    python scripts/pettingzoo_heuristic.py --trials 12 --cycles 4000 --team IR,IR,IR,AL
"""

import argparse

from swarmjoco import envs
from swarmjoco.evaluation import evaluation_trials


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=2, help="episodes (default: 2)")
    p.add_argument("--cycles", type=int, default=300, help="cycles per episode (default: 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of the trials (default: 0)")
    p.add_argument("--team", default="IR,IR,AL", help="the robots' types (default: IR,IR,AL)")
    args = p.parse_args()
    env = envs.parallel_env(cycles=args.cycles, team=args.team)
    policy = envs.ControllerPolicy("heuristic", layout=env.layout)
    for trial in evaluation_trials(args.trials, args.seed):
        out = envs.rollout(env, policy, seed=trial.seed, options={"env": trial.env})
        print(
            f"Env. {out['env']} seed {out['seed']}: {out['end']} after {out['cycle']} cycles, "
            f"return {out['return']:.2f} cm (fitness {out['fitness']:.2f}, "
            f"collisions {out['collisions']})"
        )
    env.close()


if __name__ == "__main__":
    main()

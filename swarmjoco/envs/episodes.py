"""Episodes of the task on the engine: trials stepped one cycle at a time with the agents' actions,
rewarded by the fitness they gain (docs/model.md, Environment).

An episode is one engine trial (`trials.Trial`: environment, start, seed) stepped through
`stepping.Stepping`, so it runs the engine's own physics, sensors, noise and end rules. The reward
of cycle t is F_t - F_{t-1}, with F_t = K_t * P_t * gain_sum_t the fitness the trial would score
if it ended after cycle t (docs/model.md, Task: K of the centroid now, P of the collisions so
far; F_0 = 0), shared by the team: the sum over an episode is the trial's fitness as the Task
computes it, and while K and P hold it is the paper's per-cycle gain times K * P.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from swarmjoco.engine import Engine, process_engine
from swarmjoco.envs import spaces
from swarmjoco.errors import Param, ParameterError
from swarmjoco.evaluation import evaluation_trials
from swarmjoco.geometry import ENVS
from swarmjoco.stepping import Stepping
from swarmjoco.task import END_NAMES, TIME, TIMEOUT, TaskConfig, parse_start, preset, task_fields
from swarmjoco.team import Layout
from swarmjoco.trials import Trial

# An episode that ends at the cycle limit is truncated; every other end is a termination
TRUNCATIONS = (TIME, TIMEOUT)
RESET_OPTIONS = ("env", "start")
# The environments' own stream (which environment, the next episodes' seeds), from an entropy no
# trial's streams share (those are SeedSequence(trial seed) and its children)
EPISODE_ENTROPY = int.from_bytes(hashlib.sha256(b"swarmjoco envs episodes").digest()[:16], "little")


def task_config(config: TaskConfig | None = None, **fields) -> TaskConfig:
    """The task of an environment: `config`, or the preset rules of `mode` (evolution's, or with
    mode="postevaluation" the postevaluation's: task.preset), with the TaskConfig `fields` given.

    `controller` must stay the default: the agents' actions drive the robots (a controller runs
    as their policy: swarmjoco.envs.ControllerPolicy).
    """
    known = {f.name for f in task_fields()}
    for name in fields:
        if name not in known:
            raise ParameterError(
                Param(name), f" is not a task field: the fields are {', '.join(sorted(known))}"
            )
    if config is None:
        config = preset(fields.pop("mode", "evolution"), **fields)
    elif fields:
        config = replace(config, **fields)
    if config.controller != "ctrnn":
        raise ParameterError(
            Param("controller"),
            f" {config.controller!r}: in an environment the agents' actions drive the robots; "
            "run a controller as their policy with swarmjoco.envs.ControllerPolicy (docs/envs.md)",
        )
    return config


def parse_options(
    options: Mapping | None, layout: Layout, envs: Sequence[str] = ENVS
) -> tuple[str | None, int | None]:
    """The environment ("L", "R"; None: drawn) and start index (None: random) of reset options
    {"env": ..., "start": "P1".."P{4N}" or "random"}; other keys are warned about and unused."""
    options = dict(options or {})
    unused = sorted(str(k) for k in options if k not in RESET_OPTIONS)
    if unused:
        warnings.warn(
            f"reset options {', '.join(unused)} are not used: the options are env "
            f"({', '.join(envs)}) and start (P1..P{layout.n_starts} or random)",
            stacklevel=3,
        )
    env = options.get("env")
    if env is not None and env not in envs:
        raise ParameterError(Param("env"), f" must be one of {', '.join(envs)}, not {env!r}")
    start = options.get("start")
    if start is None:
        return env, None
    if not isinstance(start, str):
        raise ParameterError(
            Param("start"), f" must be 'P1'..'P{layout.n_starts}' or 'random', not {start!r}"
        )
    try:
        return env, parse_start(start, layout.n_starts)
    except ValueError as exc:
        raise ParameterError(Param("start"), f": {exc}") from None


class EpisodeSeeds:
    """Where the episodes' trials come from.

    `next(seed)` with a seed S returns S and seeds the environments' own stream from it
    (SeedSequence(EPISODE_ENTROPY, spawn_key=(S,))); without one it draws the next seed from
    that stream (from fresh entropy if no seed was ever given). `env()` draws Env. L or R.
    """

    def __init__(self) -> None:
        self.rng: np.random.Generator | None = None

    def next(self, seed: int | None) -> int:
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise ParameterError(Param("seed"), f" must be an integer >= 0, not {seed!r}")
            ss = np.random.SeedSequence(EPISODE_ENTROPY, spawn_key=(int(seed),))
            self.rng = np.random.default_rng(ss)
            return int(seed)
        if self.rng is None:
            self.rng = np.random.default_rng()
        return int(self.rng.integers(2**63))

    def env(self) -> str:
        assert self.rng is not None, "next() first"
        return ENVS[int(self.rng.integers(len(ENVS)))]


def single_trial(
    seeds: EpisodeSeeds, seed: int | None, env: str | None, start: int | None
) -> Trial:
    """One episode's trial: engine seed `seed` (or the next drawn), `env` (or drawn), `start`.
    The environment is drawn either way, so that the next episodes do not depend on `env`."""
    trial_seed = seeds.next(seed)
    drawn = seeds.env()
    return Trial(0, env or drawn, trial_seed, start)


def batch_trials(
    seeds: EpisodeSeeds, n: int, seed: int | None, env: str | None, start: int | None
) -> list[Trial]:
    """n episodes' trials: those of `swarmjoco evaluate --seed S --trials n` (the first half
    in Env. L unless `env` says one; evaluation.evaluation_trials), S = `seed` or the next
    drawn."""
    return evaluation_trials(n, seeds.next(seed), env or "both", start)


class Episodes:
    """n episodes at once: engine trials started together and stepped one cycle at a time.

    Arrays over the n episodes, in the order of the trials, hold each one's latest state; an
    episode that has ended keeps its last values, takes no more actions and earns no reward.
    """

    def __init__(self, config: TaskConfig, engine: Engine | None = None):
        self.config = config
        self.layout = config.layout
        self.kinds = spaces.observation_kinds(self.layout)
        self.engine = engine or process_engine()
        self.trials: list[Trial] = []
        self.stepping: Stepping | None = None

    def start(self, trials: Sequence[Trial]) -> None:
        """Start the episodes of `trials`."""
        st = self.stepping = self.engine.start(trials, self.config)
        self.trials = list(trials)
        n, n_robots = len(trials), self.layout.n
        self.inputs = st.inputs.copy()  # (n, N, 6) the network inputs of the next cycle
        self.pose = st.pose.copy()  # (n, N, 3) at the start of the next cycle
        self.eta_heard = np.zeros((n, n_robots))  # what the loudspeakers sound in the next cycle
        self.cycle = np.zeros(n, dtype=int)  # cycles run
        self.end = np.full(n, -1)  # end code (task.END_NAMES) once ended
        self.fitness = np.zeros(n)  # F_t, cm
        self.gain_sum = np.zeros(n)
        self.K = np.ones(n)
        self.P = np.ones(n)
        self.collisions = np.zeros(n)

    @property
    def n(self) -> int:
        return len(self.trials)

    @property
    def running(self) -> np.ndarray:
        """(n,) whether each episode goes on."""
        return self.end < 0

    def observations(self) -> list[np.ndarray]:
        """Each robot's observation of the next cycle, (n, d), new arrays."""
        return spaces.observations(self.inputs, self.kinds)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """One cycle of every running episode with the actions (n, N, 3) (the rows of ended
        episodes are not used); returns the rewards (n,), 0 for the episodes not stepped."""
        st = self.stepping
        if st is None or st.done:
            raise RuntimeError("every episode has ended: call reset() to start new ones")
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.n, self.layout.n, 3):
            raise ValueError(
                f"actions of {self.n} episodes of {self.layout.n} robots are "
                f"({self.n}, {self.layout.n}, 3), not {actions.shape}"
            )
        rows = st.trials
        cycle = st.cycle
        wheels, eta = spaces.commands(actions[rows])
        report = st.step(wheels, eta)
        rewards = np.zeros(self.n)
        rewards[rows] = report.fitness - self.fitness[rows]
        self.fitness[rows] = report.fitness
        self.gain_sum[rows] = report.gain_sum
        self.K[rows] = report.K
        self.P[rows] = report.P
        self.collisions[rows] = report.collisions
        self.inputs[rows] = report.inputs
        self.pose[rows] = report.pose
        self.eta_heard[rows] = report.eta
        self.end[rows] = report.end
        self.cycle[rows] = cycle
        return rewards

    def terminated(self) -> np.ndarray:
        """(n,) whether each episode ended by the task's end rules (not the cycle limit)."""
        return (self.end >= 0) & ~self.truncated()

    def truncated(self) -> np.ndarray:
        """(n,) whether each episode ended at the cycle limit."""
        return (self.end == TIME) | (self.end == TIMEOUT)  # TRUNCATIONS

    def info(self, i: int) -> dict:
        """Episode i's state: its trial, the cycles run, the end cause (None while it runs;
        task.END_NAMES) and the fitness parts so far (cm; `fitness` is K * P * gain_sum)."""
        trial = self.trials[i]
        end = int(self.end[i])
        return {
            "env": trial.env,
            "seed": trial.seed,
            "start": "random" if trial.start is None else f"P{trial.start + 1}",
            "cycle": int(self.cycle[i]),
            "end": END_NAMES[end] if end >= 0 else None,
            "fitness": float(self.fitness[i]),
            "gain_sum": float(self.gain_sum[i]),
            "K": float(self.K[i]),
            "P": float(self.P[i]),
            "collisions": int(self.collisions[i]),
        }

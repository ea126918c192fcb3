"""The scripting API: `Evaluator`, the surface a researcher's own optimiser (DEAP, pycma, ...) uses.

    from swarmjoco.api import Evaluator

    with Evaluator(seed=1, workers=2) as ev:
        scores = ev.evaluate(population, generation=g)   # (n, 84) genes in [0, 1]
        scores.fitness                                   # (n,) cm, what `swarmjoco evolve` scores

A population is evaluated at once: every genotype meets the same trials (evolution's rule: the
first half in Env. L, the rest in Env. R, random starts), the trials are cut into chunks and run
on the batched engine in this process, in local worker processes (`workers=`) or on a Dask
cluster (`scheduler=`); a result never depends on which. Fitness is the mean over a genotype's
trials exactly as evolution computes it (`math.fsum` / k), with every trial's parts (gain sum,
P, K, collisions, end cause, ...). `validate` and `postevaluate` run the champion validation
(P1..P12) and the paper's postevaluation. docs/api.md shows it with two complete scripts
(scripts/deap_ga.py, scripts/cma_es.py).

Another controller (docs/model.md, Controllers): `Evaluator(config={"controller": "heuristic"})`
scores rows of the heuristic's parameters instead of genes (`heuristic_params()` gives its
defaults), and `postevaluate` runs them likewise.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

from swarmjoco import controllers, seeds
from swarmjoco.controllers import heuristic
from swarmjoco.evolution import generation as ev
from swarmjoco.evolution.params import FITNESS_OVER_ENVS, check_choice
from swarmjoco.geometry import ENVS
from swarmjoco.parallel import default_chunk_size, evaluation_map
from swarmjoco.runspec import POSTEVALUATION_REPEATS, RunSpec
from swarmjoco.task import (
    END_NAMES,
    EVOLUTION,
    LEG_NAMES,
    POSTEVALUATION_CYCLES,
    TaskConfig,
    postevaluation_config,
)

TRIALS_PER_GENERATION = 12  # the paper's: 6 in Env. L, 6 in Env. R (sec. 4)


@dataclass
class Scores:
    """A population's fitness and its parts: arrays (n genotypes, k trials) unless said.

    fitness (n,) is the mean over the k trials (cm; Evaluator's `fitness_over_envs`); per trial:
    `trial_fitness` = K * P * gain_sum, `gain_sum` (cm, with the dispersal factor), `P` (collision
    penalty), `K` (light bonus), `collisions` (C), `end` (task.END_NAMES codes), `cycles`,
    `final_distance` (m), `eta_emitted_mean` (n, k, 3), and the behaviour descriptors
    (docs/model.md, Behaviour descriptors) `first_leg` (task.LEG_NAMES codes), `cohesive_share`
    and `al_ahead` (m). `seeds` and `envs`: which trials. `descriptors` gives the genotypes'
    descriptors over their trials, the turn contingency among them.
    """

    fitness: np.ndarray
    trial_fitness: np.ndarray
    gain_sum: np.ndarray
    P: np.ndarray
    K: np.ndarray
    collisions: np.ndarray
    end: np.ndarray
    cycles: np.ndarray
    final_distance: np.ndarray
    eta_emitted_mean: np.ndarray
    seeds: list[int]
    envs: list[str]
    first_leg: np.ndarray | None = None
    cohesive_share: np.ndarray | None = None
    al_ahead: np.ndarray | None = None
    config: TaskConfig = EVOLUTION

    @property
    def descriptors(self) -> dict[str, np.ndarray]:
        """Per genotype (n,): turn_contingency c = P(left | Env. L) - P(left | Env. R),
        eta_emitted (all robots), eta_IR, eta_AL, cohesive_share, al_ahead (m) and the shares
        left_in_L, right_in_L, left_in_R, right_in_R of the legs entered first
        (swarmjoco.evolution.generation.descriptors: what cma-mae and nsga2 search on)."""
        trials = ev.Evaluation(
            self.fitness, self.end, self.eta_emitted_mean, 0, 0.0, 0.0, [],
            first_leg=self.first_leg, cohesive_share=self.cohesive_share, al_ahead=self.al_ahead,
        )  # fmt: skip
        return ev.descriptors(trials, self.config.layout)

    def record(self, i: int) -> dict:
        """Genotype i as JSON: its fitness and, per trial, the seed, env, parts and end cause."""
        return {
            "fitness": float(self.fitness[i]),
            "trials": [
                {
                    "seed": s,
                    "env": e,
                    "fitness": float(self.trial_fitness[i, j]),
                    "gain_sum": float(self.gain_sum[i, j]),
                    "P": float(self.P[i, j]),
                    "K": float(self.K[i, j]),
                    "collisions": int(self.collisions[i, j]),
                    "end": END_NAMES[int(self.end[i, j])],
                    "cycles": int(self.cycles[i, j]),
                    "final_distance": float(self.final_distance[i, j]),
                    "first_leg": LEG_NAMES[int(self.first_leg[i, j])],
                    "cohesive_share": float(self.cohesive_share[i, j]),
                    "al_ahead": _number(self.al_ahead[i, j]),
                }
                for j, (s, e) in enumerate(zip(self.seeds, self.envs, strict=True))
            ],
        }


class Evaluator:
    """Evaluates populations of genotypes on the paper's task, for any optimiser.

    Args:
      seed: the run seed; generation g's trial seeds are `generation_seeds(g)`, the ones
        `swarmjoco evolve --seed SEED` uses, so the same genes score the same fitness.
      trials: trials per genotype and generation (12: 6 in Env. L, 6 in Env. R).
      config: the task rules: a `task.TaskConfig`, or a dict of its fields changed from
        evolution's (e.g. {"cycles": 1000, "noise": False}).
      workers: local processes (1: this process); ignored with `scheduler`.
      scheduler: a Dask scheduler address ("tcp://host:8786") or "local" (a LocalCluster).
      chunk_size: trials per engine batch (default: spread over the workers, at most 200).
      fitness_over_envs: "mean" (the paper's: a genotype's fitness is the mean of its trials) or
        "worse" (the lower of its Env. L and Env. R means; docs/search.md).

    Use it as a context manager (or call `close()`): the worker pool or Dask client is opened
    once, at the first evaluation, and kept for the next ones.
    """

    def __init__(
        self,
        seed: int = 0,
        trials: int = TRIALS_PER_GENERATION,
        config: TaskConfig | dict | None = None,
        workers: int = 1,
        scheduler: str | None = None,
        chunk_size: int | None = None,
        fitness_over_envs: str = "mean",
    ):
        if isinstance(config, dict):
            unknown = sorted(set(config) - {f.name for f in fields(TaskConfig)})
            if unknown:
                known = ", ".join(f.name for f in fields(TaskConfig))
                raise ValueError(f"config: unknown field {unknown[0]!r}; TaskConfig's: {known}")
            config = replace(EVOLUTION, **config)
        self.config: TaskConfig = config or EVOLUTION
        if int(trials) < 1:
            raise ValueError(f"trials must be >= 1, not {trials}")
        if int(workers) < 1:
            raise ValueError(f"workers must be >= 1, not {workers}")
        self.seed, self.trials = int(seed), int(trials)
        self.fitness_over_envs = check_choice(
            "fitness_over_envs", fitness_over_envs, FITNESS_OVER_ENVS
        )
        self.workers, self.scheduler, self.chunk_size = int(workers), scheduler, chunk_size
        self._stack: contextlib.ExitStack | None = None
        self._map = None

    # -- the map, opened once ------------------------------------------------------------------
    def _pmap(self):
        if self._map is None:
            self._stack = contextlib.ExitStack()
            self._map = self._stack.enter_context(evaluation_map(self.workers, self.scheduler))
        return self._map

    def close(self) -> None:
        """Shut the worker pool or the Dask client down (a later call opens a new one)."""
        if self._stack is not None:
            self._stack.close()
        self._stack = self._map = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- evaluation ----------------------------------------------------------------------------
    def generation_seeds(self, generation: int) -> list[int]:
        """The trial seeds every genotype of `generation` meets (seeds.generation_seeds)."""
        return seeds.generation_seeds(self.seed, generation, self.trials)

    def evaluate(
        self, population, generation: int = 0, trial_seeds: Sequence[int] | None = None
    ) -> Scores:
        """Score every genotype of `population` ((n, 84) genes in [0, 1], or n sequences).

        Args:
          generation: whose trial seeds to use (`generation_seeds(generation)`).
          trial_seeds: these seeds instead (e.g. a best.json's "trial_seeds").
        """
        genes = _population(population, self.config.controller)
        chosen = list(self.generation_seeds(generation) if trial_seeds is None else trial_seeds)
        k, n = len(chosen), len(genes)
        pmap = self._pmap()
        size = self.chunk_size or default_chunk_size(n * k, pmap.parallelism)
        # evolution's own evaluation: the same number `swarmjoco evolve` computes
        scored = ev.evaluate(
            genes, chosen, self.config, pmap, over_envs=self.fitness_over_envs, chunk_size=size
        )
        res = scored.results

        def grid(a: np.ndarray) -> np.ndarray:
            return a.reshape(n, k, *a.shape[1:])

        return Scores(
            fitness=scored.fitness,
            trial_fitness=grid(res.fitness),
            gain_sum=grid(res.gain_sum),
            P=grid(res.P),
            K=grid(res.K),
            collisions=grid(res.collisions),
            end=grid(res.end),
            cycles=grid(res.cycles),
            final_distance=grid(res.final_distance),
            eta_emitted_mean=grid(res.eta_emitted_mean),
            seeds=[int(s) for s in chosen],
            envs=[str(e) for e in ev.trial_envs(k)],
            first_leg=grid(res.first_leg),
            cohesive_share=grid(res.cohesive_share),
            al_ahead=grid(res.al_ahead),
            config=self.config,
        )

    # -- after evolution -----------------------------------------------------------------------
    def validate(
        self, candidates, repeats: int = 4, cycles: int = POSTEVALUATION_CYCLES
    ) -> list[dict]:
        """Champion validation (docs/search.md): each candidate on P1..P12 x `repeats` per
        environment under the strict rule, on the validation seeds (never met in evolution), in
        this evaluator's world (its team, hardware and noise).

        Args:
          candidates: (m, 84) genes, or a list of (label, genes) pairs.

        Returns:
          one summary per candidate (success rate, failures by cause, mean final distance).
        """
        from swarmjoco.evolution import validation
        from swarmjoco.evolution.params import ValidationParams

        labelled = _labelled(candidates)
        params = ValidationParams(repeats=int(repeats), cycles=int(cycles))
        pmap = self._pmap()
        summaries, _cpu, _cycles = validation.validate(
            labelled, params, pmap, pmap.parallelism, self.config
        )
        return summaries

    def postevaluate(
        self,
        candidates,
        repeats: int = POSTEVALUATION_REPEATS,
        *,
        envs: Sequence[str] = ENVS,
        cycles: int = POSTEVALUATION_CYCLES,
        collisions_allowed: int = 0,
        seed: int = 0,
        noise: bool = True,
        progress: bool = False,
    ) -> tuple[dict, list[dict]]:
        """The paper's postevaluation (sec. 8.1) of each candidate: P1..P12 (P1..P{4N} for a
        team of N) x `repeats` in each of `envs`, from the run seed `seed`, under the
        postevaluation's rules (`cycles`, `collisions_allowed`, `noise`: 10,000 cycles, the
        strict rule, noise on) in this evaluator's world (its team, hardware and controller), on
        its workers. Returns the report and the per-trial rows that `swarmjoco postevaluate`
        writes (postevaluation.postevaluate)."""
        from swarmjoco import postevaluation

        genotypes = [
            postevaluation.Genotype(np.asarray(g, dtype=float), lab)
            for lab, g in _labelled(candidates)
        ]
        for g in genotypes:
            _population(g.genes, self.config.controller)
        config = postevaluation_config(
            cycles, collisions_allowed, noise=noise, **self.config.group("world")
        )
        spec = RunSpec(repeats=repeats, seed=seed, envs=tuple(envs), workers=self.workers,
                       scheduler=self.scheduler, progress=progress)  # fmt: skip
        return postevaluation.postevaluate(genotypes, config, spec)


def heuristic_params() -> np.ndarray:
    """The heuristic controller's default parameters (1, P): a population of one for
    `Evaluator(config={"controller": "heuristic"})` (controllers.heuristic.default_params)."""
    return heuristic.default_params()[None]


def _population(population, controller: str) -> np.ndarray:
    """(n, P) rows of the controller's parameters, checked: 84 genes in [0, 1] for the CTRNN."""
    rows = np.atleast_2d(np.asarray(population, dtype=float))
    n_params = controllers.get(controller).n_params
    if controller == "ctrnn":
        if rows.shape[1] != n_params:
            raise ValueError(f"a genotype has {n_params} genes, not {rows.shape[1]}")
        if np.any(~np.isfinite(rows)) or rows.min() < 0.0 or rows.max() > 1.0:
            raise ValueError("genes must be finite numbers in [0, 1]")
        return rows
    controllers.get(controller).decode(rows)  # raises ValueError saying what is wrong
    return rows


def _number(x: float) -> float | None:
    """A JSON number, or None (al_ahead of a team without R_AL or without R_IR)."""
    return float(x) if np.isfinite(x) else None


def _labelled(candidates) -> list[tuple[str, np.ndarray]]:
    """(label, genes) pairs from an (m, 84) array, a list of genes or of (label, genes)."""
    items = list(candidates) if not isinstance(candidates, np.ndarray) else list(candidates)
    if items and isinstance(items[0], tuple) and isinstance(items[0][0], str):
        return [(str(lab), np.asarray(g, dtype=float)) for lab, g in items]
    arr = np.atleast_2d(np.asarray(items, dtype=float))
    return [(f"candidate{i}", row) for i, row in enumerate(arr)]

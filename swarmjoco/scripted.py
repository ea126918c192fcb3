"""The engine's scores of scripted paths: what a trial on a given centre path would score, for
tests and analyses that check the model's rules by hand (docs/model.md, Fitness and Behaviour
descriptors). The rules are the Task's (swarmjoco.task); nothing here restates them.
"""

from __future__ import annotations

import numpy as np

from swarmjoco.task import (
    EVOLUTION,
    NO_LEG,
    FitnessTracker,
    Task,
    TaskConfig,
    al_ahead,
    leg_of,
    norm2,
)


def fitness_from_path(
    path: np.ndarray, light_xy: np.ndarray, collisions: float = 0.0, config: TaskConfig = EVOLUTION
) -> dict:
    """Fitness parts of one synthetic centre path (T+1, N, 2), t = 0..T, with C = `collisions`:
    what the engine scores a trial on that path that ends after cycle T, under the fitness of
    `config` (its dispersal form and c_max: Task.tracker, Task.fitness), for tests and analyses."""
    path = np.asarray(path, dtype=float)
    task = Task(config)
    tracker = task.tracker(path[0].mean(axis=0)[None])
    for xy in path[1:]:
        tracker.update(xy[None])
    c_final, light = path[-1].mean(axis=0)[None], np.asarray(light_xy, dtype=float)[None]
    f, k, p = task.fitness(tracker.c0, c_final, light, np.array([collisions]), tracker.gain_sum)
    parts = {"fitness": f, "gain_sum": tracker.gain_sum, "P": p, "K": k}
    return {**{name: float(v[0]) for name, v in parts.items()}, "collisions": collisions}


def descriptors_from_path(
    xy_path: np.ndarray,
    light_xy: np.ndarray,
    ir: tuple[int, ...] = (0, 1),
    al: tuple[int, ...] = (2,),
) -> dict:
    """The behaviour descriptors of one synthetic centre path (T+1, N, 2), t = 0..T, as the
    engine accumulates them over cycles 1..T (for tests and analyses)."""
    xy_path = np.asarray(xy_path, dtype=float)
    light = np.asarray(light_xy, dtype=float)[None]
    tracker = FitnessTracker(xy_path[0].mean(axis=0)[None])
    first, cohesive, ahead = NO_LEG, 0, 0.0
    for t in range(1, xy_path.shape[0]):
        xy = xy_path[t][None]
        c = tracker.update(xy)
        if first == NO_LEG:
            first = int(leg_of(c)[0])
        cohesive += int(tracker.dispersal[0] == 0.0)
        ahead += float(al_ahead(xy, c, light, norm2(c - light), ir, al)[0])
    T = xy_path.shape[0] - 1
    return {"first_leg": first, "cohesive_share": cohesive / T, "al_ahead": ahead / T}

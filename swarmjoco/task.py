"""The task (paper sec. 3-4, 8.1; docs/model.md, Task): starts, fitness and the end of a trial.

All functions are vectorised over a leading batch of trials. Distances are metres inside the
package; the fitness is reported in centimetres, as in the paper.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from swarmjoco import geometry as g
from swarmjoco.sensors import pairwise_distances

# ----------------------------------------------------------------------------------------------
# End causes. Evolution trials end by reaching the light, getting lost, too many collisions or
# time; postevaluation trials succeed, fail at a collision (robot-robot or robot-wall) or time out.
LIGHT, LOST, COLLISIONS, TIME = 0, 1, 2, 3
SUCCESS, ROBOT_ROBOT, ROBOT_WALL, TIMEOUT = 4, 5, 6, 7
END_NAMES = {
    LIGHT: "light",
    LOST: "lost",
    COLLISIONS: "collisions",
    TIME: "time",
    SUCCESS: "success",
    ROBOT_ROBOT: "robot_robot",
    ROBOT_WALL: "robot_wall",
    TIMEOUT: "timeout",
}

LIGHT_REACHED = 0.10  # m: centroid this close to the light ends a trial (reached)
LIGHT_LOST = 1.50  # m: centroid this far from the light ends a trial (lost)
MAX_COLLISIONS = 4  # c_max


@dataclass(frozen=True)
class TaskConfig:
    """Everything that defines a trial besides genotype, environment, start and seed."""

    mode: str = "evolution"  # or "postevaluation"
    cycles: int = 4000  # 400 s in evolution; 10,000 (1,000 s) in postevaluation
    noise: bool = True
    noise_mode: str = "multiplicative"  # or "additive" (readings only)
    dispersal: str = "inverse"  # 1/(1 + tanh(S/rho)); "linear": 1 - tanh(S/rho)
    early_end: bool = True  # False: every trial runs `cycles` cycles (benchmarks)
    collisions_allowed: int = 0  # postevaluation: a trial fails once C exceeds this

    def __post_init__(self) -> None:
        if self.mode not in ("evolution", "postevaluation"):
            raise ValueError(f"mode must be 'evolution' or 'postevaluation', not {self.mode!r}")
        if not isinstance(self.cycles, int) or self.cycles < 1:
            raise ValueError(f"cycles must be a positive integer, not {self.cycles!r}")
        if self.noise_mode not in ("multiplicative", "additive"):
            raise ValueError(
                f"noise_mode must be 'multiplicative' or 'additive', not {self.noise_mode!r}"
            )
        if self.dispersal not in ("inverse", "linear"):
            raise ValueError(f"dispersal must be 'inverse' or 'linear', not {self.dispersal!r}")
        if not isinstance(self.collisions_allowed, int) or self.collisions_allowed < 0:
            raise ValueError(
                f"collisions_allowed must be an integer >= 0, not {self.collisions_allowed!r}"
            )

    def to_dict(self) -> dict:
        return asdict(self)


EVOLUTION = TaskConfig()  # evolution's rules (sec. 4): 4,000 cycles, noise on, early ends
POSTEVALUATION_CYCLES = 10_000  # 1,000 s (sec. 8.1)


def postevaluation_config(
    cycles: int = POSTEVALUATION_CYCLES, collisions_allowed: int = 0, **changes
) -> TaskConfig:
    """The postevaluation's rules (sec. 8.1), also the analyses': a trial fails once C exceeds
    `collisions_allowed`; `changes` sets other fields (noise=False, ...)."""
    return TaskConfig(
        mode="postevaluation", cycles=cycles, collisions_allowed=collisions_allowed, **changes
    )


def preset(mode: str = "evolution", **changes) -> TaskConfig:
    """The preset rules of `mode` (EVOLUTION or `postevaluation_config()`) with `changes`."""
    if mode == "postevaluation":
        return postevaluation_config(**changes)
    if mode != "evolution":
        raise ValueError(f"mode must be 'evolution' or 'postevaluation', not {mode!r}")
    return replace(EVOLUTION, **changes)


# ----------------------------------------------------------------------------------------------
# Starts
def _headings(xy: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Towards the group centroid plus U(-30, 30) degrees (sec. 3)."""
    to_centroid = xy.mean(axis=0) - xy
    base = np.arctan2(to_centroid[:, 1], to_centroid[:, 0])
    return base + rng.uniform(-np.pi / 6, np.pi / 6, size=3)


def random_start(rng: np.random.Generator) -> np.ndarray:
    """A random start (sec. 3): centres on the 0.12 m circle, bodies >= 0.03 m apart.

    The three angles are drawn independently (rejecting overlaps), so which of the positions R_AL
    (robot 2) takes is itself random. Returns the (3, 3) pose array.
    """
    min_centres = 2 * g.ROBOT_RADIUS + g.MIN_START_GAP
    while True:
        angles = rng.uniform(0.0, 2 * np.pi, size=3)
        xy = g.START_RADIUS * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        if pairwise_distances(xy).min() >= min_centres:
            break
    return np.column_stack([xy, _headings(xy, rng)])


# P1..P12 (Fig. 5; docs/model.md, Task): an equilateral triangle inscribed in the start circle
# with a vertex pointing N, E, S or W, and R_AL on each of its vertices in turn.
ARRANGEMENTS = {"N": 90.0, "E": 0.0, "S": 270.0, "W": 180.0}
N_POSTEVALUATION_STARTS = 12


def start_angles(index: int) -> np.ndarray:
    """Angles (deg) of robots 0, 1, 2 (R_AL last) on the start circle for start P{index + 1}."""
    if not 0 <= index < N_POSTEVALUATION_STARTS:
        raise ValueError(f"postevaluation starts are P1..P12, got index {index}")
    point = list(ARRANGEMENTS.values())[index // 3]
    vertices = [point, point + 120.0, point + 240.0]
    al = index % 3
    ir = [v for k, v in enumerate(vertices) if k != al]
    return np.array([ir[0], ir[1], vertices[al]]) % 360.0


def postevaluation_start(index: int, rng: np.random.Generator) -> np.ndarray:
    """Pose (3, 3) of start P{index + 1}; headings drawn as in sec. 3."""
    angles = np.deg2rad(start_angles(index))
    xy = g.START_RADIUS * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return np.column_stack([xy, _headings(xy, rng)])


def parse_start(text: str) -> int | None:
    """'P1'..'P12' -> 0..11; 'random' -> None."""
    t = text.strip().upper()
    if t == "RANDOM":
        return None
    if t.startswith("P") and t[1:].isdigit() and 1 <= int(t[1:]) <= N_POSTEVALUATION_STARTS:
        return int(t[1:]) - 1
    raise ValueError(f"start must be P1..P12 or 'random', not {text!r}")


# ----------------------------------------------------------------------------------------------
# Fitness (sec. 4)
def dispersal(xy: np.ndarray) -> np.ndarray:
    """S_t: how far the longer of the two shortest inter-robot lines exceeds rho (m).

    For three robots the minimum spanning tree is the two shortest sides of their triangle, so
    its longer edge is the median pairwise distance. (..., 3, 2) -> (...).
    """
    m = np.median(pairwise_distances(xy), axis=-1)
    return np.maximum(0.0, m - g.RHO)


def dispersal_factor(s: np.ndarray, form: str = "inverse") -> np.ndarray:
    """The reward factor of a dispersal S (m): 1/(1 + tanh(S/rho)) or 1 - tanh(S/rho)."""
    x = np.tanh(np.asarray(s, dtype=float) / g.RHO)
    if form == "inverse":
        return 1.0 / (1.0 + x)
    if form == "linear":
        return 1.0 - x
    raise ValueError(f"unknown dispersal form {form!r}")


def collision_penalty(c: np.ndarray) -> np.ndarray:
    """P = max(0, 1 - C/4); 0 once C exceeds c_max = 4."""
    return np.maximum(0.0, 1.0 - np.asarray(c, dtype=float) / MAX_COLLISIONS)


def light_bonus(c0: np.ndarray, c_final: np.ndarray, light_xy: np.ndarray) -> np.ndarray:
    """K = 3 if the final centroid is nearer the light than the initial one, else 1."""
    d0 = np.linalg.norm(c0 - light_xy, axis=-1)
    d1 = np.linalg.norm(c_final - light_xy, axis=-1)
    return np.where(d1 < d0, 3.0, 1.0)


def _norm2(v: np.ndarray) -> np.ndarray:
    """np.linalg.norm(v, axis=-1) of 2-vectors without its overhead: sqrt(x*x + y*y), which is
    what norm computes (its sum of two non-negative squares has only one order)."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _median3(v: np.ndarray) -> np.ndarray:
    """np.median(v, axis=-1) of three values: the middle one, exactly (NaN if any is NaN)."""
    a, b, c = v[..., 0], v[..., 1], v[..., 2]
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


@dataclass
class FitnessTracker:
    """Running fitness terms of a batch of trials; `update` once per cycle t = 1..T."""

    c0: np.ndarray  # (n, 2) initial centroid, m
    form: str = "inverse"
    best: np.ndarray = field(init=False)  # D_{t-1}, m
    gain_sum: np.ndarray = field(init=False)  # sum of max(0, d_t - D_{t-1}) * factor, cm

    def __post_init__(self) -> None:
        n = self.c0.shape[0]
        self.best = np.zeros(n)
        self.gain_sum = np.zeros(n)

    def update(self, xy: np.ndarray) -> np.ndarray:
        """Add cycle t's gain for group centres xy (n, 3, 2); returns the centroids (n, 2)."""
        c = xy.mean(axis=-2)
        d = _norm2(c - self.c0)
        gain = np.maximum(0.0, d - self.best)
        s = np.maximum(0.0, _median3(pairwise_distances(xy)) - g.RHO)  # = dispersal(xy)
        self.gain_sum += 100.0 * gain * dispersal_factor(s, self.form)
        np.maximum(self.best, d, out=self.best)
        return c

    def keep(self, mask: np.ndarray) -> None:
        self.c0, self.best, self.gain_sum = self.c0[mask], self.best[mask], self.gain_sum[mask]


def collision_onsets(contact: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Collision onsets of a cycle: a pair's contact that was absent the cycle before.

    Args:
      contact, previous: (..., 6) booleans per collision pair (swarmjoco.scene.COLLISION_PAIRS:
        three robot-wall pairs, then three robot-robot pairs), now and one cycle earlier.

    Returns:
      robot-wall onsets and robot-robot onsets, (...) each. A lasting contact counts once; C
      grows by the robot-wall onsets plus twice the robot-robot ones (it counts for both robots).
    """
    onset = np.asarray(contact, dtype=bool) & ~np.asarray(previous, dtype=bool)
    return onset[..., :3].sum(axis=-1), onset[..., 3:].sum(axis=-1)


def end_causes(
    config: TaskConfig,
    t: int,
    collisions: np.ndarray,
    dist_light: np.ndarray,
    robot_onsets: np.ndarray,
) -> np.ndarray:
    """End cause of every trial after cycle t, or -1 for trials that go on.

    Evolution (sec. 4): C > 4, the centroid within 0.10 m of the light, or farther than 1.50 m
    from it, end a trial early; at the last cycle it ends on time. Postevaluation (sec. 8.1): once
    C exceeds `collisions_allowed` the trial fails (robot-robot if such a collision began this
    cycle, else robot-wall); a centroid within 0.10 m is a success; the last cycle is a timeout.
    With `early_end` off, trials end only at the last cycle (benchmarks).
    """
    n = np.shape(dist_light)[0]
    end = np.full(n, -1)
    last = t >= config.cycles
    if config.mode == "postevaluation":
        if config.early_end:
            failed = collisions > config.collisions_allowed
            end[failed] = np.where(robot_onsets[failed] > 0, ROBOT_ROBOT, ROBOT_WALL)
            end[(end < 0) & (dist_light < LIGHT_REACHED)] = SUCCESS
        if last:
            end[end < 0] = TIMEOUT
    else:
        if config.early_end:
            end[collisions > MAX_COLLISIONS] = COLLISIONS
            end[(end < 0) & (dist_light < LIGHT_REACHED)] = LIGHT
            end[(end < 0) & (dist_light > LIGHT_LOST)] = LOST
        if last:
            end[end < 0] = TIME
    return end


def fitness_from_path(
    xy_path: np.ndarray, light_xy: np.ndarray, collisions: float = 0.0, form: str = "inverse"
) -> dict:
    """Fitness parts of one synthetic centre path (T+1, 3, 2), t = 0..T, for tests and analyses."""
    xy_path = np.asarray(xy_path, dtype=float)
    tracker = FitnessTracker(xy_path[0].mean(axis=0)[None], form=form)
    for t in range(1, xy_path.shape[0]):
        tracker.update(xy_path[t][None])
    k = float(light_bonus(tracker.c0[0], xy_path[-1].mean(axis=0), np.asarray(light_xy))[()])
    p = float(collision_penalty(collisions))
    gain = float(tracker.gain_sum[0])
    return {"fitness": k * p * gain, "gain_sum": gain, "P": p, "K": k, "collisions": collisions}

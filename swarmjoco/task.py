"""The task (paper sec. 3-4, 8.1; docs/model.md, Task): starts, fitness and the end of a trial.

All functions are vectorised over a leading batch of trials. Distances are metres inside the
package; the fitness is reported in centimetres, as in the paper.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache

import numpy as np

from swarmjoco import controllers, geometry
from swarmjoco.sensors import pairwise_distances
from swarmjoco.team import (
    PAPER,
    PAPER_LIGHT,
    PAPER_MICS,
    PAPER_TEAM,
    Layout,
    parse_angles,
    parse_team,
)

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

# Which end codes each mode's trials can end with, and the postevaluation's failures, in the
# order the reports list them (codes ascending): with END_NAMES, the one map of end causes.
EVOLUTION_ENDS = (LIGHT, LOST, COLLISIONS, TIME)
POSTEVALUATION_ENDS = (SUCCESS, ROBOT_ROBOT, ROBOT_WALL, TIMEOUT)
FAILURES = (ROBOT_ROBOT, ROBOT_WALL, TIMEOUT)

LIGHT_REACHED = 0.10  # m: centroid this close to the light ends a trial (reached)
LIGHT_LOST = 1.50  # m: centroid this far from the light ends a trial (lost)
MAX_COLLISIONS = 4  # c_max
POSTEVALUATION_CYCLES = 10_000  # the postevaluation's trial length: 1,000 s (sec. 8.1)
CM_PER_M = 100.0  # the fitness's gains are in centimetres, distances in metres


# The groups of a TaskConfig's fields (docs/model.md, Task configuration): the world the robots
# live in (team, hardware, controller, role change), the rules of a trial (its length, ends and
# fitness) and the noise. Each field's metadata names its group and says what it is; the fields
# that have a flag on the commands name it too (`flag`, `metavar`; `number`: the flag's text is
# read as a number). swarmjoco.commands.options builds those flags, and swarmjoco.evolution.params
# the keys of a config file's [task] table, from this metadata: the one place that lists them.
# `omit_default` (the world's fields, and fields added after the first runs): to_dict() leaves
# the field out while it has its default, so the runs made before it keep their fingerprints.
TASK_GROUPS = ("world", "rules", "noise")


def _field(
    default,
    group: str,
    help: str,
    flag: str | None = None,
    metavar: str | None = None,
    number: bool = False,
    omit_default: bool | None = None,  # None: the world's fields
):
    omit = group == "world" if omit_default is None else omit_default
    meta = {"group": group, "help": help, "flag": flag, "metavar": metavar, "number": number,
            "omit_default": omit}  # fmt: skip
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class TaskConfig:
    """Everything that defines a trial besides genotype, environment, start and seed.

    Constructed flat (`TaskConfig(cycles=1000, team="IR,AL")`); the fields fall in the groups
    TASK_GROUPS (`task_fields(group)`, `config.group(name)`). Every default is the paper's
    evolution setting (sec. 4, 7).
    """

    # rules (sec. 4, 8.1)
    mode: str = _field(
        "evolution",
        "rules",
        "end rules: evolution (sec. 4) or postevaluation "
        "(sec. 8.1: a collision ends the trial and fails it)",
    )
    cycles: int = _field(
        4000,
        "rules",
        "control cycles of 0.1 s at most (evolution 4,000 = 400 s; postevaluation "
        f"{POSTEVALUATION_CYCLES:,})",
    )
    # noise (sec. 5)
    noise: bool = _field(
        True, "noise", "10% uniform noise on readings, wheel speeds and displacement"
    )
    noise_mode: str = _field(
        "multiplicative", "noise", "multiplicative: x (1 + u); additive: x + u on the readings"
    )
    # rules, continued
    dispersal: str = _field(
        "inverse",
        "rules",
        "the fitness's dispersal factor: inverse 1/(1 + tanh(S/rho)) or linear 1 - tanh(S/rho)",
    )
    early_end: bool = _field(
        True,
        "rules",
        "end a trial when the group reaches the light, is "
        "lost or collides too often (false: every trial runs `cycles`)",
    )
    collisions_allowed: int = _field(
        0, "rules", "postevaluation: a trial fails once its collisions exceed this"
    )
    # world: team and hardware (docs/model.md, Teams and hardware), left out of to_dict() at
    # their defaults, so the paper's setting keeps its dict (and the fingerprints of its runs)
    team: tuple[str, ...] = _field(
        PAPER_TEAM,
        "world",
        "the robots' types in order, any N >= 2 of IR and AL",
        "--team",
        "IR,IR,AL",
    )
    mic_angles: tuple[float, float] = _field(
        PAPER_MICS,
        "world",
        "microphone angles S1,S2 in degrees from the heading",
        "--mics",
        "DEG,DEG",
    )
    light_angles: tuple[float, float] = _field(
        PAPER_LIGHT,
        "world",
        "ambient-light sensor angles AL1,AL2 in degrees",
        "--light-angles",
        "DEG,DEG",
    )
    ir_range: float = _field(
        geometry.IR_RANGE, "world", "IR range in metres", "--ir-range", "M", number=True
    )
    start_radius: float | None = _field(
        None, "world", "the start circle's radius in metres (none: 0.12, grown for large teams)"
    )
    reassign_cycle: int | None = _field(
        None, "world", "role change (sec. 9): from this cycle on ..."
    )
    reassign_team: tuple[str, ...] | None = _field(None, "world", "... the robots have these types")
    controller: str = _field(
        "ctrnn",
        "world",
        "ctrnn (the paper's) or heuristic, the hand-written baseline (docs/model.md, Controllers)",
    )
    max_collisions: int = _field(
        MAX_COLLISIONS,
        "rules",
        "c_max (sec. 4): evolution's P = max(0, 1 - C/c_max), and C > c_max ends the trial",
        omit_default=True,
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "team", parse_team(self.team))
        object.__setattr__(self, "mic_angles", parse_angles(self.mic_angles, "mic_angles"))
        object.__setattr__(self, "light_angles", parse_angles(self.light_angles, "light_angles"))
        if not isinstance(self.ir_range, int | float) or not 0 < self.ir_range <= 1.0:
            raise ValueError(f"ir_range must be in (0, 1] m, not {self.ir_range!r}")
        object.__setattr__(self, "ir_range", float(self.ir_range))
        if self.start_radius is not None:
            object.__setattr__(self, "start_radius", float(self.start_radius))
        if (self.reassign_cycle is None) != (self.reassign_team is None):
            raise ValueError("a role change needs both reassign_cycle and reassign_team")
        if self.reassign_team is not None:
            object.__setattr__(self, "reassign_team", parse_team(self.reassign_team))
            if not isinstance(self.reassign_cycle, int) or self.reassign_cycle < 1:
                raise ValueError(
                    f"reassign_cycle must be a positive integer, not {self.reassign_cycle!r}"
                )
        layout_of(self)  # raises if the team does not fit its start circle
        if self.mode not in ("evolution", "postevaluation"):
            raise ValueError(f"mode must be 'evolution' or 'postevaluation', not {self.mode!r}")
        controllers.get(self.controller)  # raises ValueError naming the registered controllers
        if not isinstance(self.cycles, int) or self.cycles < 1:
            raise ValueError(f"cycles must be a positive integer, not {self.cycles!r}")
        if self.noise_mode not in ("multiplicative", "additive"):
            raise ValueError(
                f"noise_mode must be 'multiplicative' or 'additive', not {self.noise_mode!r}"
            )
        if self.dispersal not in ("inverse", "linear"):
            raise ValueError(f"dispersal must be 'inverse' or 'linear', not {self.dispersal!r}")
        if not isinstance(self.max_collisions, int) or self.max_collisions < 1:
            raise ValueError(f"max_collisions must be an integer >= 1, not {self.max_collisions!r}")
        if not isinstance(self.collisions_allowed, int) or self.collisions_allowed < 0:
            raise ValueError(
                f"collisions_allowed must be an integer >= 0, not {self.collisions_allowed!r}"
            )

    def to_dict(self) -> dict:
        """The fields as a dict; the team and hardware fields only where they differ from the
        paper's (a run's fingerprint includes this dict)."""
        d = asdict(self)
        for f in fields(self):
            if f.name in _OPTIONAL and d[f.name] == f.default:
                del d[f.name]
        for k in ("team", "reassign_team"):
            if d.get(k) is not None:
                d[k] = ",".join(d[k])
        for k in ("mic_angles", "light_angles"):
            if k in d:
                d[k] = list(d[k])
        return d

    @property
    def layout(self) -> Layout:
        return layout_of(self)

    def group(self, name: str) -> dict:
        """The fields of group `name` (TASK_GROUPS) and their values."""
        return {f.name: getattr(self, f.name) for f in task_fields(name)}


def task_fields(group: str | None = None) -> tuple:
    """TaskConfig's fields (dataclasses.Field, each with its metadata), or those of one group."""
    if group is not None and group not in TASK_GROUPS:
        raise ValueError(f"group must be one of {', '.join(TASK_GROUPS)}, not {group!r}")
    return tuple(f for f in fields(TaskConfig) if group in (None, f.metadata["group"]))


_OPTIONAL = tuple(f.name for f in task_fields() if f.metadata["omit_default"])


@lru_cache(maxsize=64)
def _cached_layout(team, mic, light, ir_range, radius, after, cycle) -> Layout:
    return Layout(team, mic, light, ir_range, radius, after, cycle)


def layout_of(config: TaskConfig) -> Layout:
    """The team, hardware and sensing of a config (PAPER for the paper's)."""
    return _cached_layout(
        config.team,
        config.mic_angles,
        config.light_angles,
        config.ir_range,
        config.start_radius,
        config.reassign_team,
        config.reassign_cycle,
    )


EVOLUTION = TaskConfig()  # evolution's rules (sec. 4): 4,000 cycles, noise on, early ends


def postevaluation_config(
    cycles: int = POSTEVALUATION_CYCLES, collisions_allowed: int = 0, **changes
) -> TaskConfig:
    """The postevaluation's rules (sec. 8.1), also the analyses': a trial fails once C exceeds
    `collisions_allowed`; `changes` sets other fields (noise=False, ...)."""
    return TaskConfig(
        mode="postevaluation", cycles=cycles, collisions_allowed=collisions_allowed, **changes
    )


POSTEVALUATION = postevaluation_config()  # sec. 8.1: 10,000 cycles, strict rule, noise on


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
    return base + rng.uniform(-np.pi / 6, np.pi / 6, size=len(xy))


def random_start(rng: np.random.Generator, layout: Layout = PAPER) -> np.ndarray:
    """A random start (sec. 3): centres on the 0.12 m circle, bodies >= 0.03 m apart.

    The angles are drawn independently (rejecting overlaps), so which of the positions R_AL
    (robot 2) takes is itself random. Returns the (N, 3) pose array. For more than three robots
    the rejection would mostly reject; the same distribution (independent uniform angles given
    no overlap) is drawn directly: the circular gaps are the least gap plus a uniform share of
    the slack (a flat Dirichlet), from a uniform angle, in a random order of the robots.
    """
    n, radius = layout.n, layout.radius
    min_centres = 2 * geometry.ROBOT_RADIUS + geometry.MIN_START_GAP
    if n <= 3:
        while True:
            angles = rng.uniform(0.0, 2 * np.pi, size=n)
            xy = radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
            if pairwise_distances(xy).min() >= min_centres:
                break
    else:
        least = 2 * np.arcsin(min_centres / (2 * radius))
        gaps = least + (2 * np.pi - n * least) * rng.dirichlet(np.ones(n))
        order = np.concatenate([[0], 1 + rng.permutation(n - 1)])
        angles = np.empty(n)
        angles[order] = rng.uniform(0.0, 2 * np.pi) + np.concatenate([[0.0], np.cumsum(gaps[:-1])])
        xy = radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return np.column_stack([xy, _headings(xy, rng)])


# P1..P12 (Fig. 5; docs/model.md, Task): an equilateral triangle inscribed in the start circle
# with a vertex pointing N, E, S or W, and R_AL on each of its vertices in turn.
ARRANGEMENTS = {"N": 90.0, "E": 0.0, "S": 270.0, "W": 180.0}
N_POSTEVALUATION_STARTS = 12


def start_angles(index: int, layout: Layout = PAPER) -> np.ndarray:
    """Angles (deg) of each robot on the start circle for start P{index + 1}.

    A regular N-gon inscribed in the start circle with a vertex pointing N, E, S or W (index //
    N); the pivot robot (the first R_AL) on vertex index % N, the others in team order on the
    remaining vertices counter-clockwise from the pointing one. For the paper's team these are
    P1..P12 (Fig. 5): R_AL (robot 2) on each vertex of the triangle in turn.
    """
    n = layout.n
    if not 0 <= index < layout.n_starts:
        raise ValueError(f"postevaluation starts are P1..P{layout.n_starts}, got index {index}")
    point = list(ARRANGEMENTS.values())[index // n]
    vertices = [point + 360.0 / n * k for k in range(n)]  # n = 3: point, +120, +240 exactly
    pivot_vertex = index % n
    rest = iter(v for k, v in enumerate(vertices) if k != pivot_vertex)
    angles = [vertices[pivot_vertex] if r == layout.pivot else next(rest) for r in range(n)]
    return np.array(angles) % 360.0


def postevaluation_start(
    index: int, rng: np.random.Generator, layout: Layout = PAPER
) -> np.ndarray:
    """Pose (N, 3) of start P{index + 1}; headings drawn as in sec. 3."""
    angles = np.deg2rad(start_angles(index, layout))
    xy = layout.radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return np.column_stack([xy, _headings(xy, rng)])


def start_pose(index: int | None, rng: np.random.Generator, layout: Layout = PAPER) -> np.ndarray:
    """The (N, 3) start pose of a trial: random (index None, sec. 3) or P{index + 1}."""
    if index is None:
        return random_start(rng, layout)
    return postevaluation_start(index, rng, layout)


def parse_start(text: str, n_starts: int = N_POSTEVALUATION_STARTS) -> int | None:
    """'P1'..'P12' (P{4N} for N robots) -> 0..11; 'random' -> None."""
    t = text.strip().upper()
    if t == "RANDOM":
        return None
    if t.startswith("P") and t[1:].isdigit() and 1 <= int(t[1:]) <= n_starts:
        return int(t[1:]) - 1
    raise ValueError(f"start must be P1..P{n_starts} or 'random', not {text!r}")


# ----------------------------------------------------------------------------------------------
# Fitness (sec. 4)
def dispersal(xy: np.ndarray) -> np.ndarray:
    """S_t: how far the longest edge of the robots' minimum spanning tree exceeds rho (m).

    For three robots the minimum spanning tree is the two shortest sides of their triangle, so
    its longer edge is the median pairwise distance. (..., N, 2) -> (...).
    """
    xy = np.asarray(xy, dtype=float)
    if xy.shape[-2] == 3:
        m = np.median(pairwise_distances(xy), axis=-1)
    else:
        m = mst_longest_edge(xy)
    return np.maximum(0.0, m - geometry.RHO)


def mst_longest_edge(xy: np.ndarray) -> np.ndarray:
    """The longest edge of the Euclidean minimum spanning tree of N points (Prim's algorithm,
    vectorised over the leading axes): (..., N, 2) -> (...)."""
    xy = np.asarray(xy, dtype=float)
    n = xy.shape[-2]
    diff = xy[..., :, None, :] - xy[..., None, :, :]
    dist = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)  # (..., N, N)
    inside = np.zeros(xy.shape[:-1], dtype=bool)
    inside[..., 0] = True
    reach = dist[..., 0, :].copy()  # distance of every point to the tree
    longest = np.zeros(xy.shape[:-2])
    for _ in range(n - 1):
        cand = np.where(inside, np.inf, reach)
        k = np.argmin(cand, axis=-1)
        edge = np.take_along_axis(cand, k[..., None], axis=-1)[..., 0]
        longest = np.maximum(longest, edge)
        np.put_along_axis(inside, k[..., None], True, axis=-1)
        row = np.take_along_axis(dist, k[..., None, None], axis=-2)[..., 0, :]
        reach = np.minimum(reach, row)
    return longest


def dispersal_factor(s: np.ndarray, form: str = "inverse") -> np.ndarray:
    """The reward factor of a dispersal S (m): 1/(1 + tanh(S/rho)) or 1 - tanh(S/rho)."""
    x = np.tanh(np.asarray(s, dtype=float) / geometry.RHO)
    if form == "inverse":
        return 1.0 / (1.0 + x)
    if form == "linear":
        return 1.0 - x
    raise ValueError(f"unknown dispersal form {form!r}")


def collision_penalty(c: np.ndarray, max_collisions: int = MAX_COLLISIONS) -> np.ndarray:
    """P = max(0, 1 - C/c_max); 0 from C = c_max (the paper's c_max = 4)."""
    return np.maximum(0.0, 1.0 - np.asarray(c, dtype=float) / max_collisions)


def light_bonus(c0: np.ndarray, c_final: np.ndarray, light_xy: np.ndarray) -> np.ndarray:
    """K = 3 if the final centroid is nearer the light than the initial one, else 1."""
    d0 = np.linalg.norm(c0 - light_xy, axis=-1)
    d1 = np.linalg.norm(c_final - light_xy, axis=-1)
    return np.where(d1 < d0, 3.0, 1.0)


def norm2(v: np.ndarray) -> np.ndarray:
    """np.linalg.norm(v, axis=-1) of 2-vectors without its overhead: sqrt(x*x + y*y), which is
    what norm computes (its sum of two non-negative squares has only one order)."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _median3(v: np.ndarray) -> np.ndarray:
    """np.median(v, axis=-1) of three values: the middle one, exactly (NaN if any is NaN)."""
    a, b, c = v[..., 0], v[..., 1], v[..., 2]
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


# ----------------------------------------------------------------------------------------------
# Behaviour descriptors (docs/model.md, Behaviour descriptors): what a group did, beside its score
NO_LEG, LEFT_LEG, RIGHT_LEG = 0, 1, 2
LEG_NAMES = {NO_LEG: "none", LEFT_LEG: "left", RIGHT_LEG: "right"}


def leg_of(centroid: np.ndarray) -> np.ndarray:
    """Which leg a group centroid (..., 2) is in: LEFT_LEG (x < -0.40 m, y < -0.25 m), RIGHT_LEG
    (x > 0.40 m, y < -0.25 m) or NO_LEG (the corridor, or the inner block's border)."""
    x, y = centroid[..., 0], centroid[..., 1]
    below = y < -geometry.CORRIDOR_Y
    return LEFT_LEG * (below & (x < -geometry.LEG_INNER_X)) + RIGHT_LEG * (
        below & (x > geometry.LEG_INNER_X)
    )


def al_ahead(
    xy: np.ndarray,
    centroid: np.ndarray,
    light_xy: np.ndarray,
    dist_light: np.ndarray,
    ir: tuple[int, ...],
    al: tuple[int, ...],
) -> np.ndarray:
    """How far the R_AL are ahead of the R_IR towards the light (m; negative: behind).

    The mean R_AL centre minus the mean R_IR centre, projected on the unit vector from the group
    centroid to the light (a straight line, through walls). (n, N, 2) centres -> (n,).
    """
    if len(al) == 1 and len(ir) == 2:  # the paper's team, without fancy indexing
        rel = xy[:, al[0]] - 0.5 * (xy[:, ir[0]] + xy[:, ir[1]])
    else:
        rel = xy[:, list(al)].mean(axis=1) - xy[:, list(ir)].mean(axis=1)
    lead = np.einsum("ij,ij->i", rel, light_xy - centroid)  # one pass: the engine's hot loop
    return lead / np.maximum(dist_light, 1e-12)


def turn_contingency(first_leg: np.ndarray, envs: np.ndarray) -> np.ndarray:
    """c = P(left leg first | Env. L) - P(left leg first | Env. R) per genotype, in [-1, 1].

    `first_leg` (n, k) leg codes of a genotype's k trials, `envs` (k,) their "L"/"R": 1 for a group
    that goes first towards the light in both, 0 for one that turns the same way in both.
    """
    left = np.asarray(first_leg) == LEFT_LEG
    in_l = np.asarray(envs) == "L"
    return left[:, in_l].mean(axis=1) - left[:, ~in_l].mean(axis=1)


@dataclass
class FitnessTracker:
    """Running fitness terms of a batch of trials; `update` once per cycle t = 1..T."""

    c0: np.ndarray  # (n, 2) initial centroid, m
    form: str = "inverse"
    best: np.ndarray = field(init=False)  # D_{t-1}, m
    gain_sum: np.ndarray = field(init=False)  # sum of max(0, d_t - D_{t-1}) * factor, cm
    dispersal: np.ndarray = field(init=False)  # S_t of the last update, m

    def __post_init__(self) -> None:
        n = self.c0.shape[0]
        self.best = np.zeros(n)
        self.gain_sum = np.zeros(n)
        self.dispersal = np.zeros(n)

    def update(self, xy: np.ndarray) -> np.ndarray:
        """Add cycle t's gain for group centres xy (n, 3, 2); returns the centroids (n, 2)."""
        c = xy.mean(axis=-2)
        d = norm2(c - self.c0)
        gain = np.maximum(0.0, d - self.best)
        if xy.shape[-2] == 3:
            s = np.maximum(0.0, _median3(pairwise_distances(xy)) - geometry.RHO)  # = dispersal(xy)
        else:
            s = np.maximum(0.0, mst_longest_edge(xy) - geometry.RHO)
        self.dispersal = s  # S_t of this cycle (the cohesion descriptor counts S_t = 0)
        self.gain_sum += CM_PER_M * gain * dispersal_factor(s, self.form)
        np.maximum(self.best, d, out=self.best)
        return c

    def keep(self, mask: np.ndarray) -> None:
        self.c0, self.best, self.gain_sum = self.c0[mask], self.best[mask], self.gain_sum[mask]


def collision_onsets(
    contact: np.ndarray, previous: np.ndarray, n_robots: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """Collision onsets of a cycle: a pair's contact that was absent the cycle before.

    Args:
      contact, previous: (..., P) booleans per collision pair (Layout.collision_pairs: N
        robot-wall pairs, then the N(N-1)/2 robot-robot pairs), now and one cycle earlier.
      n_robots: N, the number of robot-wall pairs (3: the paper's six pairs).

    Returns:
      robot-wall onsets and robot-robot onsets, (...) each. A lasting contact counts once; C
      grows by the robot-wall onsets plus twice the robot-robot ones (it counts for both robots).
    """
    onset = np.asarray(contact, dtype=bool) & ~np.asarray(previous, dtype=bool)
    return onset[..., :n_robots].sum(axis=-1), onset[..., n_robots:].sum(axis=-1)


def end_causes(
    config: TaskConfig,
    t: int,
    collisions: np.ndarray,
    dist_light: np.ndarray,
    robot_onsets: np.ndarray,
) -> np.ndarray:
    """End cause of every trial after cycle t, or -1 for trials that go on.

    Evolution (sec. 4): C > c_max (`max_collisions`, 4), the centroid within 0.10 m of the light,
    or farther than 1.50 m from it, end a trial early; at the last cycle it ends on time.
    Postevaluation (sec. 8.1): once C exceeds `collisions_allowed` the trial fails (robot-robot
    if such a collision began this cycle, else robot-wall); a centroid within 0.10 m is a
    success; the last cycle is a timeout.
    With `early_end` off, trials end only at the last cycle (benchmarks).
    """
    end = np.full(np.shape(dist_light)[0], -1)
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
            end[collisions > config.max_collisions] = COLLISIONS
            end[(end < 0) & (dist_light < LIGHT_REACHED)] = LIGHT
            end[(end < 0) & (dist_light > LIGHT_LOST)] = LOST
        if last:
            end[end < 0] = TIME
    return end


def success(end: np.ndarray, collisions: np.ndarray) -> np.ndarray:
    """Whether each trial succeeded: the one success rule (sec. 8.1; docs/model.md, Task).

    A postevaluation trial succeeds when it ends at the light (SUCCESS: centroid within 0.10 m
    with C <= collisions_allowed, which its end rule checks first); an evolution trial, which
    has no success rule of its own, when it reached the light (LIGHT) without any collision.
    """
    end = np.asarray(end)
    return (end == SUCCESS) | ((end == LIGHT) & (np.asarray(collisions) == 0))


def end_counts(end: np.ndarray, codes: tuple[int, ...]) -> dict[str, int]:
    """How many of the trials ended with each of `codes`, by END_NAMES name, in that order."""
    end = np.asarray(end)
    return {END_NAMES[c]: int(np.sum(end == c)) for c in codes}


def outcomes(end: np.ndarray, collisions: np.ndarray) -> dict:
    """The outcome of a set of trials: trials, successes (`success`) and the postevaluation's
    failures by cause (FAILURES: robot_robot, robot_wall, timeout)."""
    end = np.asarray(end)
    return {
        "trials": int(end.size),
        "successes": int(np.sum(success(end, collisions))),
        "failures": end_counts(end, FAILURES),
    }


def outcomes_by_env(end: np.ndarray, collisions: np.ndarray, envs: np.ndarray) -> dict:
    """`outcomes` of the trials of each environment ("L", "R") that `envs` (n,) names."""
    envs = np.asarray(envs)
    end, collisions = np.asarray(end), np.asarray(collisions)
    return {e: outcomes(end[envs == e], collisions[envs == e]) for e in geometry.ENVS}


@dataclass(frozen=True)
class Task:
    """The rules of a trial (dm_control's task, beside the engine's physics and sensors): its
    start, its end, its fitness and its success, from a `TaskConfig`.

    The engine asks it for each trial's start pose, for the end cause of every trial after each
    cycle, and for the fitness parts of the trials that end; the compiled kernels
    (swarmjoco.kernels) apply the same end rules on the paper's path, with its `rule_numbers`.
    """

    config: TaskConfig = field(default_factory=TaskConfig)

    @property
    def layout(self) -> Layout:
        return self.config.layout

    def start(self, index: int | None, rng: np.random.Generator) -> np.ndarray:
        """The (N, 3) start pose: random (index None, sec. 3) or P{index + 1} (sec. 8.1)."""
        return start_pose(index, rng, self.layout)

    def tracker(self, c0: np.ndarray) -> FitnessTracker:
        """The running fitness terms of trials whose initial centroids are c0 (n, 2)."""
        return FitnessTracker(c0, form=self.config.dispersal)

    def end(
        self, t: int, collisions: np.ndarray, dist_light: np.ndarray, robot_onsets: np.ndarray
    ) -> np.ndarray:
        """End cause of every trial after cycle t, -1 where it goes on (`end_causes`)."""
        return end_causes(self.config, t, collisions, dist_light, robot_onsets)

    def rule_numbers(self) -> dict[str, float]:
        """The numbers of its end rules and fitness by name, as the compiled kernels take them:
        light reached and lost (m), c_max, collisions allowed, the gains' cm per m."""
        c = self.config
        return {"light_reached": LIGHT_REACHED, "light_lost": LIGHT_LOST, "cm_per_m": CM_PER_M,
                "max_collisions": float(c.max_collisions),
                "collisions_allowed": float(c.collisions_allowed)}  # fmt: skip

    def fitness(
        self,
        c0: np.ndarray,
        c_final: np.ndarray,
        light_xy: np.ndarray,
        collisions: np.ndarray,
        gain_sum: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """f_e = K * P * gain_sum (sec. 4) of ended trials; returns (f_e, K, P), cm.

        K: `light_bonus` of the initial and final centroids, P: `collision_penalty` of C.
        """
        k = light_bonus(c0, c_final, light_xy)
        p = collision_penalty(collisions, self.config.max_collisions)
        return k * p * gain_sum, k, p

    @staticmethod
    def success(end: np.ndarray, collisions: np.ndarray) -> np.ndarray:
        """The success rule (`success`)."""
        return success(end, collisions)

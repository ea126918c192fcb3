"""The team and its hardware as parameters (docs/model.md, Teams and hardware).

A `Layout` says which robots a trial has (their types, R_IR or R_AL), where their microphones and
light sensors sit, how far their IR sees, and, for a role change (sec. 9), which robots carry
which sensors over the whole trial. Every robot-indexed array of the package (collision pairs,
sound receiver/emitter pairs, noise slots, sensor points, starts) is derived here from the
layout, so a team of N robots changes one argument. `PAPER` is the paper's team, two R_IR and one
R_AL with the s-bot's sensors; its arrays are exactly those the package had literal before.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from swarmjoco import geometry

KINDS = ("IR", "AL")
PAPER_TEAM = geometry.ROBOT_KINDS  # ("IR", "IR", "AL")
PAPER_MICS = (45.0, -45.0)  # deg, S1 (left), S2 (right)
PAPER_LIGHT = (67.5, -67.5)  # deg, AL1 (left), AL2 (right)
MAX_START_FILL = 0.9  # the robots' least angular spacings may fill this share of the start circle
# 0.192 m: the start circle stays in the corridor
MAX_START_RADIUS = geometry.CORRIDOR_Y - geometry.ROBOT_RADIUS

# The noise draws of one cycle, in this order (docs/model.md, Noise): (name, draws per robot,
# which robots). For the paper's team this is 24 IR, 2 light, 6 sound, 6 wheel, 9 displacement.
NOISE_TABLE = (
    ("ir", 12, "ir_sensing"),
    ("light", 2, "al_sensing"),
    ("sound", 2, "all"),
    ("wheel", 2, "all"),
    ("displacement", 3, "all"),
)


def parse_team(value) -> tuple[str, ...]:
    """'IR,IR,AL' or a sequence of 'IR'/'AL' -> a tuple of kinds; ValueError with one line."""
    if isinstance(value, str):
        parts = [p.strip().upper() for p in value.split(",")]
    elif isinstance(value, list | tuple):
        parts = [str(p).strip().upper() for p in value]
    else:
        raise ValueError(f"team must be a list of IR/AL like 'IR,IR,AL', not {value!r}")
    for p in parts:
        if p not in KINDS:
            raise ValueError(f"unknown robot type {p!r} in team {value!r}: use IR or AL")
    if len(parts) < 2:
        raise ValueError(f"a team needs at least 2 robots, not {len(parts)} ({value!r})")
    return tuple(parts)


def parse_angles(value, name: str) -> tuple[float, float]:
    """Two sensor angles in degrees (left, right), each in (-180, 180]."""
    if isinstance(value, str):
        value = [v for v in value.split(",") if v.strip()]
    try:
        angles = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two angles in degrees, not {value!r}") from None
    if len(angles) != 2 or not all(-180.0 < a <= 180.0 for a in angles):
        raise ValueError(f"{name} must be two angles in degrees in (-180, 180], not {value!r}")
    return angles


def start_radius_for(n: int, radius: float | None = None) -> float:
    """The start circle of n robots (docs/model.md, Starts).

    By default the paper's 0.12 m, grown where n robots' least angular spacings (centres
    2R + 0.03 m apart) would fill more than 90% of it, to the radius where they fill 90%. A given
    `radius` is kept, but must hold n robots. Either must keep the team inside the corridor.
    """
    d = 2 * geometry.ROBOT_RADIUS + geometry.MIN_START_GAP
    if radius is None:
        r = geometry.START_RADIUS
        if n * 2 * np.arcsin(min(1.0, d / (2 * r))) > MAX_START_FILL * 2 * np.pi:
            r = d / (2 * np.sin(MAX_START_FILL * np.pi / n))
    else:
        r = float(radius)
        if r <= 0 or d > 2 * r or n * 2 * np.arcsin(d / (2 * r)) > 2 * np.pi:
            raise ValueError(
                f"a start circle of radius {r} m cannot hold {n} robots "
                f"(needs at least {d / (2 * np.sin(np.pi / n)):.4f} m)"
            )
    if r > MAX_START_RADIUS + 1e-12:
        raise ValueError(
            f"a start circle for {n} robots needs radius {r:.4f} m, but the corridor holds at "
            f"most {MAX_START_RADIUS:.3f} m: use a smaller team"
        )
    return r


@dataclass(frozen=True)
class Layout:
    """A team, its hardware and its sensing, with every robot-indexed array derived from them.

    Args:
      kinds: type of each robot, "IR" or "AL", at the start of a trial.
      mic_deg: S1, S2 angles (deg, counter-clockwise from the heading).
      light_deg: AL1, AL2 angles (deg).
      ir_range: IR range (m): reading 1 - d / ir_range below it.
      start_radius: start circle radius (m); None: the paper's, grown for large teams.
      after: the kinds from `reassign_cycle` on (a role change, sec. 9), or None.
      reassign_cycle: first cycle of the `after` kinds.
    """

    kinds: tuple[str, ...] = PAPER_TEAM
    mic_deg: tuple[float, float] = PAPER_MICS
    light_deg: tuple[float, float] = PAPER_LIGHT
    ir_range: float = geometry.IR_RANGE
    start_radius: float | None = None
    after: tuple[str, ...] | None = None
    reassign_cycle: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kinds", parse_team(self.kinds))
        if self.after is not None:
            object.__setattr__(self, "after", parse_team(self.after))
            if len(self.after) != len(self.kinds):
                raise ValueError(
                    f"a role change keeps the team's size: {len(self.kinds)} robots, "
                    f"not {len(self.after)}"
                )
        start_radius_for(self.n, self.start_radius)  # raises if the team does not fit

    # -- the team ----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.kinds)

    @property
    def is_paper(self) -> bool:
        return self == PAPER

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"robot{i}" for i in range(self.n))

    def kinds_at(self, cycle: int) -> tuple[str, ...]:
        if self.after is not None and cycle >= self.reassign_cycle:
            return self.after
        return self.kinds

    @staticmethod
    def robots_of(kinds: tuple[str, ...], kind: str) -> tuple[int, ...]:
        """The robots of type `kind` ("IR" or "AL") in `kinds` (e.g. `kinds_at(t)`)."""
        return tuple(i for i, k in enumerate(kinds) if k == kind)

    @property
    def ir(self) -> tuple[int, ...]:
        """The R_IR at the start."""
        return self.robots_of(self.kinds, "IR")

    @property
    def al(self) -> tuple[int, ...]:
        """The R_AL at the start."""
        return self.robots_of(self.kinds, "AL")

    @cached_property
    def ir_sensing(self) -> tuple[int, ...]:
        """Robots carrying IR rangefinders: R_IR at any time of the trial."""
        if self.after is None:
            return self.ir
        both = zip(self.kinds, self.after, strict=True)
        return tuple(i for i, ks in enumerate(both) if "IR" in ks)

    @cached_property
    def al_sensing(self) -> tuple[int, ...]:
        """Robots carrying ambient-light sensors: R_AL at any time of the trial."""
        if self.after is None:
            return self.al
        both = zip(self.kinds, self.after, strict=True)
        return tuple(i for i, ks in enumerate(both) if "AL" in ks)

    # -- hardware ----------------------------------------------------------------------------
    @cached_property
    def mic_angles(self) -> np.ndarray:
        return np.deg2rad(np.array(self.mic_deg, dtype=float))

    @cached_property
    def light_angles(self) -> np.ndarray:
        return np.deg2rad(np.array(self.light_deg, dtype=float))

    @cached_property
    def point_robot(self) -> np.ndarray:
        """Robot of every sensor point: both microphones of each robot, then the light sensors
        of each light-sensing robot."""
        mics = np.repeat(np.arange(self.n), 2)
        return np.concatenate([mics, np.repeat(np.array(self.al_sensing, dtype=int), 2)])

    @cached_property
    def point_angles(self) -> np.ndarray:
        return np.concatenate(
            [np.tile(self.mic_angles, self.n), np.tile(self.light_angles, len(self.al_sensing))]
        )

    # -- pairs -------------------------------------------------------------------------------
    @cached_property
    def collision_pairs(self) -> tuple[tuple[str, str], ...]:
        """Robot-wall pairs of every robot, then robot-robot pairs (i < j) in order."""
        names = self.names
        walls = tuple((r, "walls") for r in names)
        robots = tuple((names[i], names[j]) for i in range(self.n) for j in range(i + 1, self.n))
        return walls + robots

    @cached_property
    def receiver(self) -> np.ndarray:
        """Ordered (receiver, emitter) pairs grouped by receiver, emitters in order."""
        return np.repeat(np.arange(self.n), self.n - 1)

    @cached_property
    def emitter(self) -> np.ndarray:
        return np.array([j for i in range(self.n) for j in range(self.n) if j != i])

    # -- noise -------------------------------------------------------------------------------
    @cached_property
    def noise_slices(self) -> dict[str, slice]:
        """Where each quantity's draws sit in one cycle's row (NOISE_TABLE)."""
        out, at = {}, 0
        for name, per, who in NOISE_TABLE:
            count = self.n if who == "all" else len(getattr(self, who))
            out[name] = slice(at, at + per * count)
            at += per * count
        return out

    @property
    def noise_per_cycle(self) -> int:
        return self.noise_slices["displacement"].stop

    # -- starts ------------------------------------------------------------------------------
    @cached_property
    def radius(self) -> float:
        return start_radius_for(self.n, self.start_radius)

    @property
    def n_starts(self) -> int:
        """Postevaluation starts: 4 orientations x N vertices (P1..P12 for three robots)."""
        return 4 * self.n

    @property
    def pivot(self) -> int:
        """The robot that visits every vertex of the postevaluation starts: the first R_AL."""
        return self.al[0] if self.al else 0

    def describe(self) -> dict:
        d = {"team": ",".join(self.kinds)}
        if self.mic_deg != PAPER_MICS:
            d["mic_angles_deg"] = list(self.mic_deg)
        if self.light_deg != PAPER_LIGHT:
            d["light_angles_deg"] = list(self.light_deg)
        if self.ir_range != geometry.IR_RANGE:
            d["ir_range"] = self.ir_range
        if self.after is not None:
            d["reassign"] = {"cycle": self.reassign_cycle, "team": ",".join(self.after)}
        return d


PAPER = Layout()

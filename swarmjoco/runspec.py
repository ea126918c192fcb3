"""Which trials a run of many trials plays, and where: one value for what the postevaluation and
the analyses of many trials share (paper sec. 8.1: P1..P12 x repeats in each environment).

The trial rules (cycles, collisions allowed, noise, team and hardware) are the run's
`TaskConfig`; a `RunSpec` holds the rest: how many repetitions of each start, in which
environments, from which run seed, on how many local worker processes or which Dask scheduler,
and whether a progress bar is drawn. The trials' results depend on `repeats`, `envs` and
`seed` only, never on `workers`, `scheduler` or `progress`.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarmjoco.geometry import ENVS

POSTEVALUATION_REPEATS = 100  # repetitions of each start: 12 x 100 trials per environment


@dataclass(frozen=True)
class RunSpec:
    """The trial set and the workers of a run of many trials (see the module's docstring)."""

    repeats: int = POSTEVALUATION_REPEATS
    seed: int = 0
    envs: tuple[str, ...] = ENVS
    workers: int = 1
    scheduler: str | None = None
    progress: bool = False  # a bar on stderr

    def __post_init__(self) -> None:
        object.__setattr__(self, "envs", tuple(self.envs))
        for name, least in (("repeats", 1), ("seed", 0), ("workers", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < least:
                raise ValueError(f"{name} must be an integer >= {least}, not {value!r}")
        if self.envs not in (ENVS, ("L",), ("R",)):
            raise ValueError(f"envs must be {ENVS}, ('L',) or ('R',), not {self.envs!r}")

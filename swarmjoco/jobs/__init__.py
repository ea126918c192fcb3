"""The work of a `swarmjoco` command as a library call, for the orchestration that runs it.

`swarmjoco reproduce` (swarmjoco.reproduction) and `swarmjoco study` (swarmjoco.plan)
run evolutions, postevaluations, analyses and films in their own process (or, for a plan's
parallel runs, in worker processes), not through the command line. Each job here is one such
call, described by the values the command would take: `run(force)` does it in this process and
returns the lines the command prints; `argv` is the equivalent command line (without
"swarmjoco"), which the orchestration writes down (commands.sh, settings.json) so that every
output has the command that remakes it; `outputs` are the files it writes, `inputs` the files
it reads (settings.json keeps their digests). Library errors are raised as they come
(ValueError or OSError subclasses, one line each).

The commands themselves (swarmjoco.commands.*) check their flags, build the same job and run it,
so the command line and the orchestration share one implementation. A field left at its
default adds nothing to `argv`, so the jobs the orchestration makes keep their command lines.

A job is a frozen dataclass of plain values: it pickles, so a plan can hand it to a worker.
"""

from __future__ import annotations

from swarmjoco.jobs.common import parse_levels
from swarmjoco.jobs.evolution import Compare, Evolve
from swarmjoco.jobs.one_trial import Analyze, Film, one_trial
from swarmjoco.jobs.runs import Combine, Disrupt, Failures, Postevaluate, Reassign

Job = Postevaluate | Analyze | Disrupt | Reassign | Film | Evolve

__all__ = [
    "Analyze", "Combine", "Compare", "Disrupt", "Evolve", "Failures", "Film", "Job",
    "Postevaluate", "Reassign", "one_trial", "parse_levels",
]  # fmt: skip

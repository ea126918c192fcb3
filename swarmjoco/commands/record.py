"""`swarmjoco record`: one trial as an MCAP file (JSON and Foxglove channels, simulated time)."""

from __future__ import annotations

import argparse

from swarmjoco import jobs
from swarmjoco.commands import options

DESCRIPTION = """\
Simulate one trial of GENOTYPE.json and write it as an MCAP file, log time = simulated time:
/state (JSON, one message per control cycle: poses, eta heard, every reading, input, neuron and
wheel command), /trial (JSON, at the end: fitness, parts, end cause, ...), and, in Foxglove's
own schemas as the foxglove-sdk writes them, foxglove.FrameTransform (/tf) and
foxglove.SceneUpdate (/scene/arena, /scene/robots) for the 3D panel. `swarmjoco live` streams
the same channels."""


def register(sub: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(sub, "record", "record one trial as an MCAP file", DESCRIPTION)
    options.add_trial_arguments(p, ".mcap", "MCAP recording")
    p.set_defaults(func=run)
    return p


def job(args: argparse.Namespace) -> jobs.Film:
    """The recording the flags describe, every value checked (one line naming its flag)."""
    return options.make(jobs.Film, command="record", out=args.out, **options.trial_values(args))


def run(args: argparse.Namespace) -> int:
    return options.run_job(job(args), args.force)

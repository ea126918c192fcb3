"""`swarmjoco replay`: trajectory and sensor plots (PNG) of an MCAP recording, from its log."""

from __future__ import annotations

import argparse

from swarmjoco.commands.options import Subparsers, add_force, command_parser

DESCRIPTION = """\
Read a recording written by `swarmjoco record` back with the mcap reader and draw, from the log
alone, the trajectory over the arena and the light, and the sound (per robot and microphone,
with its self and non-self parts), IR inputs, light readings, eta heard and wheel speeds over
time, as PNG files in --out."""


def register(sub: Subparsers) -> argparse.ArgumentParser:
    p = command_parser(sub, "replay", "plot an MCAP recording", DESCRIPTION)
    p.add_argument(
        "recording", metavar="RECORDING.mcap", help="MCAP file written by `swarmjoco record`"
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="folder for the PNG files (made if missing; required): trajectory.png, sound.png, "
        "ir.png, light.png, eta.png, wheels.png",
    )
    add_force(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from swarmjoco.io import check_output_folder
    from swarmjoco.recording import read_mcap
    from swarmjoco.replay import REPLAY_FILES, replay_plots

    trace = read_mcap(args.recording).trace()  # every check before anything is written
    check_output_folder(args.out, REPLAY_FILES, force=args.force)
    for path in replay_plots(trace, args.out):
        print(path)
    return 0

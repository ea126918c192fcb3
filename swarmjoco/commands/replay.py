"""`swarmjoco replay`: trajectory and sensor plots (PNG) of an MCAP recording, from its log."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "replay",
        help="plot an MCAP recording",
        description="Read a recording written by `swarmjoco record` back with the mcap reader "
        "and draw, from the log alone, the trajectory over the arena and the light, and the "
        "sound (per robot and microphone, with its self and non-self parts), IR inputs, light "
        "readings, eta and wheel speeds over time, as PNG files in --out.",
    )
    p.add_argument("recording", help="MCAP file written by `swarmjoco record`")
    p.add_argument("--out", required=True, help="folder for the PNG files (made if missing)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from swarmjoco.recording import read_mcap, replay_plots

    recording = read_mcap(args.recording)  # every check before anything is written
    for path in replay_plots(recording, args.out):
        print(path)
    return 0

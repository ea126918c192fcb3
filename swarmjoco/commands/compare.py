"""`swarmjoco compare`: several runs' validated success and fitness against CPU-hours."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from swarmjoco.commands.options import command_parser

if TYPE_CHECKING:
    from swarmjoco.commands.options import Subparsers

DESCRIPTION = """\
Compare evolution runs (docs/search.md). Each RUN_DIR is a run folder (holding evolution.jsonl
and checkpoint.npz) or an evolve --out folder whose run-XX folders are all taken. Writes
OUT/compare.png (the champion's validated success in its worse environment, then in Env. L and
Env. R apart, and the best fitness against evaluation CPU-hours: a thin line per run, a thick
median per setting; a run never validated has no success line; the legend, one entry per
setting, below the panels), OUT/fig4.png (the best fitness per generation of every run, like
the paper's Fig. 4, every run named below the plot), OUT/compare.md
(per setting, i.e. the algorithm and what differs from its defaults and the paper's task, the
CPU-hours to a validated 50%, 80% and 90% in both environments, and the final champions) and
OUT/compare.json."""


def register(subparsers: Subparsers) -> argparse.ArgumentParser:
    p = command_parser(
        subparsers, "compare", "compare runs against CPU-hours", DESCRIPTION, raw=True
    )
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders or evolve --out folders")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace earlier compare outputs in DIR (default: refuse)",
    )
    p.set_defaults(func=run)
    return p


def job(args: argparse.Namespace):
    from swarmjoco import jobs

    return jobs.Compare(tuple(args.runs), str(args.out))


def run(args: argparse.Namespace) -> int:
    from swarmjoco.commands.options import run_job

    return run_job(job(args), args.force)

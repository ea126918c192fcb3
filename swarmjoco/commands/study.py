"""`swarmjoco study`: continue a plan of evolution runs for a sitting (swarmjoco.plan)."""

from __future__ import annotations

import argparse
import sys

from swarmjoco.commands import options
from swarmjoco.commands.options import CliError, OneLineParser, Subparsers, script_main

DESCRIPTION = """\
Continue the plan's runs (a TOML file of [defaults] and [[run]] tables beside its run folders;
docs/search.md): the runs whose CPU budget is not spent, --jobs at a time, each in a worker
process of its own, until --hours of wall time have passed. At the deadline, on Ctrl-C or on
SIGTERM every run stops with its last completed generation in its checkpoint, and the next call
resumes there. A run's output goes to NAME/evolve.log; a run with a goal has its champion
postevaluated into NAME/postevaluation/gen-GGGGG/ once it validates at the goal in both
environments, and is done (NAME/goal.json) when the postevaluation confirms it. Every run
folder is checked against the plan before any work; --dry-run only lists where each run is."""


def add_arguments(p: argparse.ArgumentParser, default_plan: str | None = None) -> None:
    if default_plan is None:
        p.add_argument("--plan", required=True, metavar="PLAN.toml", help="the plan (required)")
    else:
        p.add_argument(
            "--plan", default=default_plan, metavar="PLAN.toml", help="plan (default %(default)s)"
        )
    p.add_argument(
        "--hours",
        default=None,
        metavar="H",
        help="wall hours to work this sitting (no default: required unless --dry-run)",
    )
    p.add_argument(
        "--jobs", default="2", metavar="N", help="runs at a time, one core each (default 2)"
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check the plan and its run folders and list each run's CPU-hours and its "
        "champion's validated success; run nothing and write nothing (default: off)",
    )


def register(subparsers: Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        subparsers, "study", "continue a plan of evolution runs (resumable)", DESCRIPTION, raw=True
    )
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace, prog: str = "swarmjoco study") -> int:
    from swarmjoco import plan
    from swarmjoco.commands import options

    jobs = options.option(args, "jobs", options.positive)
    if args.dry_run:
        runs = plan.read_plan(args.plan)
        plan.check_folders(runs)
        for line in plan.status(runs):
            print(line)
        return 0
    if args.hours is None:
        raise CliError("--hours is required (or --dry-run)")
    hours = options.number(args.hours, "--hours")
    if not hours > 0:
        raise CliError(f"--hours must be > 0, not {args.hours}")
    # SIGINT or SIGTERM (options.stop_on_signals, also in the background): the runs are
    # stopped, their checkpoints kept, and the next call resumes them
    try:
        plan.run_plan(args.plan, hours, jobs, echo=lambda m: print(m, flush=True))
    except KeyboardInterrupt:
        print(f"{prog}: stopped; run the same command to resume", file=sys.stderr)
        return 130
    return 0


def script(argv: list[str] | None, default_plan: str, description: str, prog: str) -> int:
    """scripts/study.py and scripts/campaign.py: this command under the script's name, with the
    script's plan as --plan's default."""
    p = OneLineParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(p, default_plan)
    return script_main(argv, prog, p, run)

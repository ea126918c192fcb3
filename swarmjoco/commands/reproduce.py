"""`swarmjoco reproduce`: the paper's sec. 8 analyses of one evolved group, resumable."""

from __future__ import annotations

import argparse
import sys

from swarmjoco.commands import options
from swarmjoco.commands.options import CliError, OneLineParser, Subparsers, script_main
from swarmjoco.runspec import POSTEVALUATION_REPEATS

DESCRIPTION = """\
Every analysis of the paper's sec. 8 for one group, in this order (--steps): postevaluate
(postevaluation/, seed 0: Fig. 6, Table 1), reseed (postevaluation-seed1/, seed 1), trajectory
(trajectory/: Fig. 7, Env. L and R), sound (sound/: sec. 8.3), disrupt (disrupt/: tests A, B
and IID, Fig. 9-10), video (video/trial_ENV.mp4) and mcap (video/trial_ENV.mcap). The trial of
trajectory, sound and the films in each environment is the first success of the seed-0
postevaluation (P1 of repetition 0, analysed as failed, where none succeeded). Resumable: a
step whose outputs exist is skipped, a stopped postevaluation or disruption test continues
from its finished chunks. DIR/commands.sh gets the equivalent swarmjoco command line of every
job run, DIR/logs/STEP.log its report, DIR/settings.json what each output was made with: a
rerun with other settings is refused (naming the difference) unless --force. The group's team
and hardware come from the genotype file's config.task (docs/results.md).

Given a plan (PLAN.toml: a study's or the campaign's) instead of a genotype file, it
reproduces the plan's groups: DIR/curves/ (compare of every started run: fig4.png, the paper's
Fig. 4), DIR/NAME/gen-GGGGG/ (each run's champion, copied there as genotype.json when first
met, and its postevaluation), DIR/fig6/ (Fig. 6 and Table 1: postevaluate --combine of each
run's group, the best postevaluated of the champions it has had), then the --steps for the best
group (the highest success in its worse environment) in its folder, and DIR/best.json. curves
and fig6 are redone when the runs or their champions have moved on; a new champion gets a
folder of its own, and the old ones are kept."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    from swarmjoco.reproduction import STEPS

    p.add_argument(
        "genotype",
        metavar="GENOTYPE.json|PLAN.toml",
        help="the group's genotype file, or a plan whose groups (runs' champions) to reproduce",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (made if missing)")
    p.add_argument(
        "--label", default=None, help="the group's name in tables (default: its run's folder name)"
    )
    p.add_argument(
        "--steps",
        default=",".join(STEPS),
        help=f"steps to run, in this order (default all: {','.join(STEPS)})",
    )
    p.add_argument("--workers", default="2", metavar="N", help="local processes (default 2)")
    p.add_argument(
        "--repeats",
        default=str(POSTEVALUATION_REPEATS),
        metavar="N",
        help="repetitions of each start in postevaluations and disruptions (default "
        f"{POSTEVALUATION_REPEATS}: the paper's 12 x {POSTEVALUATION_REPEATS} trials per "
        "environment)",
    )
    options.add_cycles_option(p)
    for flag, levels, defaults in (
        ("--alphas", "alphas of tests A and B in deg", "18,36,...,180"),
        ("--iid-levels", "IID reductions in %%", "10,20,...,100"),
    ):
        p.add_argument(flag, default=None, metavar="X,Y,...",
                       help=f"{levels} (default the command's: {defaults})")  # fmt: skip
    p.add_argument(
        "--force",
        action="store_true",
        help="run the chosen steps again, replacing their outputs (default: skip a step whose "
        "outputs exist)",
    )


def register(subparsers: Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        subparsers,
        "reproduce",
        "every sec. 8 analysis of one group (resumable)",
        DESCRIPTION,
        raw=True,
    )
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def settings(args: argparse.Namespace):
    """The reproduction's settings, every value checked (one line naming its flag)."""
    from pathlib import Path

    from swarmjoco import jobs, reproduction
    from swarmjoco.commands import options

    sizes = {k: options.option(args, k, options.positive) for k in ("workers", "repeats", "cycles")}
    chosen = reproduction.parse_steps(args.steps)
    for flag, text, test in (("--alphas", args.alphas, "A"), ("--iid-levels", args.iid_levels,
                                                              "iid")):  # fmt: skip
        try:
            jobs.parse_levels(text, test)
        except ValueError as exc:
            raise CliError(f"{flag}: {exc}") from None
    if args.label is not None and not args.label.strip():
        raise CliError("--label must not be empty")
    path = Path(args.genotype)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out}: exists and is not a folder")
    if is_plan(path):
        if args.label is not None:
            raise CliError("--label names one group: a plan's groups are named after its runs")
        if not path.exists():
            raise CliError(f"{path}: no such plan file")
        genotype: dict = {}
    else:
        genotype = reproduction.read_genotype(path)
    s = reproduction.Reproduction(
        genotype=path,
        out=out,
        label=args.label or reproduction.default_label(path),
        alphas=args.alphas,
        iid_levels=args.iid_levels,
        world=reproduction.world_values(genotype),
        **sizes,
    )
    return s, chosen


def is_plan(path) -> bool:
    return path.suffix == ".toml"


def run(args: argparse.Namespace, prog: str = "swarmjoco reproduce") -> int:
    from swarmjoco import reproduction

    s, chosen = settings(args)
    echo = lambda m: print(m, flush=True)  # noqa: E731
    try:
        if is_plan(s.genotype):
            from swarmjoco.plan_reproduction import run_plan_reproduction

            run_plan_reproduction(s.genotype, s.out, s, chosen, force=args.force, echo=echo)
        else:
            reproduction.run_steps(s, chosen, force=args.force, echo=echo)
    except KeyboardInterrupt:
        print(f"{prog}: stopped; run the same command to resume", file=sys.stderr)
        return 130
    return 0


def script(argv: list[str] | None, prog: str, description: str) -> int:
    """scripts/reproduce.py: this command under the script's name."""
    p = OneLineParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(p)
    return script_main(argv, prog, p, run)

"""`swarmjoco postevaluate`: success rates, failure causes, Table 1 and Fig. 6 (paper sec. 8.1)."""

from __future__ import annotations

import argparse

from swarmjoco import jobs
from swarmjoco.argv import flag_name
from swarmjoco.commands import options
from swarmjoco.postevaluation import PARTIAL_DIR
from swarmjoco.runspec import POSTEVALUATION_REPEATS, RunSpec
from swarmjoco.task import postevaluation_config

# its line in swarmjoco --help
HELP = "postevaluate genotypes on P1..P12 (paper sec. 8.1)"
DESCRIPTION = (
    "Postevaluate genotypes: in each environment the starts P1..P12 x --repeats, "
    "--cycles cycles, strict success rule (docs/model.md, Task). Writes "
    "DIR/postevaluation.json, table1.md (Table 1, then the success from each start), "
    "success.png (Fig. 6) and trials.csv. "
    "Resumable: every finished chunk of trials is kept in DIR/"
    f"{PARTIAL_DIR} until the outputs are written, so after an interruption "
    "(Ctrl-C) the same command runs only the trials not done yet, with the same "
    "results as an uninterrupted run."
)


def register(subparsers: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(subparsers, "postevaluate", HELP, DESCRIPTION)
    p.add_argument(
        "genotypes",
        nargs="*",
        metavar="GENOTYPE.json",
        help="genotype file(s); group n. k in the table and figure is the k-th file (none with "
        "--controller heuristic)",
    )
    options.add_controller_option(p)
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder (made if missing; required); existing outputs are refused "
        "unless --force",
    )
    options.add_force(p)
    p.add_argument(
        "--label",
        action="append",
        metavar="NAME",
        help="name of a group in the table and figure, once per genotype file in order "
        "(default: each file's stem, e.g. best for run-00/best.json)",
    )
    options.add_run_options(p, repeats=POSTEVALUATION_REPEATS)
    p.add_argument(
        "--collisions-allowed",
        default="0",
        metavar="N",
        help="a trial fails once more than N collisions are counted (default 0; the paper "
        "mentions 4; a robot-robot contact counts 2)",
    )
    options.add_envs_option(p)
    p.add_argument(
        "--combine",
        nargs="+",
        default=None,
        metavar="DIR",
        help="combine the postevaluations in these folders (each a postevaluate --out, all of "
        "the same settings) into one: Fig. 6 and Table 1 of all their groups in the order "
        "given, from the trials they ran; runs no trial, so takes no genotype file and no "
        "run option (default: none, postevaluate the genotype files)",
    )
    p.set_defaults(func=run)
    # what --combine refuses: a run option set to anything but its default
    run_options = [dest for dest in p.dests if dest not in COMBINE_KEEPS]
    p.set_defaults(run_defaults={k: p.get_default(k) for k in run_options})
    return p


# the arguments --combine takes; every other one is the combined postevaluations' own
COMBINE_KEEPS = {"help", "genotypes", "out", "force", "label", "combine", "func", "quiet"}


def combine_job(args: argparse.Namespace) -> jobs.Combine:
    """The combination --combine describes: no genotype file, no run option."""
    if args.genotypes:
        raise options.CliError(
            "--combine takes postevaluation folders, not genotype files: drop "
            + ", ".join(args.genotypes)
        )
    for dest, default in args.run_defaults.items():
        if getattr(args, dest) != default:
            raise options.CliError(
                f"--combine runs no trial: drop {flag_name(dest)} (the combined "
                "postevaluations keep their own settings)"
            )
    return jobs.Combine(
        tuple(args.combine), args.out, None if args.label is None else tuple(args.label)
    )


def job(args: argparse.Namespace) -> jobs.Postevaluate | jobs.Combine:
    """The postevaluation the flags describe, every value checked (one line naming its flag)."""
    if args.combine is not None:
        return combine_job(args)
    repeats = options.option(args, "repeats", options.positive)
    cycles = options.option(args, "cycles", options.positive)
    allowed = options.option(args, "collisions_allowed")
    workers = options.workers(args)
    seed = options.option(args, "seed")
    envs = options.envs(args.env)
    preset = postevaluation_config(cycles, allowed)
    task = options.task_of(args, preset, args.genotypes)
    name = task.controller
    if name != "ctrnn":
        labels = args.label or [name]
        if len(labels) != 1 or not labels[0].strip():
            raise options.CliError(
                f"--controller {name} is one group: give --label once, not empty"
            )
    return options.make(
        jobs.Postevaluate,
        genotype=tuple(args.genotypes),
        out=args.out,
        label=None if args.label is None else tuple(args.label),
        task=task,
        spec=RunSpec(repeats, seed, envs, workers, args.scheduler, not args.quiet),
    )


def run(args: argparse.Namespace) -> int:
    postevaluation = job(args)
    if isinstance(postevaluation, jobs.Combine):
        return options.run_job(postevaluation, args.force)
    again = "run the same command again to continue"
    return options.run_job(postevaluation, args.force, lambda: postevaluation.interrupted(again))

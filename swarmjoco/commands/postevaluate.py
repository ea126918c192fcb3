"""`swarmjoco postevaluate`: success rates, failure causes, Table 1 and Fig. 6 (paper sec. 8.1)."""

from __future__ import annotations

import argparse
import sys

from swarmjoco import postevaluation as pe
from swarmjoco.cli import CliError, add_force
from swarmjoco.commands import options as op


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "postevaluate",
        help="postevaluate genotypes on P1..P12 (paper sec. 8.1)",
        description=(
            "Postevaluate genotypes: in each environment the starts P1..P12 x --repeats, "
            "--cycles cycles, strict success rule (docs/model.md, Task). Writes "
            "DIR/postevaluation.json, table1.md, success.png (Fig. 6) and trials.csv. "
            "Resumable: every finished chunk of trials is kept in DIR/"
            f"{pe.PARTIAL_DIR} until the outputs are written, so after an interruption "
            "(Ctrl-C) the same command runs only the trials not done yet, with the same "
            "results as an uninterrupted run."
        ),
    )
    p.add_argument(
        "genotypes",
        nargs="*",
        metavar="GENOTYPE.json",
        help="genotype file(s); group n. k in the table and figure is the k-th file (none with "
        "--controller heuristic)",
    )
    op.add_controller_option(p)
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder (made if missing; required); existing outputs are refused "
        "unless --force",
    )
    add_force(p)
    p.add_argument(
        "--label",
        action="append",
        metavar="NAME",
        help="name of a group in the table and figure, once per genotype file in order "
        "(default: each file's stem, e.g. best for run-00/best.json)",
    )
    add_run_options(p, repeats=pe.DEFAULT_REPEATS)
    p.add_argument(
        "--collisions-allowed",
        default="0",
        metavar="N",
        help="a trial fails once more than N collisions are counted (default 0; the paper "
        "mentions 4; a robot-robot contact counts 2)",
    )
    p.add_argument("--env", default="both", metavar="L|R|both", help="environments (default both)")
    p.set_defaults(func=run)
    return p


def add_run_options(p: argparse.ArgumentParser, repeats: int | None = None) -> None:
    """Options shared with `swarmjoco analyze`: values are checked in `run` (one-line errors)."""
    if repeats is not None:
        p.add_argument(
            "--repeats",
            default=str(repeats),
            metavar="N",
            help=f"repetitions of each start (default {repeats}: 12 x {repeats} trials per env)",
        )
        p.add_argument(
            "--workers",
            default=None,
            metavar="N",
            help="local processes (default: all cores, as evolve); results do not depend on it",
        )
        p.add_argument(
            "--scheduler",
            default=None,
            metavar="ADDRESS",
            help="Dask scheduler address (tcp://host:8786); overrides --workers (default: "
            "none, local processes)",
        )
        p.add_argument(
            "--quiet", action="store_true", help="no progress bar (default: a bar on stderr)"
        )
    p.add_argument(
        "--cycles",
        default=str(pe.DEFAULT_CYCLES),
        metavar="N",
        help="cycles per trial (default 10000)",
    )
    p.add_argument(
        "--seed", default="0", metavar="N", help="run seed of the trial seeds (default 0)"
    )
    op.add_team_options(p)


def run(args: argparse.Namespace) -> int:
    repeats = op.option(args, "repeats", op.positive)
    cycles = op.option(args, "cycles", op.positive)
    allowed = op.option(args, "collisions_allowed")
    workers = op.workers(args)
    seed = op.option(args, "seed")
    envs = op.envs(args.env)
    team = op.team_changes(args)
    name = op.controller(args, args.genotypes)
    team.update(op.controller_changes(name))
    if name == "ctrnn":
        genotypes = pe.load_genotypes(args.genotypes, labels=args.label)
    else:
        labels = args.label or [name]
        if len(labels) != 1 or not labels[0].strip():
            raise CliError(f"--controller {name} is one group: give --label once, not empty")
        genotypes = [pe.Genotype(op.heuristic_params(), labels[0], f"--controller {name}")]
    out = pe.prepare_out_dir(args.out, pe.OUTPUT_FILES.values(), force=args.force)
    try:
        report, rows = pe.postevaluate(
            genotypes,
            envs=envs,
            repeats=repeats,
            cycles=cycles,
            collisions_allowed=allowed,
            seed=seed,
            workers=workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            task=team,
            resume=out,
            restart=args.force,
        )
    except KeyboardInterrupt:
        kept = out / pe.PARTIAL_DIR
        if any(kept.glob("*.npz")):
            said = f"the finished chunks of trials are kept in {kept}: run the same command "
            said += "again to continue"
        else:
            said = "no chunk of trials had finished yet: nothing to continue from"
        print(f"swarmjoco postevaluate: interrupted; {said}", file=sys.stderr)
        return 130
    files = pe.write_postevaluation(report, rows, out)
    pe.discard_partial(out)
    for g in report["genotypes"]:
        for env, e in g["envs"].items():
            lo, hi = e["ci95"]
            f = e["failures"]
            print(
                f"n. {g['index'] + 1} {g['label']} Env. {env}: "
                f"success {100 * e['success_rate']:.1f}% "
                f"[{100 * lo:.1f}, {100 * hi:.1f}] of {e['trials']}; failures robot-robot "
                f"{f['robot_robot']}, robot-wall {f['robot_wall']}, timeout {f['timeout']}"
            )
    print("wrote " + ", ".join(files.values()))
    return 0

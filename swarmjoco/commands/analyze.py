"""`swarmjoco analyze sound|disrupt|trajectory|reassign`: analyses of one genotype (sec. 8-9)."""

from __future__ import annotations

import argparse

from swarmjoco import analysis as an
from swarmjoco import postevaluation as pe
from swarmjoco.analysis.reassign import (
    REASSIGN_CYCLE,
    REASSIGN_REPEATS,
    reassignment_files,
    reassignment_test,
    write_reassignment,
)
from swarmjoco.cli import CliError, add_force
from swarmjoco.commands import options as op
from swarmjoco.commands.postevaluate import add_run_options


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "analyze",
        help="sound, disruption and trajectory analyses (paper sec. 8.2-8.5)",
        description="Analyses of one genotype: sound (sec. 8.3), disrupt (tests A, B, IID: "
        "sec. 8.4-8.5), trajectory (Fig. 7).",
    )
    sub = p.add_subparsers(dest="analysis", metavar="ANALYSIS")
    sub.required = True

    s = sub.add_parser("sound", help="self/non-self sound, heading, spectra of a successful trial")
    _single_trial_options(s, "sound_ENV.json, .png, _spectra.png and two CSV files")
    s.add_argument(
        "--skip-cycles",
        default="0",
        metavar="N",
        help="leave the first N cycles out of the summary and spectra (default 0)",
    )
    s.set_defaults(func=run_sound)

    d = sub.add_parser("disrupt", help="tests A, B (Fig. 9) or IID (Fig. 10): failure %% by cause")
    _genotype_argument(d)
    d.add_argument(
        "--test",
        required=True,
        metavar="A|B|iid",
        help="which disruption (required): A, R_AL hears the R_IRs displaced; B, the R_IRs hear "
        "R_AL displaced (paper sec. 8.4); iid, one microphone hears the other (sec. 8.5)",
    )
    _out_argument(d, "disrupt_TEST.json and disrupt_TEST.png")
    d.add_argument("--env", default="both", metavar="L|R|both", help="environments (default both)")
    d.add_argument(
        "--levels",
        default=None,
        metavar="X,Y,...",
        help="alphas in deg (A, B; default 18,36,...,180) or reductions in %% (iid; default "
        "10,20,...,100)",
    )
    add_run_options(d, repeats=an.DISRUPT_REPEATS)
    d.set_defaults(func=run_disrupt)

    r = sub.add_parser(
        "reassign",
        help="role change (sec. 9): from cycle K robots change type; success with and without",
    )
    _genotype_argument(r)
    _out_argument(r, "reassign.json and reassign.png")
    r.add_argument("--env", default="both", metavar="L|R|both", help="environments (default both)")
    r.add_argument(
        "--at",
        default=str(REASSIGN_CYCLE),
        metavar="K",
        help=f"first cycle of the new types (default {REASSIGN_CYCLE})",
    )
    r.add_argument(
        "--to",
        default=None,
        metavar="AL,IR,IR",
        help="the robots' types from cycle K (default: the first R_IR and the first R_AL swap)",
    )
    add_run_options(r, repeats=REASSIGN_REPEATS)
    r.set_defaults(func=run_reassign)

    t = sub.add_parser("trajectory", help="Fig. 7: the robots' paths in a successful trial")
    _single_trial_options(t, "trajectory_ENV.json, .csv and .png")
    t.set_defaults(func=run_trajectory)
    return p


def _genotype_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "genotype",
        nargs="?",
        metavar="GENOTYPE.json",
        help='genotype file: {"genes": [84 numbers in [0, 1]], ...} (none with --controller '
        "heuristic)",
    )
    op.add_controller_option(p)


def _out_argument(p: argparse.ArgumentParser, files: str) -> None:
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help=f"output folder (made if missing; required) for {files}; existing outputs are "
        "refused unless --force",
    )
    add_force(p)


def _single_trial_options(p: argparse.ArgumentParser, files: str) -> None:
    _genotype_argument(p)
    p.add_argument(
        "--env",
        required=True,
        metavar="L|R",
        help="the environment of the trial: light in the left (L) or right (R) leg (required)",
    )
    _out_argument(p, files)
    add_run_options(p)
    p.add_argument(
        "--attempts",
        default=str(an.ATTEMPTS),
        metavar="N",
        help="trials tried for a success: P1..P12 (P1..P{4N} for a team of N), then the next "
        f"repetition (default {an.ATTEMPTS})",
    )
    p.add_argument(
        "--allow-failure",
        action="store_true",
        help="analyse the first trial (P1) even if it does not succeed (default: only a "
        "successful trial; the figure then says the trial failed)",
    )


def _genes(args: argparse.Namespace, team: dict):
    """The genes of GENOTYPE.json, or the heuristic's parameters; sets `team`'s controller."""
    name = op.controller(args, [args.genotype] if args.genotype else [])
    team.update(op.controller_changes(name))
    if name != "ctrnn":
        return op.heuristic_params()
    return pe.load_genotypes([args.genotype])[0].genes


def run_sound(args: argparse.Namespace) -> int:
    team = op.team_changes(args)
    env = op.env(args.env)
    cycles = op.option(args, "cycles", op.positive)
    seed = op.option(args, "seed")
    attempts = op.option(args, "attempts", op.positive)
    skip = op.option(args, "skip_cycles")
    genes = _genes(args, team)
    out = pe.prepare_out_dir(args.out, an.sound_files(env).values(), force=args.force)
    summary, rec, spectra = an.sound_analysis(
        genes, env, seed, attempts, cycles, skip, require_success=not args.allow_failure, task=team
    )
    files = an.write_sound_analysis(out, summary, rec, spectra)
    t = summary["trial"]
    print(
        f"Env. {env}: {t['start']} repetition {t['repeat']}, {t['end']} after {t['cycles']} cycles"
    )
    print(f"self share of what is heard: {summary['self_share']['overall']:.3f}")
    for name, r in summary["robots"].items():
        print(f"{name} ({r['kind']}): rotation {r['rotation_rate_rad_s']:+.3f} rad/s")
    print("wrote " + ", ".join(files.values()))
    return 0


def _levels(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise CliError(f"--levels must be numbers separated by commas, not {text!r}") from None
    if not vals:
        raise CliError("--levels is empty")
    return vals


def run_disrupt(args: argparse.Namespace) -> int:
    team = op.team_changes(args)
    test = args.test if args.test in ("A", "B") else args.test.lower()
    if test not in ("A", "B", "iid"):
        raise CliError(f"--test must be A, B or iid, not {args.test!r}")
    levels = _levels(args.levels)
    if levels is not None and test == "iid":
        if any(not 0 < v <= 100 for v in levels):
            raise CliError("--levels for iid are reductions in % in (0, 100]")
        levels = tuple(v / 100.0 for v in levels)
    envs = op.envs(args.env)
    repeats = op.option(args, "repeats", op.positive)
    cycles = op.option(args, "cycles", op.positive)
    workers = op.workers(args)
    seed = op.option(args, "seed")
    genes = _genes(args, team)
    out = pe.prepare_out_dir(args.out, an.disruption_files(test).values(), force=args.force)
    report = an.disruption_sweep(
        genes,
        test,
        repeats=repeats,
        cycles=cycles,
        seed=seed,
        envs=envs,
        levels=levels,
        workers=workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
        task=team,
    )
    files = an.write_disruption(out, report)
    for r in report["conditions"]:
        what = {
            k: v
            for k, v in r.items()
            if k in ("env", "alpha_deg", "robot_type", "mic", "reduction_pct")
        }
        pct = r["failure_pct"]
        print(
            " ".join(f"{k}={v}" for k, v in what.items())
            + f": failure {pct['total']:.1f}% (timeout {pct['timeout']:.1f}, robot-robot "
            f"{pct['robot_robot']:.1f}, robot-wall {pct['robot_wall']:.1f})"
        )
    print("wrote " + ", ".join(files.values()))
    return 0


def run_trajectory(args: argparse.Namespace) -> int:
    team = op.team_changes(args)
    env = op.env(args.env)
    cycles = op.option(args, "cycles", op.positive)
    seed = op.option(args, "seed")
    attempts = op.option(args, "attempts", op.positive)
    genes = _genes(args, team)
    out = pe.prepare_out_dir(args.out, an.trajectory_files(env).values(), force=args.force)
    summary, rec = an.trajectory_analysis(
        genes, env, seed, attempts, cycles, require_success=not args.allow_failure, task=team
    )
    files = an.write_trajectory(out, summary, rec)
    t = summary["trial"]
    print(
        f"Env. {env}: {t['start']} repetition {t['repeat']}, {t['end']} after {t['cycles']} cycles"
    )
    print("wrote " + ", ".join(files.values()))
    return 0


def run_reassign(args: argparse.Namespace) -> int:
    envs = op.envs(args.env)
    repeats = op.option(args, "repeats", op.positive)
    cycles = op.option(args, "cycles", op.positive)
    at = op.option(args, "at", op.positive)
    if at > cycles:
        raise CliError(f"--at must be <= --cycles ({cycles}), not {at}")
    workers = op.workers(args)
    seed = op.option(args, "seed")
    team = op.team_changes(args)
    if args.to is not None:
        changes = {**team, "reassign_team": args.to, "reassign_cycle": at}
        try:
            after = pe.tk.TaskConfig(**changes).reassign_team
        except ValueError as exc:
            raise CliError(f"--to: {exc}") from None
    else:
        after = None
    genes = _genes(args, team)
    out = pe.prepare_out_dir(args.out, reassignment_files().values(), force=args.force)
    report = reassignment_test(
        genes,
        after,
        cycle=at,
        repeats=repeats,
        cycles=cycles,
        seed=seed,
        envs=envs,
        workers=workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
        task=team,
    )
    files = write_reassignment(out, report)
    s = report["settings"]
    print(f"{s['team_before']} -> {s['team_after']} at cycle {s['cycle']}:")
    for r in report["conditions"]:
        f = r["failure_pct"]
        lo, hi = r["ci95_pct"]
        print(
            f"Env. {r['env']} {r['condition']}: success {r['success_pct']:.1f}% "
            f"[{lo:.1f}, {hi:.1f}] of {r['trials']}; failures robot-robot "
            f"{f['robot_robot']:.1f}%, robot-wall {f['robot_wall']:.1f}%, timeout "
            f"{f['timeout']:.1f}%"
        )
    print("wrote " + ", ".join(files.values()))
    return 0

"""`swarmjoco analyze sound|disrupt|trajectory|reassign|failures`: analyses of one genotype (sec.
8-9; failures: a diagnostic of the search)."""

from __future__ import annotations

import argparse

from swarmjoco import jobs
from swarmjoco.analysis import ATTEMPTS, DISRUPT_REPEATS
from swarmjoco.analysis.failures import FAILURES_REPEATS
from swarmjoco.analysis.reassign import REASSIGN_CYCLE, REASSIGN_REPEATS
from swarmjoco.commands import options
from swarmjoco.runspec import RunSpec
from swarmjoco.task import TaskConfig, postevaluation_config

# its line in swarmjoco --help
HELP = "sound, disruption and trajectory analyses (paper sec. 8.2-8.5)"
DESCRIPTION = """\
Analyses of one genotype: sound (sec. 8.3), disrupt (tests A, B, IID: sec. 8.4-8.5), trajectory
(Fig. 7), reassign (sec. 9); failures: where the trials end at a collision (a diagnostic of the
search, not the paper's)."""


def register(subparsers: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(subparsers, "analyze", HELP, DESCRIPTION)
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
    s.set_defaults(func=run)

    d = sub.add_parser(
        "disrupt",
        help="tests A, B (Fig. 9) or IID (Fig. 10): failure %% by cause",
        description="Tests A, B (paper sec. 8.4, Fig. 9) or IID (sec. 8.5, Fig. 10): the failure "
        "% by cause in each condition, P1..P12 x --repeats trials per environment and "
        "condition. Resumable: every finished chunk of trials is kept in "
        "DIR/.disrupt-TEST-partial/ until the outputs are written, so after an interruption "
        "(Ctrl-C) the same command runs only the trials not done yet, with the same results.",
    )
    options.add_genotype_argument(d)
    d.add_argument(
        "--test",
        required=True,
        metavar="A|B|iid",
        help="which disruption (required): A, R_AL hears the R_IRs displaced; B, the R_IRs hear "
        "R_AL displaced (paper sec. 8.4); iid, one microphone hears the other (sec. 8.5)",
    )
    _out_argument(d, "disrupt_TEST.json and disrupt_TEST.png")
    options.add_envs_option(d)
    d.add_argument(
        "--levels",
        default=None,
        metavar="X,Y,...",
        help="alphas in deg (A, B; default 18,36,...,180) or reductions in %% (iid; default "
        "10,20,...,100)",
    )
    options.add_run_options(d, repeats=DISRUPT_REPEATS)
    d.set_defaults(func=run)

    r = sub.add_parser(
        "reassign",
        help="role change (sec. 9): from cycle K robots change type; success with and without",
    )
    options.add_genotype_argument(r)
    _out_argument(r, "reassign.json and reassign.png")
    options.add_envs_option(r)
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
    options.add_run_options(r, repeats=REASSIGN_REPEATS)
    r.set_defaults(func=run)

    t = sub.add_parser("trajectory", help="Fig. 7: the robots' paths in a successful trial")
    _single_trial_options(t, "trajectory_ENV.json, .csv and .png")
    t.set_defaults(func=run)

    f = sub.add_parser(
        "failures",
        help="where the postevaluation's trials end at a collision, and who hits what (not "
        "the paper's)",
        description="Run P1..P12 x --repeats per environment (the postevaluation's trials and "
        "seeds) and, for each trial that ends at a collision, say which robot hit which wall "
        "(or which two robots collided) and where: the corridor, the light's leg or the other "
        "leg. A diagnostic of the search (docs/search.md), not one of the paper's analyses.",
    )
    options.add_genotype_argument(f)
    _out_argument(f, "failures.json, .csv and .png")
    options.add_envs_option(f)
    options.add_run_options(f, repeats=FAILURES_REPEATS)
    f.set_defaults(func=run)
    return p


def _out_argument(p: argparse.ArgumentParser, files: str) -> None:
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help=f"output folder (made if missing; required) for {files}; existing outputs are "
        "refused unless --force",
    )
    options.add_force(p)


def _single_trial_options(p: argparse.ArgumentParser, files: str) -> None:
    options.add_genotype_argument(p)
    p.add_argument(
        "--env",
        required=True,
        metavar="L|R",
        help="the environment of the trial: light in the left (L) or right (R) leg (required)",
    )
    _out_argument(p, files)
    options.add_run_options(p)
    p.add_argument(
        "--attempts",
        default=str(ATTEMPTS),
        metavar="N",
        help="trials tried for a success: P1..P12 (P1..P{4N} for a team of N), then the next "
        f"repetition (default {ATTEMPTS})",
    )
    p.add_argument(
        "--allow-failure",
        action="store_true",
        help="analyse the first trial (P1) even if it does not succeed (default: only a "
        "successful trial; the figure then says the trial failed)",
    )


def _task(args: argparse.Namespace) -> TaskConfig:
    """The analysis' trials: the postevaluation's rules of --cycles, the team and hardware
    flags, and --controller checked against GENOTYPE.json (a file unless the heuristic runs)."""
    cycles = options.option(args, "cycles", options.positive)
    return options.task_of(
        args, postevaluation_config(cycles), [args.genotype] if args.genotype else []
    )


def _single_trial(args: argparse.Namespace, analysis: str) -> jobs.Analyze:
    """analyze sound|trajectory: one trial in one environment."""
    task = _task(args)
    env = options.env(args.env)
    seed = options.option(args, "seed")
    attempts = options.option(args, "attempts", options.positive)
    extra = {"skip_cycles": options.option(args, "skip_cycles")} if analysis == "sound" else {}
    return options.make(
        jobs.Analyze,
        analysis=analysis,
        genotype=args.genotype,
        env=env,
        out=args.out,
        task=task,
        attempts=None if args.allow_failure else attempts,  # None: the first trial, whatever
        seed=seed,
        **extra,
    )


def _spec(args: argparse.Namespace) -> RunSpec:
    """The trials and workers of a run of many trials (disrupt, reassign, failures), checked."""
    return RunSpec(
        repeats=options.option(args, "repeats", options.positive),
        seed=options.option(args, "seed"),
        envs=options.envs(args.env),
        workers=options.workers(args),
        scheduler=args.scheduler,
        progress=not args.quiet,
    )


def _disrupt(args: argparse.Namespace) -> jobs.Disrupt:
    test = "iid" if args.test.lower() == "iid" else args.test  # --test IID as iid
    task, spec = _task(args), _spec(args)
    return options.make(
        jobs.Disrupt, genotype=args.genotype, test=test, levels=args.levels, out=args.out,
        task=task, spec=spec,
    )  # fmt: skip


def _reassign(args: argparse.Namespace) -> jobs.Reassign:
    task, spec = _task(args), _spec(args)
    at = options.option(args, "at", options.positive)
    if at > task.cycles:
        raise options.CliError(f"--at must be <= --cycles ({task.cycles}), not {at}")
    return options.make(
        jobs.Reassign, genotype=args.genotype, at=at, to=args.to, out=args.out, task=task,
        spec=spec,
    )  # fmt: skip


def _failures(args: argparse.Namespace) -> jobs.Failures:
    task, spec = _task(args), _spec(args)
    return options.make(jobs.Failures, genotype=args.genotype, out=args.out, task=task, spec=spec)


def job(args: argparse.Namespace) -> jobs.Analyze | jobs.Disrupt | jobs.Reassign | jobs.Failures:
    """The analysis the flags describe, every value checked (one line naming its flag)."""
    if args.analysis == "failures":
        return _failures(args)
    if args.analysis == "disrupt":
        return _disrupt(args)
    if args.analysis == "reassign":
        return _reassign(args)
    return _single_trial(args, args.analysis)


def run(args: argparse.Namespace) -> int:
    analysis = job(args)
    if isinstance(analysis, jobs.Disrupt):
        again = "run the same command again to continue"
        return options.run_job(analysis, args.force, lambda: analysis.interrupted(again))
    return options.run_job(analysis, args.force)

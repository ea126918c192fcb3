"""`swarmjoco evaluate`: one genotype's fitness on a set of trials, printed as JSON."""

from __future__ import annotations

import argparse
import json
import sys

from swarmjoco.commands import options
from swarmjoco.commands.options import CliError
from swarmjoco.controllers import heuristic
from swarmjoco.controllers.ctrnn import load_genotype
from swarmjoco.evaluation import (
    evaluate_genotype,
    human_summary,
    read_recorded_seeds,
    recorded_config,
    recorded_trials,
)
from swarmjoco.task import TaskConfig, preset

DESCRIPTION = """\
Run GENOTYPE.json on evolution's trials (random starts, evolution's end rules; docs/model.md,
Task) and print each trial's fitness (cm), its parts, its end cause and the mean as JSON on
stdout, and a short summary (mean, per environment, end causes) on stderr.

The trials are drawn from --seed, so they are not the ones a genotype met in evolution: a
best.json's "fitness" is its score on the 12 trials of one generation. --seeds-from best.json
reruns exactly those trials under the run's recorded task rules and prints exactly that
fitness."""


def register(sub: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        sub, "evaluate", "evaluate a genotype file on evolution's trials", DESCRIPTION, raw=True
    )
    options.add_genotype_argument(p)
    p.add_argument(
        "--seeds-from",
        metavar="FILE",
        help='rerun the trials whose seeds FILE records ("trial_seeds" of a best.json: one '
        "generation's 12 seeds, the first half in Env. L), with the cycles, noise and fitness "
        'rules of its "config" -> "task"; excludes --trials, --seed, --env, --start '
        "(default: fresh trials from --seed)",
    )
    p.add_argument(
        "--trials",
        default=None,
        metavar="N",
        help="number of trials (default 12, as in evolution)",
    )
    p.add_argument(
        "--seed",
        default=None,
        metavar="N",
        help="seed the trial seeds are drawn from (default 0)",
    )
    p.add_argument(
        "--env",
        default=None,
        choices=("L", "R", "both"),
        help="environment: L, R, or both (the first half of the trials in L; default both)",
    )
    p.add_argument(
        "--cycles",
        default=None,
        metavar="N",
        help=f"most control cycles of 0.1 s per trial (default {options.cycles_default()}, or the "
        "recorded run's with --seeds-from)",
    )
    p.add_argument(
        "--noise",
        default=None,
        metavar="on|off",
        help="10%% uniform noise on readings, wheel speeds and displacement (default on, or "
        "the recorded run's with --seeds-from)",
    )
    p.add_argument(
        "--start",
        default=None,
        metavar="P1..P12|random",
        help="start positions: a postevaluation start P1..P12 or random ones (default random)",
    )
    options.add_team_options(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    cycles = None if args.cycles is None else options.option(args, "cycles", options.positive)
    noise = None if args.noise is None else options.on_off(args.noise)
    team = options.world_values(args)
    name = options.controller(args, [args.genotype] if args.genotype else [])
    if name == "heuristic" and args.seeds_from is not None:
        raise CliError("--seeds-from reruns an evolved genotype's trials: not with --controller")
    if name != "ctrnn":
        team["controller"] = name
    if name == "ctrnn":
        genes, meta = load_genotype(args.genotype)
    else:
        genes, meta = heuristic.default_params(), {}
    label = args.genotype or f"the {name} controller"
    if args.seeds_from is not None:
        if team:
            raise CliError("--seeds-from reruns the recorded run's team: drop --team etc.")
        clash = [f"--{n}" for n in ("trials", "seed", "env", "start") if getattr(args, n)]
        if clash:
            raise CliError(f"--seeds-from fixes the trials: drop {', '.join(clash)}")
        recorded = read_recorded_seeds(args.seeds_from)
        config = recorded_config(recorded, cycles=cycles, noise=noise)
        summary = evaluate_genotype(genes, config=config, trials=recorded_trials(recorded))
        summary["seeds_from"] = recorded.path
        summary["recorded_fitness"] = recorded.fitness
    else:
        n_trials = 12 if args.trials is None else options.option(args, "trials", options.positive)
        seed = 0 if args.seed is None else options.option(args, "seed")
        env = "both" if args.env is None else args.env
        n_starts = TaskConfig(**team).layout.n_starts
        start = options.start("random" if args.start is None else args.start, n_starts=n_starts)
        changes = {"cycles": cycles, "noise": noise, **team}
        config = preset("evolution", **{k: v for k, v in changes.items() if v is not None})
        summary = evaluate_genotype(
            genes, n_trials=n_trials, seed=seed, env=env, config=config, start=start
        )
        recorded = None
    summary["genotype"] = args.genotype
    if name != "ctrnn":
        summary["controller"] = name
    print(json.dumps(summary, indent=1))
    lines = human_summary(summary, label)
    lines += _recorded_note(summary, meta, recorded, label)
    print("\n".join(lines), file=sys.stderr)
    return 0


def _recorded_note(summary: dict, meta: dict, recorded, genotype: str) -> list[str]:
    """How the mean compares with the fitness the genotype file records."""
    if recorded is not None:
        if recorded.fitness is None:
            return [f"  {recorded.path} records no fitness to compare with"]
        gen = "" if recorded.generation is None else f" (generation {recorded.generation})"
        if summary["mean_fitness"] == recorded.fitness:
            return [f"  reproduces the recorded fitness {recorded.fitness:.2f} cm{gen} exactly"]
        return [
            f"  differs from the recorded fitness {recorded.fitness!r} cm{gen}: other cycles, "
            "noise or code version than the run's?"
        ]
    fitness = meta.get("fitness")
    if isinstance(fitness, int | float) and "trial_seeds" in meta:
        return [
            f"  {genotype} records {fitness:.2f} cm on its generation's own 12 trials; "
            f"--seeds-from {genotype} reruns those"
        ]
    return []

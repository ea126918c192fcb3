"""`swarmjoco evaluate`: one genotype's fitness on a set of trials, printed as JSON."""

from __future__ import annotations

import argparse
import json

from swarmjoco import task as tk
from swarmjoco.commands.record import on_off
from swarmjoco.controller import load_genotype
from swarmjoco.evaluation import evaluate_genotype


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate",
        help="evaluate a genotype file on evolution's trials",
        description="Run GENOTYPE.json on --trials trials (random starts; with --env both, "
        "half in Env. L, half in Env. R) and print each trial's fitness (cm), its parts, "
        "its end cause and the mean, as JSON.",
    )
    p.add_argument("genotype", help="genotype JSON file")
    p.add_argument("--trials", type=int, default=12)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env", choices=("L", "R", "both"), default="both")
    p.add_argument("--cycles", type=int, default=4000)
    p.add_argument("--noise", type=on_off, default=True, metavar="on|off")
    p.add_argument("--start", default="random", help="P1..P12 or random (default)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    genes, _ = load_genotype(args.genotype)
    config = tk.TaskConfig(cycles=args.cycles, noise=args.noise)
    summary = evaluate_genotype(
        genes,
        n_trials=args.trials,
        seed=args.seed,
        env=args.env,
        config=config,
        start=tk.parse_start(args.start),
    )
    summary["genotype"] = args.genotype
    print(json.dumps(summary, indent=1))
    return 0

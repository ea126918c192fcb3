"""`swarmjoco evolve`: run or resume the paper's GA (or CMA-ES) into an output folder."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

DESCRIPTION = """\
Evolve the shared CTRNN with the paper's GA (SPEC sec. 5): population 80, elitism 3, roulette
selection, one-point crossover p 0.3, Gaussian mutation sigma 0.1 per gene p 0.15, 12 trials per
genotype and generation. Run k (seed SEED+k) is written to OUT/run-XX/: evolution.jsonl,
best.json, fitness.png and checkpoint.npz; with --runs > 1, OUT/fitness.png shows every run.
Running the same command again resumes from the checkpoints (a larger --generations extends the
runs). With no stopping flag a run stops after 3 generations: a short demonstration."""

EPILOG = """\
--config FILE.toml may set every parameter: top-level keys algorithm, population, trials,
elitism, crossover, mutation_sigma, mutation_indpb, cmaes_sigma, cmaes_penalty, seed, runs,
generations, cpu_seconds, workers, scheduler, and a [task] table (cycles, noise, noise_mode,
dispersal, early_end). Flags override the file."""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "evolve",
        help="evolve controllers (resumable)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=Path("runs/evolve"),
        help="output folder (default: %(default)s)",
    )
    p.add_argument(
        "--generations", type=int, metavar="N", help="generations per run (total, not additional)"
    )
    p.add_argument(
        "--cpu-seconds",
        type=float,
        metavar="S",
        help="evaluation CPU seconds per run (the paper: 86400)",
    )
    p.add_argument(
        "--seed", type=int, metavar="N", help="seed of run 0; run k uses SEED+k (default 0)"
    )
    p.add_argument("--runs", type=int, metavar="K", help="independent runs (default 1)")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="evaluate on a Dask cluster (e.g. tcp://host:8786), or 'local' for a "
        "LocalCluster of --workers processes",
    )
    p.add_argument("--config", type=Path, metavar="FILE.toml", help="parameters file")
    p.add_argument(
        "--algorithm", choices=("ga", "cmaes"), help="ga (the paper's, default) or cmaes"
    )
    p.add_argument(
        "--population", type=int, metavar="N", help="genotypes per generation (default 80)"
    )
    p.add_argument(
        "--cycles", type=int, metavar="N", help="control cycles per trial (default 4000 = 400 s)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


_SETTING_FLAGS = (
    "generations",
    "cpu_seconds",
    "seed",
    "runs",
    "workers",
    "scheduler",
    "algorithm",
    "population",
    "cycles",
)


def command_line(args: argparse.Namespace) -> str:
    """The command, rebuilt from the parsed arguments (recorded in best.json)."""
    words = ["swarmjoco", "evolve", "--out", str(args.out)]
    if args.config is not None:
        words += ["--config", str(args.config)]
    for name in _SETTING_FLAGS:
        value = getattr(args, name)
        if value is not None:
            words += [f"--{name.replace('_', '-')}", str(value)]
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    from swarmjoco import evolution as evo

    settings = evo.build_settings(args.config, {k: getattr(args, k) for k in _SETTING_FLAGS})
    command = command_line(args)
    folders = evo.prepare(args.out, settings, command)  # refuses a bad folder before any work
    with evo.evaluation_map(settings.workers, settings.scheduler) as map_fn:
        results = evo.evolve(
            args.out,
            settings,
            map=map_fn,
            command=command,
            progress=not args.quiet,
            folders=folders,
        )
    for r in results:
        best = (
            f"best {r.best_fitness:.2f} at generation {r.best_generation}"
            if r.generations
            else "no generation yet"
        )
        why = {
            "generations": "reached --generations",
            "cpu_seconds": "reached --cpu-seconds",
        }.get(r.stopped, r.stopped)
        print(f"{r.directory}: {r.generations} generations ({why}), {best}")
    print(f"outputs: {', '.join(evo.OUR_FILES)} in each of the folders above")
    if settings.runs > 1:
        print(f"all runs: {Path(args.out) / evo.PLOT}")
    return 0

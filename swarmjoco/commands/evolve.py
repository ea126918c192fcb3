"""`swarmjoco evolve`: run or resume an evolution (the paper's GA, CMA-ES, OpenAI-ES, CMA-MAE or
NSGA-II)."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from swarmjoco import jobs
from swarmjoco.argv import error_line, flag_name
from swarmjoco.commands import options
from swarmjoco.geometry import CONTROL_DT
from swarmjoco.task import POSTEVALUATION_CYCLES

# swarmjoco.evolution.ALGORITHMS, without importing it
ALGORITHMS = ("ga", "cmaes", "openai-es", "cma-mae", "nsga2")

DESCRIPTION = """\
Evolve the shared CTRNN. --algorithm ga is the paper's (sec. 7): population 80, elitism 3,
roulette selection, one-point crossover p 0.3, Gaussian mutation sigma 0.1 per gene p 0.15;
cmaes is pycma's CMA-ES (population 17, genes bounded to [0, 1], IPOP restarts); openai-es is
OpenAI-ES (20 antithetic pairs, centred ranks, Adam); cma-mae is CMA-MAE on pyribs (5 CMA-ES
emitters of 16 on a grid archive of turn contingency x mean emitted eta, 16 re-evaluations of
elites and challengers per generation); nsga2 is NSGA-II (DEAP's selNSGA2, 40 parents + 40
offspring by the GA's operators) on Env. L fitness, Env. R fitness and behavioural diversity -
docs/search.md. Every genotype meets 12 trials per generation (6 in Env. L, 6 in Env. R).
Every 900 evaluation CPU-seconds (nominal) and at the end, the run's candidates are validated
on P1-P12 x 4 per environment (10,000 cycles, strict rule) and the best is kept as
champion.json. Run k (seed SEED+k) is written to OUT/run-XX/: evolution.jsonl, best.json,
champion.json, fitness.png (and archive.png for cma-mae) and checkpoint.npz; with --runs > 1,
OUT/fitness.png shows every run. Running the same command again resumes from the checkpoints (a
larger --generations extends the runs). With no stopping flag a run stops after 3 generations:
a short demonstration."""

EPILOG = f"""\
--config FILE.toml may set every parameter: top-level keys algorithm, population, trials,
fitness_over_envs (mean, the paper's: a genotype's fitness is the mean of its trials; worse: the
lower of its Env. L and Env. R means, a search setting, docs/search.md), initial_genotype (a
genotype file, relative to the config file's folder: where the search starts), symmetry (none,
the paper's, or mirror: only mirror-symmetric genotypes, 46 free genes, docs/search.md);
elitism, crossover, mutation_sigma, mutation_indpb (ga); cmaes_sigma, cmaes_diagonal,
cmaes_restarts (none|ipop|bipop), cmaes_stagnation, cmaes_max_restarts (cmaes); es_sigma,
es_learning_rate, es_weight_decay (openai-es); mae_measures (two of turn_contingency,
eta_emitted, eta_IR, eta_AL, cohesive_share, al_ahead), mae_bins, mae_emitters, mae_sigma,
mae_learning_rate, mae_resamples, mae_max_evaluations (cma-mae); crossover, mutation_sigma,
mutation_indpb, nsga2_k, nsga2_archive_add, nsga2_archive_size (nsga2); validation_interval,
validation_repeats, validation_cycles; seed, runs, generations, cpu_seconds, workers, scheduler;
and a [task] table of the trial's {options.task_groups_text()} (docs/model.md, Task
configuration). Flags override the file."""
EPILOG = textwrap.fill(" ".join(EPILOG.split()), 96)  # one paragraph, the [task] keys included


def register(subparsers: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        subparsers, "evolve", "evolve controllers (resumable)", DESCRIPTION, raw=True, epilog=EPILOG
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=None,
        help="output folder (default: runs/evolve; with --recipe runs/recipe/NAME-sSEED)",
    )
    p.add_argument(
        "--recipe",
        metavar="NAME|FILE.toml",
        help="run a search recipe instead: stages of evolution and the rules between them, from "
        "a random start to a group at the goal or to --cpu-hours, its group's figures from a "
        "postevaluation seed that no rule reads (docs/search.md, Search recipes); the package "
        "has 'goal'; takes only --out, --seed, --cpu-hours, --workers and --quiet (default: "
        "none, one evolution of the flags' settings)",
    )
    p.add_argument(
        "--cpu-hours",
        type=float,
        metavar="H",
        help="a recipe run's budget: nominal CPU-hours of evaluation, validation and "
        "postevaluation (default: the recipe's, 12 for goal)",
    )
    p.add_argument(
        "--generations",
        type=int,
        metavar="N",
        help="generations per run, in total (not additional); default: 3 when no --cpu-seconds",
    )
    p.add_argument(
        "--cpu-seconds",
        type=float,
        metavar="S",
        help="evaluation CPU seconds per run (the paper: 86400; default: no limit)",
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
        "LocalCluster of --workers processes (default: local worker processes, no Dask)",
    )
    p.add_argument(
        "--config", type=Path, metavar="FILE.toml", help="parameters file (default: none)"
    )
    p.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        help="ga (the paper's, default), cmaes (pycma), openai-es, cma-mae (pyribs: quality "
        "diversity over behaviour descriptors) or nsga2 (DEAP: Env. L, Env. R fitness and "
        "behavioural diversity)",
    )
    p.add_argument(
        "--population",
        type=int,
        metavar="N",
        help="genotypes per generation (default: ga 80, cmaes 17 (15 with --symmetry mirror), "
        "openai-es 40, cma-mae 80 from its emitters (plus mae_resamples), nsga2 80: 40 parents "
        "and 40 offspring)",
    )
    p.add_argument(
        "--cycles",
        type=int,
        metavar="N",
        help=f"control cycles per trial (default {options.cycles_default()})",
    )
    p.add_argument(
        "--validation-interval",
        type=float,
        metavar="S",
        help="nominal evaluation CPU-seconds between champion validations; 0: no validation "
        "(default 900)",
    )
    p.add_argument(
        "--validation-repeats",
        type=int,
        metavar="N",
        help="validation trials: P1-P12 x N per environment (default 4)",
    )
    p.add_argument(
        "--validation-cycles",
        type=int,
        metavar="N",
        help=f"cycles per validation trial (default {POSTEVALUATION_CYCLES} = "
        f"{POSTEVALUATION_CYCLES * CONTROL_DT:,.0f} s)",
    )
    p.add_argument(
        "--initial-genotype",
        type=Path,
        metavar="FILE.json",
        help="start the search from this genotype (e.g. a champion.json): the GA's first "
        "individual and its mutants, CMA-ES's first mean, OpenAI-ES's centre, every CMA-MAE "
        "emitter's first mean, NSGA-II's first parents (default: at random)",
    )
    p.add_argument(
        "--symmetry",
        choices=("none", "mirror", "release"),
        help="the genotypes searched: none (all 84 genes, the paper's; default), mirror "
        "(only mirror-symmetric genotypes, whose Env. L and Env. R success are equal: 46 free "
        "genes) or release (all 84 genes in coordinates that separate the symmetric from the "
        "antisymmetric part, CMA-ES only, the latter's first step release_ratio times smaller; "
        "docs/search.md)",
    )
    options.add_team_options(
        p, config=True, team_note="; the genotype is the same 84 genes for any team"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    p.add_argument(
        "--live",
        action="store_true",
        help="stream the latest generation's best live to Foxglove (a WebSocket server; its "
        "first trial, Env. L, played over and over in real time; default: off)",
    )
    options.add_server_options(p, prefix="live-")
    p.set_defaults(func=run)
    return p


# the settings the flags set, in the order the command line records them (then the team and
# hardware flags, options.TASK_FLAGS)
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
    "validation_interval",
    "validation_repeats",
    "validation_cycles",
    "initial_genotype",
    "symmetry",
)


def job(args: argparse.Namespace) -> jobs.Evolve:
    """The evolution the flags describe (the team and hardware flags checked: a bad value is
    one line naming its flag)."""
    overrides = tuple((k, getattr(args, k)) for k in _SETTING_FLAGS if getattr(args, k) is not None)
    config = None if args.config is None else str(args.config)
    task = tuple(options.world_values(args).items())
    return jobs.Evolve(str(args.out), config, overrides, task, not args.quiet)


def command_line(args: argparse.Namespace) -> str:
    """The command, rebuilt from the parsed arguments (recorded in best.json)."""
    return job(args).command


def build_settings(config: Path | None, overrides: dict):
    """The run's settings; an error names the flag the user typed, or the config file."""
    from swarmjoco import evolution as evo

    try:
        return evo.build_settings(config, overrides)
    except evo.EvolutionError as exc:
        message = error_line(exc)
    if config is not None:  # the file alone: is it the file's fault?
        try:
            evo.build_settings(config, None)
        except evo.EvolutionError as exc:
            if error_line(exc) == message:
                prefix = "" if message.startswith(str(config)) else f"{config}: "
                raise options.CliError(prefix + message) from None
    given = [k for k, v in overrides.items() if v is not None]
    raise options.CliError(options.flag_message(message, given)) from None


def run_recipe(args: argparse.Namespace) -> int:
    """evolve --recipe: a recipe run (swarmjoco.evolution.recipe_run)."""
    from swarmjoco.evolution.recipe import load_recipe
    from swarmjoco.evolution.recipe_run import RecipeRun

    others = [k for k in _SETTING_FLAGS if k not in ("seed", "workers") and getattr(args, k)]
    others += [k for k in ("config", "live") if getattr(args, k)]
    if others:
        raise options.CliError(f"{flag_name(others[0])} is set by the recipe's stages, not with "
                          "--recipe")  # fmt: skip
    given = [t.flag for t in options.TASK_FLAGS if getattr(args, t.dest) is not None]
    if given:
        raise options.CliError(f"{given[0]} is set by the recipe's stages, not with --recipe")
    recipe = load_recipe(args.recipe)
    seed = 0 if args.seed is None else options.integer(args.seed, "--seed")
    workers = 1 if args.workers is None else options.positive(args.workers, "--workers")
    out = args.out if args.out is not None else Path("runs/recipe") / f"{recipe.name}-s{seed}"
    if args.cpu_hours is not None and not args.cpu_hours > 0:
        raise options.CliError(f"--cpu-hours must be > 0, not {args.cpu_hours:g}")
    run = RecipeRun(out, recipe, seed, args.cpu_hours, workers, progress=not args.quiet)
    run.check()  # a folder of another run or recipe: refused before any work
    try:
        lines = run.run()
    except KeyboardInterrupt:
        print(
            "swarmjoco evolve: interrupted; every completed generation and finished chunk of "
            f"postevaluation trials is saved. Resume with:\n  swarmjoco evolve --recipe "
            f"{args.recipe} --seed {seed} --out {out}"
            + ("" if args.cpu_hours is None else f" --cpu-hours {args.cpu_hours:g}"),
            file=sys.stderr,
        )
        return 130
    print("\n".join(lines))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.recipe is not None:
        return run_recipe(args)
    if args.cpu_hours is not None:
        raise options.CliError("--cpu-hours is a recipe run's budget (--recipe); use --cpu-seconds")
    if args.out is None:
        args.out = Path("runs/evolve")
    evolution = job(args)
    settings = build_settings(args.config, evolution.setting_overrides())  # errors: the flags
    live = (lambda s: _live_stream(args, s)) if args.live else None
    return options.run_job(evolution, False, evolution.interrupted, settings=settings, live=live)


class _BestLive:
    """evolve --live: after each generation, its best genotype's first trial (Env. L, random
    start, the run's task rules) is simulated here and streamed (swarmjoco.live)."""

    def __init__(self, server, task):
        from swarmjoco.live import EvolutionStream

        self.server, self.task = server, task
        self.stream = EvolutionStream(server)

    def observe(self, rep) -> None:
        import numpy as np

        from swarmjoco.trace import trace_trial
        from swarmjoco.trials import Trial

        record = rep.record
        genes = np.array(record["genes"], dtype=float)
        self.stream.show(trace_trial(genes, Trial(0, "L", int(record["seeds"][0])), self.task))

    def close(self) -> None:
        self.stream.close()
        self.server.close()


def _live_stream(args: argparse.Namespace, settings) -> _BestLive:
    task = settings.params.task
    server = options.open_server(args.live_host, args.live_port, "--live-port", task.layout.n)
    print(f"streaming each generation's best to Foxglove at {server.url}", file=sys.stderr)
    return _BestLive(server, task)

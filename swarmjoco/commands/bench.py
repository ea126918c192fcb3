"""`swarmjoco bench`: the engine benchmark (pipeline, MuJoCo-only limit, replay, naive loop) as
JSON; `--envs`: the environments' (swarmjoco.envs) steps per second instead."""

from __future__ import annotations

import argparse
import json
import sys

from swarmjoco.benchmarks import engine as benchmark
from swarmjoco.benchmarks import envs as envs_benchmark
from swarmjoco.commands.options import Subparsers, command_parser

DESCRIPTION = """\
Measure (a) the batched engine on all cores, (b) the MuJoCo-only limit (random wheel commands),
(r) a replay of (a)'s own physics (its start states and joint velocities, recorded once first)
and (c) a naive one-trial-at-a-time loop, on 80 genotypes x 12 trials x 4,000 cycles with early
ends disabled. (a), (b) and (r) run interleaved, a b r a b r ..., --repeats times each, and are
reported as medians with their spread; every leg is listed. Prints one JSON object. With --envs,
the environments of swarmjoco.envs instead: parallel_env one episode at a time against
batch_env(n) for each --batch n and the engine alone on the largest n, env steps per second
(docs/performance.md); only --cycles, --repeats, --seed and --quiet apply."""


def register(sub: Subparsers) -> argparse.ArgumentParser:
    p = command_parser(
        sub, "bench", "measure the engine on one paper generation's workload", DESCRIPTION
    )
    p.add_argument("--genotypes", type=int, default=80, help="genotypes (default: 80)")
    p.add_argument("--trials", type=int, default=12, help="trials per genotype (default: 12)")
    p.add_argument(
        "--cycles",
        type=int,
        default=None,
        help="cycles per trial (default: 4000; with --envs 1000)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes (default: all cores); also the MuJoCo-only leg's threads",
    )
    p.add_argument(
        "--naive-trials", type=int, default=8, help="trials of the naive loop (default: 8)"
    )
    p.add_argument(
        "--naive-cycles", type=int, default=500, help="cycles of the naive loop (default: 500)"
    )
    p.add_argument("--seed", type=int, default=0, help="workload seed (default: 0)")
    p.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="legs of (a), (b) and (r) each, interleaved a b r a b r ... (default: 3)",
    )
    p.add_argument(
        "--quiet", action="store_true", help="no progress bar on stderr (default: shown)"
    )
    p.add_argument(
        "--engine",
        choices=("kernels", "numpy"),
        default="kernels",
        help="the engine's per-cycle work in (a): its compiled kernels, whose first call per "
        "worker is timed apart (JSON 'kernels'), or its numpy path (default: kernels)",
    )
    p.add_argument(
        "--envs",
        action="store_true",
        help="benchmark the environments (parallel_env, batch_env) instead of the engine "
        "(default: the engine)",
    )
    p.add_argument(
        "--batch",
        default="16,64,256",
        metavar="N,N,...",
        help="with --envs: the batch_env sizes (default: 16,64,256)",
    )
    p.set_defaults(func=run)
    return p


def _batch_sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 1:
        raise ValueError(f"--batch must be positive integers like 16,64,256, not {text!r}")
    return sizes


def run(args: argparse.Namespace) -> int:
    if args.cycles is None:
        args.cycles = 1000 if args.envs else 4000
    for name in ("genotypes", "trials", "cycles", "naive_trials", "naive_cycles", "repeats"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise ValueError("--workers must be at least 1")
    from tqdm import tqdm

    from swarmjoco.progress import ticking

    if args.envs:
        sizes = _batch_sizes(args.batch)
        bar = tqdm(total=args.repeats * (len(sizes) + 3), desc="bench legs", unit="leg",
                   file=sys.stderr, disable=args.quiet, dynamic_ncols=True)  # fmt: skip
        try:
            with ticking(bar):
                result = envs_benchmark.benchmark(
                    batch_sizes=sizes,
                    cycles=args.cycles,
                    repeats=args.repeats,
                    seed=args.seed,
                    progress=lambda leg: (bar.set_postfix_str(f"{leg} done"), bar.update(1)),
                )
        finally:
            bar.close()
        print(json.dumps(result, indent=1))
        return 0
    legs = 3 * args.repeats + 2  # the recording, the interleaved legs, the naive loop
    bar = tqdm(total=legs, desc="bench legs", unit="leg", file=sys.stderr, disable=args.quiet,
               dynamic_ncols=True)  # fmt: skip
    try:
        with ticking(bar):
            result = benchmark.run(
                genotypes=args.genotypes,
                trials_per_genotype=args.trials,
                cycles=args.cycles,
                workers=args.workers,
                naive_trials=args.naive_trials,
                naive_cycles=args.naive_cycles,
                seed=args.seed,
                repeats=args.repeats,
                kernels=args.engine == "kernels",
                progress=lambda leg: (bar.set_postfix_str(f"{leg} done"), bar.update(1)),
            )
    finally:
        bar.close()
    print(json.dumps(result, indent=1))
    return 0

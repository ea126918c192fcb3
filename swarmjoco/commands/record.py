"""`swarmjoco record`: one trial as an MCAP file (JSON and Foxglove channels, simulated time)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swarmjoco import task as tk
from swarmjoco.cli import add_force
from swarmjoco.controller import load_genotype
from swarmjoco.io import check_output_file
from swarmjoco.scene import check_env


def add_trial_arguments(p: argparse.ArgumentParser, suffix: str, what: str) -> None:
    """The arguments that pick one trial (shared by `record` and `render`).

    Values are checked in `trial_from_args`, so that a bad one is a one-line error.
    """
    p.add_argument(
        "genotype",
        metavar="GENOTYPE.json",
        help='genotype file: {"genes": [84 numbers in [0, 1]], ...}',
    )
    p.add_argument(
        "--env",
        required=True,
        metavar="L|R",
        help="where the light is: L (-0.65, -0.60) m or R (+0.65, -0.60) m (required)",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar=f"FILE{suffix}",
        help=f"the {what} to write; its name must end in {suffix}; an existing file is "
        "refused unless --force (required)",
    )
    add_force(p)
    p.add_argument(
        "--seed", default="0", metavar="N", help="trial seed: start and noise (default 0)"
    )
    p.add_argument(
        "--start",
        default="random",
        metavar="P1..P12|random",
        help="start positions: one of the postevaluation starts P1..P12 (docs/model.md, "
        "Task) or a random start as in evolution (default random)",
    )
    p.add_argument(
        "--cycles",
        default="4000",
        metavar="N",
        help="most control cycles of 0.1 s (default 4000 = 400 s); the trial stops earlier "
        "when the group reaches the light, is lost or collides more than 4 times",
    )
    p.add_argument(
        "--noise",
        default="on",
        metavar="on|off",
        help="10%% uniform noise on readings, wheel speeds and displacement (default on)",
    )
    p.add_argument(
        "--mode",
        default="evolution",
        metavar="evolution|postevaluation",
        help="end rules: evolution's (default) or postevaluation's (the first collision ends it)",
    )


def int_arg(text: str, flag: str, low: int = 0) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"{flag} must be an integer, not {text!r}") from None
    if value < low:
        raise ValueError(f"{flag} must be >= {low}, not {value}")
    return value


def on_off(text: str, flag: str = "--noise") -> bool:
    """'on' -> True, 'off' -> False; anything else is a one-line error naming the flag."""
    if text not in ("on", "off"):
        raise ValueError(f"{flag} must be on or off, not {text!r}")
    return text == "on"


def trial_from_args(args: argparse.Namespace, suffix: str) -> dict:
    """Check the trial arguments, the output and the genotype before anything is simulated.

    The output (`args.out`, which must end in `suffix`) is checked last, so that a wrong
    argument is reported as such even when the output exists.

    Returns keyword arguments for `recording.simulate_trial` (genes, env, seed, start, config).
    """
    env = check_env(args.env)
    seed = int_arg(args.seed, "--seed")
    start = tk.parse_start(args.start)
    cycles = int_arg(args.cycles, "--cycles", low=1)
    noise = on_off(args.noise)
    if args.mode not in ("evolution", "postevaluation"):
        raise ValueError(f"--mode must be evolution or postevaluation, not {args.mode!r}")
    genes, _ = load_genotype(args.genotype)
    check_output_file(Path(args.out), suffix, force=args.force)
    from swarmjoco.recording import task_config

    config = task_config(cycles=cycles, noise=noise, mode=args.mode)
    return {"genes": genes, "env": env, "seed": seed, "start": start, "config": config}


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "record",
        help="record one trial as an MCAP file",
        description="Simulate one trial of GENOTYPE.json and write it as an MCAP file with "
        "JSON-schema channels, log time = simulated time: /state (one message per control "
        "cycle: poses, eta, every reading, input, neuron and wheel command), /trial (at the "
        "end: fitness, parts, end cause, ...), and Foxglove's foxglove.FrameTransform (/tf) "
        "and foxglove.SceneUpdate (/scene/arena, /scene/robots) for the 3D panel.",
    )
    add_trial_arguments(p, ".mcap", "MCAP recording")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    trial = trial_from_args(args, ".mcap")
    from swarmjoco.recording import simulate_trial, write_mcap

    log = simulate_trial(**trial)
    path = write_mcap(log, args.out)
    r = log.result
    print(
        f"wrote {path}: {log.n_cycles} cycles ({log.n_cycles * 0.1:.1f} s), end {r['end']}, "
        f"fitness {r['fitness']:.2f} cm, final distance {r['final_distance']:.3f} m, "
        f"success {str(r['success']).lower()}"
    )
    return 0

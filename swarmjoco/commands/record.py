"""`swarmjoco record`: one trial as an MCAP file (JSON and Foxglove channels, simulated time)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swarmjoco import task as tk
from swarmjoco.cli import CliError, add_force
from swarmjoco.commands import options as op
from swarmjoco.controller import load_genotype
from swarmjoco.io import check_output_file


def add_trial_arguments(p: argparse.ArgumentParser, suffix: str, what: str) -> None:
    """The arguments that pick one trial and its output file (shared by `record` and `render`).

    Values are checked in `trial_from_args`, so that a bad one is a one-line error.
    """
    add_genotype_and_env(p)
    p.add_argument(
        "--out",
        required=True,
        metavar=f"FILE{suffix}",
        help=f"the {what} to write; its name must end in {suffix}; an existing file is "
        "refused unless --force (required)",
    )
    add_force(p)
    add_trial_options(p)


def add_genotype_and_env(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "genotype",
        nargs="?",
        metavar="GENOTYPE.json",
        help='genotype file: {"genes": [84 numbers in [0, 1]], ...} (none with --controller '
        "heuristic)",
    )
    op.add_controller_option(p)
    p.add_argument(
        "--env",
        required=True,
        metavar="L|R",
        help="where the light is: L (-0.65, -0.60) m or R (+0.65, -0.60) m (required)",
    )


def add_trial_options(p: argparse.ArgumentParser) -> None:
    """--seed, --start, --cycles, --noise, --mode and the team options of one trial."""
    p.add_argument(
        "--seed", default="0", metavar="N", help="trial seed: start and noise (default 0)"
    )
    p.add_argument(
        "--start",
        default="random",
        metavar="P1..P12|random",
        help="start positions: one of the postevaluation starts P1..P12 (P1..P{4N} for a team "
        "of N; docs/model.md, Task) or a random start as in evolution (default random)",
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
    op.add_team_options(p)


def trial_from_args(args: argparse.Namespace, suffix: str) -> dict:
    """Check the trial arguments, the output and the genotype before anything is simulated.

    The output (`args.out`, which must end in `suffix`) is checked last, so that a wrong
    argument is reported as such even when the output exists; `suffix` "": no output file
    (`view`, `live`).

    Returns the trial's genes, the trial and its task rules with the team and hardware of
    --team, --mics, --light-angles, --ir-range (evolution's end rules by default:
    the trial stops when the group reaches the light, is lost or has collided more than four
    times, so a video shows the collisions it pays for; --mode postevaluation stops it at the
    first collision).
    """
    from swarmjoco.engine import Trial

    env = op.env(args.env)
    seed = op.option(args, "seed")
    team = op.team_changes(args)
    name = op.controller(args, [args.genotype] if args.genotype else [])
    team.update(op.controller_changes(name))
    start = op.start(args.start, n_starts=tk.TaskConfig(**team).layout.n_starts)
    cycles = op.option(args, "cycles", op.positive)
    noise = op.on_off(args.noise)
    if args.mode not in ("evolution", "postevaluation"):
        raise CliError(f"--mode must be evolution or postevaluation, not {args.mode!r}")
    genes = load_genotype(args.genotype)[0] if name == "ctrnn" else op.heuristic_params()
    if suffix:
        check_output_file(Path(args.out), suffix, force=args.force)
    config = tk.preset(args.mode, cycles=cycles, noise=noise, **team)
    return {"genes": genes, "trial": Trial(0, env, seed, start), "config": config}


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "record",
        help="record one trial as an MCAP file",
        description="Simulate one trial of GENOTYPE.json and write it as an MCAP file, log time "
        "= simulated time: /state (JSON, one message per control cycle: poses, eta heard, every "
        "reading, input, neuron and wheel command), /trial (JSON, at the end: fitness, parts, "
        "end cause, ...), and, in Foxglove's own schemas as the foxglove-sdk writes them, "
        "foxglove.FrameTransform (/tf) and foxglove.SceneUpdate (/scene/arena, /scene/robots) "
        "for the 3D panel. `swarmjoco live` streams the same channels.",
    )
    add_trial_arguments(p, ".mcap", "MCAP recording")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    trial = trial_from_args(args, ".mcap")
    from swarmjoco.recording import write_mcap
    from swarmjoco.trace import trace_trial

    log = trace_trial(**trial)
    path = write_mcap(log, args.out)
    r = log.result
    team = "" if log.layout.is_paper else f" (team {','.join(log.kinds)})"
    print(
        f"wrote {path}{team}: {log.n_cycles} cycles ({log.n_cycles * 0.1:.1f} s), end {r['end']}, "
        f"fitness {r['fitness']:.2f} cm, final distance {r['final_distance']:.3f} m, "
        f"success {str(r['success']).lower()}"
    )
    return 0

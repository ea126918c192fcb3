"""`swarmjoco view`: one trial in MuJoCo's interactive viewer, played in real time or faster."""

from __future__ import annotations

import argparse
import os
import sys

from swarmjoco.commands import options
from swarmjoco.commands.options import CliError

DESCRIPTION = """\
Simulate one trial of GENOTYPE.json and play it in MuJoCo's interactive viewer (mujoco.viewer):
0.1 s of simulated time per control cycle, at --speed times real time. Written over the view:
time, cycle, collisions, each robot's type and the eta it emits (and hears), the light readings
of the robots that carry light sensors, the group's centroid (also drawn on the floor as a
small white sphere) and its distance to the light. Keys: space pauses and resumes, the right
arrow steps one cycle (pausing first), the left arrow steps back, + and - double or halve the
speed; the mouse moves the camera (which starts framing the whole arena, at any window size).
Ctrl-C or SIGTERM closes the window (exit status 130). Needs a display (e.g. Xvfb on a machine
without one)."""


def register(sub: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        sub, "view", "watch one trial in MuJoCo's interactive viewer", DESCRIPTION, raw=True
    )
    options.add_genotype_and_env(p)
    options.add_trial_options(p)
    p.add_argument(
        "--speed",
        default="1",
        metavar="X",
        help="playback speed, in multiples of real time (default 1; at most 1000)",
    )
    p.add_argument(
        "--close-at-end",
        action="store_true",
        help="close the viewer after the last cycle (default: it stays open, paused at the end)",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    x = options.speed(args.speed)
    trial = options.trial_from_args(args)
    from swarmjoco.trace import trace_trial
    from swarmjoco.viewer import check_display, watch

    try:
        check_display()  # before the trial is simulated
    except RuntimeError as exc:
        raise CliError(f"cannot open MuJoCo's viewer: {exc}") from None

    log = trace_trial(**trial)
    r = log.result
    print(
        f"Env. {log.env}: {log.n_cycles} cycles ({log.n_cycles * 0.1:.1f} s), end {r['end']}, "
        f"fitness {r['fitness']:.2f} cm; playing at {x:g}x real time",
        flush=True,  # before the window opens, also when stdout is a pipe
    )
    status = 0
    try:
        watch(log, speed=x, close_at_end=args.close_at_end)
    except RuntimeError as exc:  # no display, or GLFW cannot start
        raise CliError(f"cannot open MuJoCo's viewer: {exc}") from None
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: watch closed the window first
        print("swarmjoco view: interrupted", file=sys.stderr)
        status = 130
    # The viewer's window is closed and nothing is left to write; MuJoCo's passive viewer (4.1,
    # under Xvfb) now and then hangs or crashes while the interpreter shuts its thread down
    # (GLFW terminated at exit under the viewer's thread), so this process ends here, after a
    # normal close and after Ctrl-C alike.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)

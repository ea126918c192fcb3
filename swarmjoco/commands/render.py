"""`swarmjoco render`: one trial as an H.264 MP4 video, rendered offscreen (no window)."""

from __future__ import annotations

import argparse

from swarmjoco import jobs
from swarmjoco.commands import options
from swarmjoco.rendering import VideoOptions

DESCRIPTION = """\
Simulate one trial of GENOTYPE.json and film it offscreen with MuJoCo (MUJOCO_GL=egl by default,
osmesa as the fallback) into an H.264 MP4 (yuv420p). One frame per control cycle (0.1 s) by
default, played at 10 frames/s: real time. The video plays FPS x EVERY / 10 times faster than
real time."""


def register(sub: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(sub, "render", "film one trial into an MP4 video", DESCRIPTION)
    options.add_trial_arguments(p, ".mp4", "H.264 MP4 video")
    p.add_argument(
        "--width", default="640", metavar="PX", help="frame width in pixels, even (default 640)"
    )
    p.add_argument(
        "--height", default="480", metavar="PX", help="frame height in pixels, even (default 480)"
    )
    p.add_argument(
        "--fps", default="10", metavar="FPS", help="playback frames per second (default 10)"
    )
    p.add_argument(
        "--every",
        default="1",
        metavar="N",
        help="one frame per N control cycles (default 1: every cycle)",
    )
    p.add_argument(
        "--camera",
        default="top",
        metavar="top|follow",
        help="top: the whole arena from above (default); follow: tracks the group centroid",
    )
    p.add_argument(
        "--samples",
        default="0",
        metavar="N",
        help="anti-aliasing samples (default 0; 4 is ~4x slower)",
    )
    p.set_defaults(func=run)
    return p


def job(args: argparse.Namespace) -> jobs.Film:
    """The video the flags describe, every value checked (one line naming its flag)."""
    video = options.make(
        VideoOptions,
        width=options.option(args, "width", options.positive),
        height=options.option(args, "height", options.positive),
        fps=options.option(args, "fps", options.number),
        every=options.option(args, "every", options.positive),
        camera=args.camera,
        samples=options.option(args, "samples"),
    )  # checked before anything is simulated
    return options.make(jobs.Film, command="render", out=args.out, **options.trial_values(args),
                        video=video, progress=True)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    return options.run_job(job(args), args.force)

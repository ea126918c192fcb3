"""`swarmjoco render`: one trial as an H.264 MP4 video, rendered offscreen (no window)."""

from __future__ import annotations

import argparse
import sys

from swarmjoco.commands import options as op
from swarmjoco.commands.record import add_trial_arguments, trial_from_args


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "render",
        help="film one trial into an MP4 video",
        description="Simulate one trial of GENOTYPE.json and film it offscreen with MuJoCo "
        "(MUJOCO_GL=egl by default, osmesa as the fallback) into an H.264 MP4 (yuv420p). "
        "One frame per control cycle (0.1 s) by default, played at 10 frames/s: real time. "
        "The video plays FPS x EVERY / 10 times faster than real time.",
    )
    add_trial_arguments(p, ".mp4", "H.264 MP4 video")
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


def run(args: argparse.Namespace) -> int:
    from swarmjoco.rendering import VideoOptions, render_video

    options = VideoOptions(
        width=op.option(args, "width", op.positive),
        height=op.option(args, "height", op.positive),
        fps=op.option(args, "fps", op.number),
        every=op.option(args, "every", op.positive),
        camera=args.camera,
        samples=op.option(args, "samples"),
    )
    trial = trial_from_args(args, ".mp4")
    from swarmjoco.trace import trace_trial

    log = trace_trial(**trial)
    progress = None
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(options.frame_rows(log.n_cycles)), unit="frame", leave=False)
        progress = bar.update
    try:
        n = render_video(log, args.out, options, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    r = log.result
    team = "" if log.layout.is_paper else f" (team {','.join(log.kinds)})"
    print(
        f"wrote {args.out}{team}: {n} frames {options.width}x{options.height} at "
        f"{options.fps:g} fps ({options.speed:g}x real time); trial: {log.n_cycles} cycles, "
        f"end {r['end']}, fitness {r['fitness']:.2f} cm"
    )
    return 0

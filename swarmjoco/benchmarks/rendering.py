"""The cost of rendering (scripts/bench_render.py, docs/performance.md): frames drawn and encoded
per second on a short trial, extrapolated to a whole trial's video."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from swarmjoco.geometry import CONTROL_DT
from swarmjoco.rendering import TrialRenderer, VideoOptions, current_backend, encode_frames
from swarmjoco.task import TaskConfig
from swarmjoco.trace import trace_trial
from swarmjoco.trials import Trial


def benchmark(
    frames: int = 100,
    width: int = 640,
    height: int = 480,
    camera: str = "top",
    samples: int = 0,
    trial_seconds: float = 400.0,
) -> dict:
    """Measure rendering on a short trial and extrapolate to a `trial_seconds` trial.

    Simulates `frames` cycles (early ends off), then times (a) drawing the frames alone and
    (b) drawing, printing the text and encoding them into an MP4 (a temporary file), and
    extrapolates the whole job (simulation + rendering + encoding) at one frame per cycle.
    """
    options = VideoOptions(width=width, height=height, camera=camera, samples=samples)
    genes = np.random.default_rng(9).uniform(size=84)
    config = TaskConfig(cycles=int(frames), noise=True, early_end=False)
    t0 = time.perf_counter()
    log = trace_trial(genes, Trial(0, "L", 1), config)
    sim_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        renderer = TrialRenderer("L", options)
        setup_s = time.perf_counter() - t0
        with renderer:
            renderer.frame(log.pose[0], log.eta_heard[0])  # warm-up: first-frame shader compilation
            t0 = time.perf_counter()
            for k in range(log.n_cycles):
                renderer.frame(log.pose[k], log.eta_heard[k])
            draw_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            n = encode_frames(log, Path(tmp) / "bench.mp4", options, renderer)
            video_s = time.perf_counter() - t0
    cycles = round(trial_seconds / CONTROL_DT)
    per_frame = video_s / n
    return {
        "backend": current_backend(),
        "width": width,
        "height": height,
        "camera": camera,
        "samples": samples,
        "frames_measured": n,
        "draw_frames_per_s": n / draw_s,
        "video_frames_per_s": n / video_s,  # draw + text + H.264 encoding
        "simulation_s_per_cycle": sim_s / log.n_cycles,
        "renderer_setup_s": setup_s,
        "trial_seconds": trial_seconds,
        "trial_frames": cycles,
        "trial_render_s_estimate": setup_s + cycles * (per_frame + sim_s / log.n_cycles),
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
    }

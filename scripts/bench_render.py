"""Print rendering frames/s (640x480 by default) and the time to film a 400 s trial, as JSON.

Usage: python scripts/bench_render.py [--frames N] [--width W --height H] [--camera top|follow]
"""

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from swarmjoco.benchmarks.rendering import benchmark  # noqa: E402 - after MUJOCO_GL is set

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default="top", choices=("top", "follow"))
    p.add_argument("--samples", type=int, default=0)
    a = p.parse_args()
    result = benchmark(a.frames, a.width, a.height, a.camera, a.samples)
    print(json.dumps(result, indent=1))

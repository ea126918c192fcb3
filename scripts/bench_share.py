"""Where one worker's time goes: the engine's MuJoCo calls vs its Python, a replay of the same
physics without Python, and the MuJoCo-only leg of `swarmjoco bench` (issue 9).

python scripts/bench_share.py [--trials 480] [--cycles 1000] [--repeats 3]
"""

import argparse
import json

from swarmjoco.benchmarks.engine import physics_share

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--trials", type=int, default=480)
    p.add_argument("--cycles", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args()
    out = physics_share(a.trials, a.cycles, a.repeats)
    print(json.dumps(out, indent=1))

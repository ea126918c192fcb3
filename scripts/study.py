"""Continue a plan of evolution runs (docs/search.md): `python scripts/study.py --hours 2`.

Runs are resumable: each call goes on where the last one stopped. Commit the plan folder's small
files (logs, champions, checkpoints) after each sitting.
"""

import argparse
import sys

from swarmjoco.evolution.params import EvolutionError
from swarmjoco.evolution.plan import run_plan

parser = argparse.ArgumentParser(description=__doc__, allow_abbrev=False)
parser.add_argument(
    "--plan", default="results/search/plan.toml", help="plan file (default %(default)s)"
)
parser.add_argument("--hours", type=float, required=True, help="wall hours to work this sitting")
parser.add_argument("--jobs", type=int, default=2, help="runs at a time, 1 core each (default 2)")
args = parser.parse_args()
try:
    run_plan(args.plan, args.hours, args.jobs, echo=lambda m: print(m, flush=True))
except EvolutionError as exc:
    sys.exit(f"study: error: {exc}")

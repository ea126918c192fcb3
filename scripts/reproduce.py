"""The paper's sec. 8 analyses of one evolved group, resumable (docs/results.md).

    python scripts/reproduce.py results/campaign/NAME/run-00/champion.json \
        --out results/reproduction/NAME

is `swarmjoco reproduce` under this script's name: it runs the postevaluation twice (seeds 0
and 1), trajectories, the sound analysis, tests A, B and IID, and films and records one
successful trial per environment. Steps already done are skipped; the equivalent command line
of every job run is appended to DIR/commands.sh. See swarmjoco/reproduction.py.

    python scripts/reproduce.py results/campaign/plan.toml --out results/reproduction

does it for a plan's groups: Fig. 4 of every run, each run's champion postevaluated, Fig. 6
and Table 1 of them all, and every step for the best group (swarmjoco/plan_reproduction.py).
"""

import sys

from swarmjoco.commands.reproduce import script

if __name__ == "__main__":
    sys.exit(script(sys.argv[1:], "reproduce.py", __doc__))

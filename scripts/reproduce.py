"""The paper's sec. 8 analyses of one evolved group, resumable (docs/results.md).

    python scripts/reproduce.py results/campaign/NAME/run-00/champion.json \
        --out results/reproduction/NAME

runs the postevaluation twice (seeds 0 and 1), trajectories, the sound analysis, tests A, B and
IID, and films and records one successful trial per environment. Steps already done are
skipped; every command run is appended to DIR/commands.sh. See swarmjoco/reproduction.py.
"""

import sys

from swarmjoco.reproduction import main

sys.exit(main(sys.argv[1:]))

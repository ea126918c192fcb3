"""Continue the reproduction campaign (docs/results.md): `python scripts/campaign.py --hours 2`.

The campaign is the plan results/campaign/plan.toml: runs with the settings the search study
chose, each until its champion passes the full postevaluation at the goal (>= 90% in both
environments) or its CPU budget is spent, and the paper's GA as baseline. It works through its
runs in turn, checkpoints every generation and resumes where it stopped; commit the plan
folder's small files (logs, champions, checkpoints, postevaluations) after each sitting.
"""

import sys

from swarmjoco.evolution.plan import main

sys.exit(main(sys.argv[1:], "results/campaign/plan.toml", __doc__))

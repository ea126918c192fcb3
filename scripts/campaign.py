"""Continue the reproduction campaign (docs/results.md): `python scripts/campaign.py --hours 2`.

The campaign is the plan results/campaign/plan.toml: runs with the settings the search study
chose, each until its champion passes the full postevaluation at the goal (>= 90% in both
environments) or its CPU budget is spent, and the paper's GA as baseline. It is `swarmjoco
study` under this script's name: it works through its runs, checkpoints every generation and
resumes where it stopped; commit the plan folder's small files (logs, champions, checkpoints,
postevaluations) after each sitting.
"""

import sys

from swarmjoco.commands.study import script

if __name__ == "__main__":  # worker processes are spawned: they import this file, not run it
    sys.exit(script(sys.argv[1:], "results/campaign/plan.toml", __doc__, "campaign.py"))

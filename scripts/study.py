"""Continue the search study (docs/search.md): `python scripts/study.py --hours 2`.

The study is the plan results/search/plan.toml. Runs are resumable: each call goes on where the
last one stopped. Commit the plan folder's small files (logs, champions, checkpoints) after each
sitting.
"""

import sys

from swarmjoco.evolution.plan import main

sys.exit(main(sys.argv[1:], "results/search/plan.toml", __doc__))

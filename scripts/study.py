"""Continue the search study (docs/search.md): `python scripts/study.py --hours 2`.

The study is the plan results/search/plan.toml (another with --plan): `swarmjoco study` under
this script's name. Runs are resumable: each call goes on where the last one stopped. Commit
the plan folder's small files (logs, champions, checkpoints) after each sitting.
"""

import sys

from swarmjoco.commands.study import script

if __name__ == "__main__":  # worker processes are spawned: they import this file, not run it
    sys.exit(script(sys.argv[1:], "results/search/plan.toml", __doc__, "study.py"))

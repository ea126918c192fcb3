"""The paper's evolution (sec. 7): 10 runs of 86,400 CPU seconds each, resumable.

    python scripts/evolve.py --out runs/paper [--workers N | --scheduler ADDRESS] [any evolve flag]

It is `swarmjoco evolve --runs 10 --cpu-seconds 86400` (population 80, 12 trials of 4,000 cycles);
later flags override these. Rerun the same command to resume after a stop.
"""

from __future__ import annotations

import sys

from swarmjoco.cli import main

PAPER = ["evolve", "--out", "runs/paper", "--runs", "10", "--cpu-seconds", "86400"]

if __name__ == "__main__":
    sys.exit(main([*PAPER, *sys.argv[1:]]))

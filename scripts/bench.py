"""Run the engine benchmark (same as `swarmjoco bench`); arguments are passed through."""

import sys

from swarmjoco.cli import main

sys.exit(main(["bench", *sys.argv[1:]]))

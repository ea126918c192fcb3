"""Run the engine benchmark (same as `swarmjoco bench`); arguments are passed through."""

import sys

from swarmjoco.cli import main

if __name__ == "__main__":  # worker processes import this script again
    sys.exit(main(["bench", *sys.argv[1:]]))

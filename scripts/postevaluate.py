"""Postevaluate genotypes (paper sec. 8.1): the same as `swarmjoco postevaluate ARGS`."""

import sys

from swarmjoco.cli import main

if __name__ == "__main__":
    sys.exit(main(["postevaluate", *sys.argv[1:]]))

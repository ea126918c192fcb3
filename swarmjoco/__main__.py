import sys

from swarmjoco.cli import main

sys.exit(main())

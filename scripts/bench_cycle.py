"""Print the cost of one control cycle of the composed scene (physics, sensors, callback)."""

import json

from swarmjoco.benchmarks.engine import cycle_cost

if __name__ == "__main__":
    print(json.dumps(cycle_cost(), indent=1))

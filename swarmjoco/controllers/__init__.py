"""The robots' controllers and their one registry (docs/model.md, Controllers).

A controller follows one protocol (`protocol.Controller`): sensory inputs in, wheel speeds and
eta out, once per cycle. Two are registered, by the names `TaskConfig.controller` takes:

- "ctrnn": the paper's 14-neuron CTRNN (`ctrnn`: the network, its genotype of 84 genes and
  genotype files), the state its cell potentials; the compiled kernels run this one only;
- "heuristic": a hand-written baseline of a few rules on each robot's own readings and memory
  (`heuristic`), its parameters the numbers of those rules (`heuristic.default_params()`).

`EXTERNAL` stands for no controller: `engine.Engine.start` takes the commands from outside.
"""

from __future__ import annotations

from swarmjoco.controllers.ctrnn import CTRNN
from swarmjoco.controllers.heuristic import Heuristic
from swarmjoco.controllers.protocol import Controller, External

CONTROLLERS: dict[str, Controller] = {"ctrnn": CTRNN(), "heuristic": Heuristic()}
NAMES = tuple(CONTROLLERS)
EXTERNAL = External()


def get(name: str) -> Controller:
    """The registered controller `name` (one of NAMES: "ctrnn", "heuristic")."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"controller must be one of {', '.join(NAMES)}, not {name!r}") from None

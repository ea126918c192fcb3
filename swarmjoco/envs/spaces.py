"""The agents' observation and action spaces, and their maps to the engine's arrays (docs/model.md,
Environment).

A robot observes what the controller protocol hands it each cycle (docs/model.md, Controllers),
after noise, in the model's units (readings in [0, 1]): an R_IR its four IR groups and its two
microphones, the network inputs N1..N6 as they are; an R_AL its two light sensors and its two
microphones, the four distinct values of its N1..N6 (N1 = N2 = AL1, N3 = N4 = AL2). A robot acts
with its two wheel speeds (m/s, within +-0.065) and the eta its loudspeaker emits, in [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from swarmjoco import geometry
from swarmjoco.team import Layout

# What each value of an observation is, by the robot's type (docs/model.md, Sensors)
OBSERVATION_NAMES = {
    "IR": (
        "N1 = mean(IR0..2), front-left",
        "N2 = mean(IR4..6), rear-left",
        "N3 = mean(IR8..10), rear-right",
        "N4 = mean(IR12..14), front-right",
        "N5 = S2, right microphone",
        "N6 = S1, left microphone",
    ),
    "AL": (
        "AL1, left light sensor (N1 = N2)",
        "AL2, right light sensor (N3 = N4)",
        "N5 = S2, right microphone",
        "N6 = S1, left microphone",
    ),
}
# where an observation's values sit among the network inputs N1..N6, and the inputs made of it
INPUT_COLUMNS = {"IR": (0, 1, 2, 3, 4, 5), "AL": (0, 2, 4, 5)}
OBSERVATION_COLUMNS = {"IR": (0, 1, 2, 3, 4, 5), "AL": (0, 0, 1, 1, 2, 3)}
ACTION_NAMES = ("left wheel speed (m/s)", "right wheel speed (m/s)", "eta emitted")
# The global state (for centralised critics): per robot x, y (m), heading (rad, in [-pi, pi]) and
# the eta its loudspeaker sounds; robot centres stay inside the arena's free space
STATE_NAMES = ("x", "y", "heading", "eta heard")
STATE_LOW = np.array([-geometry.CORRIDOR_X, geometry.LEG_END_Y, -np.pi, 0.0])
STATE_HIGH = np.array([geometry.CORRIDOR_X, geometry.CORRIDOR_Y, np.pi, 1.0])
ACTION_LOW = np.array([-geometry.MAX_WHEEL_SPEED, -geometry.MAX_WHEEL_SPEED, 0.0])
ACTION_HIGH = np.array([geometry.MAX_WHEEL_SPEED, geometry.MAX_WHEEL_SPEED, 1.0])


def observation_kinds(layout: Layout) -> tuple[str, ...]:
    """The observation of each robot: "AL" for a robot that is R_AL all the trial, else "IR".

    With a role change (docs/model.md, Teams and hardware) a robot whose type changes observes
    as an R_IR does, the six network inputs: its IR groups while it is R_IR, AL1, AL1, AL2, AL2
    while it is R_AL (an agent's space cannot change within an episode).
    """
    return tuple(
        "AL" if i in layout.al_sensing and i not in layout.ir_sensing else "IR"
        for i in range(layout.n)
    )


def observation_space(kind: str) -> spaces.Box:
    """The observation space of a robot of observation type `kind` ("IR": 6 values, "AL": 4)."""
    return spaces.Box(0.0, 1.0, shape=(len(INPUT_COLUMNS[kind]),), dtype=np.float64)


def action_space() -> spaces.Box:
    """A robot's action space: left and right wheel speeds in m/s, eta in [0, 1]."""
    return spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float64)


def state_space(n_robots: int) -> spaces.Box:
    """The global state's space: STATE_NAMES of every robot in turn, 4N values."""
    return spaces.Box(np.tile(STATE_LOW, n_robots), np.tile(STATE_HIGH, n_robots), dtype=np.float64)


def state(pose: np.ndarray, eta_heard: np.ndarray) -> np.ndarray:
    """The global state (..., 4N) of the poses (..., N, 3) and the eta heard (..., N)."""
    heading = np.arctan2(np.sin(pose[..., 2]), np.cos(pose[..., 2]))
    values = np.stack([pose[..., 0], pose[..., 1], heading, eta_heard], axis=-1)
    return values.reshape(*values.shape[:-2], -1)


def observations(inputs: np.ndarray, kinds: Sequence[str]) -> list[np.ndarray]:
    """Each robot's observation, (..., d), from the network inputs (..., N, 6); new arrays."""
    return [inputs[..., i, INPUT_COLUMNS[k]] for i, k in enumerate(kinds)]


def network_inputs(observed: Sequence[np.ndarray], kinds: Sequence[str]) -> np.ndarray:
    """The network inputs (..., N, 6) that the robots' observations (each (..., d)) come from."""
    cols = [
        np.asarray(observation, dtype=float)[..., OBSERVATION_COLUMNS[k]]
        for observation, k in zip(observed, kinds, strict=True)
    ]
    return np.stack(cols, axis=-2)


def commands(actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (..., N, 2) and eta (..., N) of actions (..., N, 3), clipped to the action
    space (the ranges every controller's outputs have, docs/model.md, Controllers)."""
    actions = np.asarray(actions, dtype=float)
    if actions.shape[-1:] != (3,):
        raise ValueError(
            f"an action is 3 numbers (v_left, v_right, eta), not shape {actions.shape}"
        )
    if not np.all(np.isfinite(actions)):
        raise ValueError("actions must be finite numbers")
    clipped = np.clip(actions, ACTION_LOW, ACTION_HIGH)
    return clipped[..., :2], clipped[..., 2]


def actions_of(wheels: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Actions (..., N, 3) of wheel speeds (..., N, 2) and eta (..., N)."""
    return np.concatenate([wheels, np.asarray(eta)[..., None]], axis=-1)

"""A hand-written baseline controller (docs/model.md, Controllers; not the paper's).

A few rules on each robot's own readings, its type and its memory: R_AL is the beacon and
spirals in on the light, the R_IR follow its sound and avoid what their IR see. Its parameters
are the numbers of those rules (HEURISTIC_PARAMS, defaults HEURISTIC_DEFAULTS); it runs where
the paper's CTRNN would, through the engine's protocol (swarmjoco.controllers.protocol).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmjoco.geometry import MAX_WHEEL_SPEED, WHEEL_SEPARATION

HEURISTIC_PARAMS = (
    "al_speed",  # m/s: R_AL's forward speed far from the light
    "al_turn",  # rad/s: R_AL's turn towards the light while the near light sensor sees it
    "al_burst",  # cycles R_AL turns away once the far light sensor sees the light
    "al_wait",  # cycles R_AL only turns, at the start, while the R_IR take their distance
    "ir_speed",  # m/s: an R_IR's top forward speed
    "follow_loudness",  # S1 + S2 at which an R_IR stops closing in on the sound
    "sound_turn",  # rad/s per unit of (S1 - S2) / (S1 + S2): an R_IR's phonotaxis
    "ir_turn",  # rad/s per unit of IR reading: turning away from what the front IR see
    "quieter",  # an R_IR turns on the spot when S1 + S2 falls below this share of its memory
)
HEURISTIC_DEFAULTS = np.array([0.04, 0.25, 10.0, 30.0, 0.06, 0.22, 1.2, 3.0, 0.85])
_P = {name: i for i, name in enumerate(HEURISTIC_PARAMS)}
MAX_TURN = 2.0 * MAX_WHEEL_SPEED / WHEEL_SEPARATION  # rad/s: 1.625, one wheel back, one on
BURST_TURN = 0.5 * MAX_TURN  # rad/s: R_AL's turn away from the light
SPIN_TURN = 0.5 * MAX_TURN  # rad/s: turning on the spot while the light or the sound is lost
MEMORY = 0.3  # weight of the new S1 + S2 in an R_IR's running memory of it
# state columns: R_AL: the side it keeps the light on (+1 left, -1 right, 0 not chosen yet),
# the cycles of its burst left and the cycles it has run; R_IR: its running memory of S1 + S2
_SIDE, _BURST, _CYCLES, _LOUD = 0, 1, 2, 3


def default_params() -> np.ndarray:
    """The heuristic's default parameters, (len(HEURISTIC_PARAMS),): a fresh copy of
    HEURISTIC_DEFAULTS, free to change."""
    return HEURISTIC_DEFAULTS.copy()


@dataclass
class HeuristicParams:
    """Decoded heuristic parameters, one row per genotype (or trial): (G, len(HEURISTIC_PARAMS))."""

    values: np.ndarray

    def take(self, index: np.ndarray) -> HeuristicParams:
        return HeuristicParams(self.values[index])

    def __getitem__(self, name: str) -> np.ndarray:
        """A parameter per row, shaped (G, 1) to broadcast over the robots."""
        return self.values[:, _P[name], None]


def wheel_speeds(v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Wheel speeds (..., 2) m/s of a forward speed v (m/s) and a turn rate omega (rad/s, CCW),
    clipped to [-0.065, 0.065] (docs/model.md, Drive: omega = (v_r - v_l) / L)."""
    half = 0.5 * WHEEL_SEPARATION * omega
    wheels = np.stack([v - half, v + half], axis=-1)
    return np.clip(wheels, -MAX_WHEEL_SPEED, MAX_WHEEL_SPEED)


class Heuristic:
    """Hand-written rules on each robot's own readings and memory (docs/model.md, Controllers).

    R_AL is the beacon: eta = 1. It keeps the light on one side (the side it first sees it on)
    at a bearing beyond the far light sensor's field: while only the near sensor sees the light
    it turns towards it at `al_turn`; when the far sensor sees it, it turns away for `al_burst`
    cycles; when neither sees it, it turns on the spot towards its side. So it approaches the
    light on a spiral rather than straight, and slows as the light grows brighter.

    The R_IR are silent (eta = 0: a robot's own emission would swamp its microphones) and
    follow the sound: they turn towards the louder microphone, close in at `ir_speed` until
    S1 + S2 reaches `follow_loudness` and back off beyond it, turn on the spot when the sound
    grew quieter than their memory of it (the source is behind), and avoid walls and each
    other with the front IR groups, which also slow them.
    """

    name = "heuristic"
    n_params = len(HEURISTIC_PARAMS)

    def decode(self, params: np.ndarray) -> HeuristicParams:
        values = np.atleast_2d(np.asarray(params, dtype=float))
        if values.shape[-1] != self.n_params:
            raise ValueError(
                f"the heuristic has {self.n_params} parameters "
                f"({', '.join(HEURISTIC_PARAMS)}), got {values.shape[-1]}"
            )
        if not np.all(np.isfinite(values)) or np.any(values < 0.0):
            raise ValueError("the heuristic's parameters must be finite numbers >= 0")
        return HeuristicParams(values)

    def initial_state(self, n_trials: int, n_robots: int) -> np.ndarray:
        return np.zeros((n_trials, n_robots, 4))

    def step(self, state, inputs, params, kinds):
        state = state.copy()
        is_al = np.array([k == "AL" for k in kinds])
        v, omega = np.zeros(inputs.shape[:-1]), np.zeros(inputs.shape[:-1])
        al_v, al_w = self._al(state, inputs, params)
        ir_v, ir_w = self._ir(state, inputs, params)
        v = np.where(is_al, al_v, ir_v)
        omega = np.where(is_al, al_w, ir_w)
        eta = np.broadcast_to(is_al.astype(float), v.shape).copy()
        return state, wheel_speeds(v, omega), eta

    @staticmethod
    def _al(state, inputs, p) -> tuple[np.ndarray, np.ndarray]:
        """R_AL's rules on AL1 (N1) and AL2 (N3); writes its side and burst into `state`."""
        al1, al2 = inputs[..., 0], inputs[..., 2]
        side = state[..., _SIDE]
        unset = side == 0.0
        side = np.where(unset & (al1 > al2), 1.0, side)
        side = np.where(unset & (al2 > al1), -1.0, side)
        near = np.where(side < 0.0, al2, al1)
        far = np.where(side < 0.0, al1, al2)
        burst = np.where(far > 0.0, p["al_burst"], state[..., _BURST])
        turning_away = burst > 0.0
        state[..., _BURST] = np.maximum(burst - 1.0, 0.0)
        state[..., _SIDE] = side
        towards = np.where(side == 0.0, 1.0, side)  # before the light is seen: turn left
        sees = near > 0.0
        # slower as the light grows brighter: 30% of al_speed at a reading of 1
        bright = np.maximum(al1, al2)
        speed = p["al_speed"] * (1.0 - 0.7 * np.clip(bright, 0.0, 1.0))
        omega = np.where(
            turning_away,
            -towards * BURST_TURN,
            np.where(sees, towards * p["al_turn"], towards * SPIN_TURN),
        )
        v = np.where(turning_away, 0.5 * speed, np.where(sees, speed, 0.0))
        state[..., _CYCLES] += 1.0
        v = np.where(state[..., _CYCLES] > p["al_wait"], v, 0.0)
        return v, omega

    @staticmethod
    def _ir(state, inputs, p) -> tuple[np.ndarray, np.ndarray]:
        """An R_IR's rules on its IR groups (N1..N4) and microphones; writes its memory."""
        front_left, rear_left, rear_right, front_right = (inputs[..., i] for i in range(4))
        s2, s1 = inputs[..., 4], inputs[..., 5]
        loud = s1 + s2
        memory = state[..., _LOUD]
        state[..., _LOUD] = np.where(memory == 0.0, loud, (1 - MEMORY) * memory + MEMORY * loud)
        heard = loud > 0.0
        balance = np.where(heard, (s1 - s2) / np.where(heard, loud, 1.0), 0.0)
        # closing in below follow_loudness (slower while the sound is to one side); above it,
        # making way: backing off from a sound ahead, turning away from one to the side
        approach = np.clip(2.0 * (1.0 - loud / p["follow_loudness"]), -1.0, 1.0)
        close = approach < 0.0
        side = np.abs(balance)
        v = p["ir_speed"] * np.where(close, -approach * (2.0 * side - 1.0), approach * (1 - side))
        omega = p["sound_turn"] * np.where(close, -balance, balance)
        behind = heard & ~close & (memory > 0.0) & (loud < p["quieter"] * memory)
        lost = ~heard
        spin = np.where(balance < 0.0, -SPIN_TURN, SPIN_TURN)
        omega = np.where(behind | lost, spin, omega)
        v = np.where(behind | lost, 0.0, v)
        # obstacles: turn away from the side that sees more (the front counts double; left when
        # even), slow down or back off from what is ahead
        ahead = np.maximum(front_left, front_right)
        away = (front_right + 0.5 * rear_right) - (front_left + 0.5 * rear_left)
        away = np.where(np.abs(away) < 0.05, ahead, away)
        omega = omega * (1.0 - ahead) + p["ir_turn"] * away
        v = np.minimum(v, p["ir_speed"] * (1.0 - 3.0 * ahead))
        # something close behind: move on
        behind_ir = np.maximum(rear_left, rear_right)
        v = np.where(behind_ir > ahead, np.maximum(v, p["ir_speed"] * behind_ir), v)
        return v, omega

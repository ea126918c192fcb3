"""Live streaming to Foxglove: a foxglove-sdk WebSocket server with the recording's channels.

`LiveServer` serves the channels of an MCAP recording (`swarmjoco.recording.TrialChannels`:
/state, /trial, /tf, /scene/arena, /scene/robots) and plays trials on them in real time or
faster, each message logged at the wall-clock time it is sent, so that Foxglove's live view
follows. `EvolutionStream` plays, over and over, the trial in which the latest generation's
best genotype scored (its first trial: Env. L), replaced after every generation.

The server listens on the loopback address (127.0.0.1) unless another address is named; anyone
who can reach that address can watch, so `exposure_warning` says so for any other.
"""

from __future__ import annotations

import ipaddress
import threading
import time

from swarmjoco import controller as ctl
from swarmjoco import geometry as g
from swarmjoco.recording import ARENA_PERIOD, TrialChannels, foxglove_sdk
from swarmjoco.trace import TrialTrace

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 8765


def is_loopback(host: str) -> bool:
    """True for an address only this machine reaches (127.0.0.0/8, ::1, localhost)."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip().strip("[]")).is_loopback
    except ValueError:
        return False


def exposure_warning(host: str, port: int) -> str | None:
    """The warning for a server bound beyond this machine, or None on loopback."""
    if is_loopback(host):
        return None
    return (
        f"warning: serving on {host}:{port}, not only on this machine: anyone who can reach "
        "this address can connect and watch, unauthenticated"
    )


class LiveServer:
    """A Foxglove WebSocket server (foxglove-sdk) with the channels of a recording.

    Args:
      host: the address to bind (default loopback only).
      port: the TCP port (default 8765, Foxglove's; 0: any free port, see `.port`).
      n_robots: the team's size (the /state schema holds it).
      sizes: the controller's state and parameter sizes (recording.controller_sizes; None: the
        CTRNN's 14 and 84).
    """

    def __init__(
        self,
        host: str = LOOPBACK,
        port: int = DEFAULT_PORT,
        n_robots: int = 3,
        sizes: tuple[int, int] | None = None,
    ):
        foxglove, _ = foxglove_sdk()
        self.context = foxglove.Context()
        self.server = foxglove.start_server(
            name="swarmjoco", host=host, port=port, context=self.context
        )
        self.host = host
        self.channels = TrialChannels(
            n_robots, self.context, *(sizes or (ctl.N_NEURONS, ctl.N_GENES))
        )

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def play(self, log: TrialTrace, speed: float = 1.0, stop: threading.Event | None = None):
        """Send `log` cycle by cycle, one cycle per 0.1 s / `speed` of wall time; the arena first
        and every ARENA_PERIOD cycles, /trial at the end. Returns False if `stop` was set."""
        t0 = time.monotonic()
        for k in range(log.n_cycles):
            due = t0 + k * g.CONTROL_DT / speed
            while True:
                left = due - time.monotonic()
                if stop is not None and stop.is_set():
                    return False
                if left <= 0:
                    break
                time.sleep(min(left, 0.05))
            self.channels.cycle(log, k, time.time_ns(), arena=k % ARENA_PERIOD == 0)
        self.channels.trial(log, time.time_ns())
        return True

    def close(self) -> None:
        self.channels.close()
        self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class EvolutionStream:
    """Evolution's current best, live: `show(log)` replaces the trial a thread keeps playing.

    The trials are simulated by the caller (evolution's observer, in the thread that evaluates:
    the engine is not shared between threads); this thread only sends messages.
    """

    def __init__(self, server: LiveServer, speed: float = 1.0):
        self.server, self.speed = server, speed
        self._log: TrialTrace | None = None
        self._new = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def show(self, log: TrialTrace) -> None:
        with self._lock:
            self._log = log
        self._new.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            if not self._new.wait(0.2):
                continue
            while not self._stop.is_set():
                with self._lock:
                    log = self._log
                self._new.clear()
                interrupt = _Either(self._stop, self._new)
                if self.server.play(log, self.speed, stop=interrupt):
                    time.sleep(1.0)  # the end stays up a moment before the replay

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5.0)


class _Either:
    """is_set() of either of two events (a new trial or the end interrupts a playback)."""

    def __init__(self, *events: threading.Event):
        self.events = events

    def is_set(self) -> bool:
        return any(e.is_set() for e in self.events)

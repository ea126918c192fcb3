"""Live streaming to Foxglove: a foxglove-sdk WebSocket server with the recording's channels.

`LiveServer` serves the channels of an MCAP recording (`swarmjoco.recording.TrialChannels`:
/state, /trial, /tf, /scene/arena, /scene/robots) and plays trials on them in real time or
faster, each message logged at the wall-clock time it is sent, so that Foxglove's live view
follows; a trial ends on its end state (the poses and C after the last cycle), then /trial.
`EvolutionStream` plays, over and over, the trial in which the latest generation's best genotype
scored (its first trial: Env. L), replaced after every generation.

A client that connects mid-trial gets the static scene at once: when it subscribes to
/scene/arena (or /trial), the server sends the arena (or the /trial message) of the trial being
played (`_Subscriptions`, the SDK's ServerListener). The SDK's Python API names a subscriber by
its client id but not by its sink, so that message goes to every client; the arena is the same
static scene each time and /trial that of the trial on show, so the others see nothing change.

Clients: the foxglove-sdk's server accepts only the WebSocket subprotocol `foxglove.sdk.v1` (it
answers HTTP 400 to a client that offers only the older `foxglove.websocket.v1`, and the SDK has
no option to accept it): today's Foxglove app connects, as do Lichtblick releases from December
2025 on (its pull request 819); older Foxglove builds and older Lichtblick do not (README).

The server listens on the loopback address (127.0.0.1) unless another address is named; anyone
who can reach that address can watch, so `exposure_warning` says so for any other.
"""

from __future__ import annotations

import ipaddress
import threading
import time

from swarmjoco.controllers import ctrnn
from swarmjoco.geometry import CONTROL_DT
from swarmjoco.recording import ARENA_PERIOD, TrialChannels, foxglove_sdk
from swarmjoco.recording_messages import ARENA_TOPIC, TRIAL_TOPIC
from swarmjoco.trace import TrialTrace

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 8765
# what the foxglove-sdk's server speaks (rust/foxglove/src/websocket/handshake.rs: the only
# subprotocol it accepts)
SUBPROTOCOL = "foxglove.sdk.v1"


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
        # the channels first: a client's subscription may come as soon as the server listens
        self.channels = TrialChannels(
            n_robots, self.context, *(sizes or (ctrnn.N_NEURONS, ctrnn.N_GENES))
        )
        self._showing: TrialTrace | None = None  # the trial being played
        self._lock = threading.Lock()
        self.server = foxglove.start_server(
            name="swarmjoco",
            host=host,
            port=port,
            context=self.context,
            server_listener=_Subscriptions(self),
        )
        self.host = host

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def play(self, log: TrialTrace, speed: float = 1.0, stop: threading.Event | None = None):
        """Send `log` cycle by cycle, one cycle per 0.1 s / `speed` of wall time; the arena first
        and every ARENA_PERIOD cycles, then the end state and /trial. Returns False if `stop`
        was set."""
        self.channels.arena_update(log)  # made here: the SDK's thread only sends it
        with self._lock:
            self._showing = log
        t0 = time.monotonic()
        for k in range(log.n_snapshots):
            due = t0 + k * CONTROL_DT / speed
            while True:
                left = due - time.monotonic()
                if stop is not None and stop.is_set():
                    return False
                if left <= 0:
                    break
                time.sleep(min(left, 0.05))
            if k < log.n_cycles:
                self.channels.cycle(log, k, time.time_ns(), arena=k % ARENA_PERIOD == 0)
            else:
                self.channels.end(log, time.time_ns())
        self.channels.trial(log, time.time_ns())
        return True

    def subscribed(self, topic: str) -> None:
        """A client subscribed to `topic`: the arena or /trial of the trial on show goes out now
        (the SDK's thread calls this; nothing happens before the first trial is played)."""
        with self._lock:
            log = self._showing
        if log is None:
            return
        if topic == ARENA_TOPIC:
            self.channels.arena(log, time.time_ns())
        elif topic == TRIAL_TOPIC:
            self.channels.trial(log, time.time_ns())

    def close(self) -> None:
        self.channels.close()
        self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Subscriptions:
    """The server's listener (foxglove.websocket.ServerListener): each new subscription to a
    static channel is answered by `LiveServer.subscribed`."""

    def __init__(self, server: LiveServer):
        self.server = server

    def on_subscribe(self, client, channel) -> None:
        self.server.subscribed(channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        pass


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

"""`swarmjoco live`: one trial streamed live to Foxglove (a WebSocket server, foxglove-sdk)."""

from __future__ import annotations

import argparse
import sys

from swarmjoco.cli import CliError
from swarmjoco.commands import options as op
from swarmjoco.commands.record import add_genotype_and_env, add_trial_options, trial_from_args
from swarmjoco.commands.view import speed

DESCRIPTION = """\
Simulate one trial of GENOTYPE.json and stream it live to Foxglove, over and over until Ctrl-C:
a WebSocket server (foxglove-sdk) with the channels of `swarmjoco record`'s MCAP files (/state,
/trial, /tf, /scene/arena, /scene/robots), one control cycle per 0.1 s / --speed. In Foxglove:
Open connection, Foxglove WebSocket, the URL printed. The server listens on 127.0.0.1 (this
machine only) unless --host names another address; anyone who can reach that address can
watch (a warning says so). `swarmjoco evolve --live` streams evolution's current best."""


def add_server_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """--host and --port (evolve: --live-host, --live-port)."""
    p.add_argument(
        f"--{prefix}host",
        default="127.0.0.1",
        metavar="ADDRESS",
        help="address the server listens on (default 127.0.0.1: this machine only; another "
        "address lets anyone who reaches it watch)",
    )
    p.add_argument(
        f"--{prefix}port", default="8765", metavar="N", help="TCP port (default 8765, Foxglove's)"
    )


def open_server(host: str, port_text: str, flag: str, n_robots: int):
    """The live server, or a one-line error; the exposure warning on stderr."""
    from swarmjoco.live import LiveServer, exposure_warning

    port = op.integer(port_text, flag, 0)
    if port > 65535:
        raise CliError(f"{flag} must be <= 65535, not {port}")
    try:
        server = LiveServer(host, port, n_robots)
    except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types on bind
        raise CliError(f"cannot serve on {host}:{port} ({exc})") from None
    warning = exposure_warning(host, server.port)
    if warning:
        print(f"swarmjoco: {warning}", file=sys.stderr)
    return server


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "live",
        help="stream one trial live to Foxglove",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_genotype_and_env(p)
    add_trial_options(p)
    add_server_options(p)
    p.add_argument("--speed", default="1", metavar="X", help="multiples of real time (default 1)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    x = speed(args.speed)
    trial = trial_from_args(args, "")
    from swarmjoco.trace import trace_trial

    log = trace_trial(**trial)
    server = open_server(args.host, args.port, "--port", log.n_robots)
    print(
        f"serving {server.url}: Env. {log.env}, {log.n_cycles} cycles, end {log.result['end']}; "
        f"at {x:g}x real time, over and over; Ctrl-C stops",
        flush=True,
    )
    try:
        while True:
            server.play(log, x)
    except KeyboardInterrupt:
        print("swarmjoco live: stopped", file=sys.stderr)
    finally:
        server.close()
    return 0

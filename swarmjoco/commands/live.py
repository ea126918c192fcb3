"""`swarmjoco live`: one trial streamed live to Foxglove (a WebSocket server, foxglove-sdk)."""

from __future__ import annotations

import argparse
import sys

from swarmjoco.commands import options

DESCRIPTION = """\
Simulate one trial of GENOTYPE.json and stream it live to Foxglove, over and over until Ctrl-C:
a WebSocket server (foxglove-sdk) with the channels of `swarmjoco record`'s MCAP files (/state,
/trial, /tf, /scene/arena, /scene/robots), one control cycle per 0.1 s / --speed. In Foxglove:
Open connection, Foxglove WebSocket, the URL printed. The server (foxglove-sdk) speaks the
WebSocket subprotocol foxglove.sdk.v1 only: today's Foxglove app and Lichtblick from December
2025 on connect; older Foxglove builds and Lichtblick releases, which offer only
foxglove.websocket.v1, are refused (HTTP 400). A client that connects mid-trial gets the arena
at once. The server listens on 127.0.0.1 (this machine only) unless --host names another
address; anyone who can reach that address can watch (a warning says so). Ctrl-C or SIGTERM
stops it (exit status 130). `swarmjoco evolve --live` streams evolution's current best."""


def register(sub: options.Subparsers) -> argparse.ArgumentParser:
    p = options.command_parser(
        sub, "live", "stream one trial live to Foxglove", DESCRIPTION, raw=True
    )
    options.add_genotype_and_env(p)
    options.add_trial_options(p)
    options.add_server_options(p)
    p.add_argument("--speed", default="1", metavar="X", help="multiples of real time (default 1)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    x = options.speed(args.speed)
    trial = options.trial_from_args(args)
    from swarmjoco.trace import trace_trial

    log = trace_trial(**trial)
    from swarmjoco.recording import controller_sizes

    server = options.open_server(
        args.host, args.port, "--port", log.n_robots, controller_sizes(log)
    )
    print(
        f"serving {server.url}: Env. {log.env}, {log.n_cycles} cycles, end {log.result['end']}; "
        f"at {x:g}x real time, over and over; Ctrl-C stops",
        flush=True,
    )
    try:
        while True:
            server.play(log, x)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (options.stop_on_signals): the only way out
        print("swarmjoco live: stopped", file=sys.stderr)
        return 130
    finally:
        server.close()

"""The `swarmjoco` command line: parses arguments and calls the library (swarmjoco.commands.*)."""

from __future__ import annotations

import argparse
import importlib
import sys

from swarmjoco.argv import error_line
from swarmjoco.commands.options import (  # noqa: F401 - CliError, add_force: kept for scripts
    CliError,
    OneLineParser,
    add_force,
    parse_args,
    stop_on_signals,
)

# Each module swarmjoco.commands.<name> defines register(subparsers) -> parser with
# parser.set_defaults(func=run), and run(args) -> int.
COMMANDS = (
    "evolve",
    "evaluate",
    "postevaluate",
    "analyze",
    "render",
    "record",
    "replay",
    "bench",
    "compare",
    "view",
    "live",
    "reproduce",
    "study",
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="swarmjoco",
        description="Tuci et al. (2008) three-robot phototaxis with sound, in MuJoCo.",
    )
    from swarmjoco import __version__

    parser.add_argument("--version", action="version", version=f"swarmjoco {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"swarmjoco.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parse_args(parser, argv)
    prog = getattr(args, "_parser", parser).prog  # "swarmjoco analyze sound"
    try:
        with stop_on_signals():  # SIGTERM (and SIGINT in the background) as Ctrl-C
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        # CliError and swarmjoco's input errors (GenotypeError, OutputError, config errors) are
        # ValueErrors; an OSError is said in words (argv.error_line)
        print(f"{prog}: error: {error_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""The `swarmjoco` command line: parses arguments and calls the library (swarmjoco.commands.*)."""

from __future__ import annotations

import argparse
import importlib
import sys

from swarmjoco.io import os_error_line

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
)


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line ("swarmjoco evolve: error: ..."), exit status 2.

    Abbreviated options are refused (`--generation 5` is an error, not `--generations 5`), and
    the innermost (sub)command's parser records itself in the parsed namespace, so that an error
    found after parsing names the subcommand it belongs to.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        self.set_defaults(_parser=self)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_force(p: argparse.ArgumentParser) -> None:
    """The --force flag of every command that writes files."""
    p.add_argument(
        "--force",
        action="store_true",
        help="replace outputs that already exist (default: refuse, naming them); the "
        "replacement is atomic",
    )


def parse_args(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Parse; unknown arguments are reported by the subcommand they were given to."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        getattr(args, "_parser", parser).error(f"unrecognized arguments: {' '.join(extra)}")
    return args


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
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (CliError, ValueError) as exc:
        # ValueError covers swarmjoco's input errors (GenotypeError, OutputError, config errors).
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # "[Errno 30] Read-only file system: 'x'" -> "x: read-only file system"
        print(f"{prog}: error: {os_error_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""The `swarmjoco` command line: parses arguments and calls the library (swarmjoco.commands.*)."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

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
)


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line ("swarmjoco evolve: error: ..."), exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="swarmjoco",
        description="Tuci et al. (2008) three-robot phototaxis with sound, in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"swarmjoco.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"swarmjoco.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("swarmjoco: interrupted", file=sys.stderr)
        return 130
    except (CliError, ValueError, FileNotFoundError, OSError) as exc:
        # ValueError covers swarmjoco's input errors (GenotypeError, config errors).
        print(f"swarmjoco {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

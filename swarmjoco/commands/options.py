"""The value types of every command's options: integers, on/off, environments, starts, workers.

Each parser takes the option's text and its flag and returns the value, or raises `CliError`
with one line naming the flag ("--cycles must be >= 1, not 0"). The commands parse their options
as strings and convert them here after argparse, so that a bad value is a one-line error with
exit status 2 (`swarmjoco.cli.main`), reported before any file is read or written.
"""

from __future__ import annotations

import argparse

from swarmjoco.cli import CliError
from swarmjoco.geometry import ENVS


def integer(text: str | int, flag: str, minimum: int | None = 0) -> int:
    """An integer >= `minimum` (None: any)."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise CliError(f"{flag} must be an integer, not {text!r}") from None
    if minimum is not None and value < minimum:
        raise CliError(f"{flag} must be >= {minimum}, not {value}")
    return value


def positive(text: str | int, flag: str) -> int:
    """An integer >= 1."""
    return integer(text, flag, 1)


def number(text: str, flag: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise CliError(f"{flag} must be a number, not {text!r}") from None


def on_off(text: str, flag: str = "--noise") -> bool:
    """'on' -> True, 'off' -> False."""
    if text not in ("on", "off"):
        raise CliError(f"{flag} must be on or off, not {text!r}")
    return text == "on"


def envs(text: str, flag: str = "--env") -> tuple[str, ...]:
    """'L' | 'R' | 'both' -> the environments."""
    t = text.strip()
    if t.lower() == "both":
        return ENVS
    if t.upper() in ENVS:
        return (t.upper(),)
    raise CliError(f"{flag} must be L, R or both, not {text!r}")


def env(text: str, flag: str = "--env") -> str:
    """'L' | 'R' -> one environment."""
    if text.strip().upper() not in ENVS:
        raise CliError(f"{flag} must be L or R, not {text!r}")
    return text.strip().upper()


def start(text: str, flag: str = "--start") -> int | None:
    """'P1'..'P12' -> 0..11; 'random' -> None."""
    from swarmjoco.task import parse_start

    try:
        return parse_start(text)
    except ValueError:
        raise CliError(f"{flag} must be P1..P12 or random, not {text!r}") from None


def option(args: argparse.Namespace, name: str, parse=integer, *extra):
    """Parse `args.<name>` with `parse(text, "--<name>", *extra)`."""
    return parse(getattr(args, name), "--" + name.replace("_", "-"), *extra)


def workers(args: argparse.Namespace) -> int:
    """--workers, or all cores this process may use when it is not given."""
    if args.workers is None:
        from swarmjoco.parallel import default_workers

        return default_workers()
    return option(args, "workers", positive)

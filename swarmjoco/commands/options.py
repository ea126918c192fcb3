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


def start(text: str, flag: str = "--start", n_starts: int = 12) -> int | None:
    """'P1'..'P12' (P{4N} for a team of N) -> 0..11; 'random' -> None."""
    from swarmjoco.task import parse_start

    try:
        return parse_start(text, n_starts)
    except ValueError:
        raise CliError(f"{flag} must be P1..P{n_starts} or random, not {text!r}") from None


def option(args: argparse.Namespace, name: str, parse=integer, *extra):
    """Parse `args.<name>` with `parse(text, "--<name>", *extra)`."""
    return parse(getattr(args, name), "--" + name.replace("_", "-"), *extra)


def workers(args: argparse.Namespace) -> int:
    """--workers, or all cores this process may use when it is not given."""
    if args.workers is None:
        from swarmjoco.parallel import default_workers

        return default_workers()
    return option(args, "workers", positive)


# ----------------------------------------------------------------------------------------------
# Team and hardware (docs/model.md, Teams and hardware)
def add_team_options(p: argparse.ArgumentParser) -> None:
    """--team, --mics, --light-angles, --ir-range: the task config's team and hardware."""
    p.add_argument(
        "--team",
        default=None,
        metavar="IR,IR,AL",
        help="the robots' types in order, any N >= 2 of IR and AL (default IR,IR,AL, the paper's)",
    )
    add_hardware_options(p)


def add_hardware_options(p: argparse.ArgumentParser) -> None:
    """--mics, --light-angles, --ir-range: the robots' hardware (every robot the same)."""
    p.add_argument(
        "--mics",
        default=None,
        metavar="DEG,DEG",
        help="microphone angles S1,S2 in degrees from the heading (default 45,-45)",
    )
    p.add_argument(
        "--light-angles",
        default=None,
        metavar="DEG,DEG",
        help="ambient-light sensor angles AL1,AL2 in degrees (default 67.5,-67.5)",
    )
    p.add_argument(
        "--ir-range", default=None, metavar="M", help="IR range in metres (default 0.13)"
    )


def team_changes(args: argparse.Namespace) -> dict:
    """The TaskConfig fields --team, --mics, --light-angles, --ir-range set (only those given),
    checked: a bad value is one line naming the flag."""
    from swarmjoco import task as tk

    changes = {}
    flags = {}
    for name, key in (("team", "team"), ("mics", "mic_angles"), ("light_angles", "light_angles")):
        if getattr(args, name, None) is not None:
            changes[key] = getattr(args, name)
            flags[key] = "--" + name.replace("_", "-")
    if getattr(args, "ir_range", None) is not None:
        changes["ir_range"] = number(args.ir_range, "--ir-range")
        flags["ir_range"] = "--ir-range"
    for key, value in changes.items():
        try:
            tk.TaskConfig(**{key: value})
        except ValueError as exc:
            raise CliError(f"{flags[key]}: {exc}") from None
    try:
        tk.TaskConfig(**changes)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return changes


# ----------------------------------------------------------------------------------------------
# Library errors in the user's words
def flag_name(key: str) -> str:
    """A library field's flag: "cpu_seconds" -> "--cpu-seconds"."""
    return "--" + key.replace("_", "-")


def flag_message(message: str, keys) -> str:
    """A library error about one of `keys` (fields the user set by flag) said with its flag.

    "workers must be >= 1, not 0" -> "--workers must be >= 1, not 0"; "task: cycles must be ..."
    -> "--cycles must be ..."; a message about any other field is returned as it is.
    """
    text = message.removeprefix("task: ")
    for key in sorted(keys, key=len, reverse=True):  # validation_cycles before cycles
        for sep in (" ", ": "):
            if text.startswith(key + sep):
                return flag_name(key) + text[len(key) :]
    return message


# ----------------------------------------------------------------------------------------------
# Controllers (docs/model.md, Controllers)
CONTROLLER_NAMES = ("ctrnn", "heuristic")  # swarmjoco.controllers.NAMES


def add_controller_option(p: argparse.ArgumentParser) -> None:
    """--controller: the evolved CTRNN of a genotype file (default) or the heuristic baseline."""
    p.add_argument(
        "--controller",
        default=None,
        metavar="ctrnn|heuristic",
        help="ctrnn: the CTRNN of GENOTYPE.json (default); heuristic: the hand-written baseline "
        "(docs/model.md, Controllers), given in place of a genotype file",
    )


def controller(args: argparse.Namespace, files: list[str]) -> str:
    """The controller --controller names, checked against the genotype files given."""
    name = "ctrnn" if getattr(args, "controller", None) is None else args.controller
    if name not in CONTROLLER_NAMES:
        raise CliError(f"--controller must be ctrnn or heuristic, not {name!r}")
    if name == "heuristic" and files:
        raise CliError(
            "--controller heuristic runs its own rules in place of a genotype file: drop "
            + ", ".join(files)
        )
    if name == "ctrnn" and not files:
        raise CliError("give a GENOTYPE.json file, or --controller heuristic")
    return name


def controller_changes(name: str) -> dict:
    """The TaskConfig field of a controller (nothing for the paper's CTRNN, the default)."""
    return {} if name == "ctrnn" else {"controller": name}


def heuristic_params():
    """The heuristic's parameters, (P,) (swarmjoco.controllers.HEURISTIC_DEFAULTS)."""
    from swarmjoco.controllers import HEURISTIC_DEFAULTS

    return HEURISTIC_DEFAULTS.copy()

"""What the commands share: their error type and parser, the value types of their options, the
options several commands take, and the one table of the flags that set task config fields
(from TaskConfig's metadata). The library's errors are said in the flags' words by
swarmjoco.argv.error_line ("out x exists: pass force=True ..." is said "--out x exists: pass
--force ...").

Each value parser takes the option's text and its flag and returns the value, or raises
`CliError` with one line naming the flag ("--cycles must be >= 1, not 0"). The commands parse
their options as strings and convert them here after argparse, so that a bad value is a one-line
error with exit status 2 (`swarmjoco.cli.main`), reported before any file is read or written.
No command module imports another: what two commands share lives here.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from typing import Any, Protocol

from swarmjoco import controllers, stopping
from swarmjoco.argv import error_line, flag_name, flag_text
from swarmjoco.geometry import ENVS
from swarmjoco.jobs import one_trial
from swarmjoco.task import POSTEVALUATION_CYCLES, TaskConfig, parse_start, preset, task_fields


# ----------------------------------------------------------------------------------------------
# Errors, parsers and running a command's job
class CliError(ValueError):
    """A user error: printed as one line, exit status 2 (a ValueError, as the library's input
    errors are, so that a caller catching those catches this too)."""


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line ("swarmjoco evolve: error: ..."), exit status 2.

    Abbreviated options are refused (`--generation 5` is an error, not `--generations 5`), and
    the innermost (sub)command's parser records itself in the parsed namespace, so that an error
    found after parsing names the subcommand it belongs to.
    """

    def __init__(self, *args, **kwargs) -> None:
        self.dests: list[str] = []  # every argument's dest, in the order added (help first)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        self.set_defaults(_parser=self)

    def add_argument(self, *args, **kwargs) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        self.dests.append(action.dest)
        return action

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class Subparsers(Protocol):
    """What a command's `register` is given: the object `add_subparsers()` returns (its
    parsers are OneLineParsers: swarmjoco.cli.build_parser)."""

    def add_parser(self, name: str, **kwargs: Any) -> OneLineParser: ...


def command_parser(
    sub: Subparsers, name: str, help: str, description: str, raw: bool = False, **kwargs: Any
) -> OneLineParser:
    """A command's parser: its name, one-line `help` (in `swarmjoco --help`) and `description`
    (its own --help's); `raw`: the description and epilog are printed as written (paragraphs
    and tables keep their lines), otherwise rewrapped."""
    if raw:
        kwargs["formatter_class"] = argparse.RawDescriptionHelpFormatter
    return sub.add_parser(name, help=help, description=description, **kwargs)


def parse_args(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Parse; unknown arguments are reported by the subcommand they were given to."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        getattr(args, "_parser", parser).error(f"unrecognized arguments: {' '.join(extra)}")
    return args


@contextmanager
def stop_on_signals():
    """Within: SIGINT and SIGTERM both raise KeyboardInterrupt, so that every command stops as
    on Ctrl-C (keeping what it saved, saying how to resume) also when it was started in the
    background (`nohup ... &`, where SIGINT is ignored) and stopped with `kill`. The previous
    handlers come back on exit; outside the main thread (where Python allows no handler)
    nothing changes. The handler also remembers the request (swarmjoco.stopping), so that a
    KeyboardInterrupt lost in a finalizer is raised again at the run's next safe point."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    stopping.reset()
    before = {s: signal.signal(s, stopping.ask_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        stopping.reset()  # handled within: the caller's next run starts with no request


def script_main(argv: list[str] | None, prog: str, parser: OneLineParser, run) -> int:
    """A command as a script of its own (scripts/reproduce.py, scripts/study.py): `run(args,
    prog)` on the arguments `parser` reads, stopped as on Ctrl-C by SIGINT or SIGTERM
    (`stop_on_signals`); an input error is one line, exit status 2."""
    args = parse_args(parser, argv)
    try:
        with stop_on_signals():
            return run(args, prog)
    except (ValueError, OSError) as exc:  # CliError and the library's input errors
        print(f"{prog}: error: {error_line(exc)}", file=sys.stderr)
        return 2


def add_force(p: argparse.ArgumentParser) -> None:
    """The --force flag of every command that writes files."""
    p.add_argument(
        "--force",
        action="store_true",
        help="replace outputs that already exist (default: refuse, naming them); the "
        "replacement is atomic",
    )


def run_job(job, force: bool = False, interrupted=None, **extra) -> int:
    """Run a job (swarmjoco.jobs) and print the lines it returns; exit status 0. On Ctrl-C,
    `interrupted()` (if given) says on stderr what is kept, exit status 130 (otherwise
    `swarmjoco.cli.main` says "interrupted"). `extra`: the job's own run options."""
    try:
        lines = job.run(force=force, **extra)
    except KeyboardInterrupt:
        if interrupted is None:
            raise
        print(interrupted(), file=sys.stderr)
        return 130
    print("\n".join(lines))
    return 0


def make(job_type, **values):
    """The job (swarmjoco.jobs) of a command's checked values; a library error about one of its
    fields ("levels must be ...") is said with the flag of that name ("--levels must be ...")."""
    try:
        return job_type(**values)
    except ValueError as exc:
        raise CliError(flag_message(error_line(exc), values)) from None


# ----------------------------------------------------------------------------------------------
# Values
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
# Team and hardware (docs/model.md, Teams and hardware): the flags that set TaskConfig fields,
# made from the fields' metadata (swarmjoco.task: a field with a `flag`). A flag's help says what
# the field is and states its default, and the field's name is its key in the [task] table of an
# evolution's config file.
@dataclass(frozen=True)
class TaskFlag:
    """A flag that sets one TaskConfig field (named `field`, also its [task] config key)."""

    flag: str
    field: str
    metavar: str
    help: str  # what the field is (its metadata's help)
    number: bool = False  # read as a number; otherwise TaskConfig reads the text

    @property
    def dest(self) -> str:
        return self.flag.removeprefix("--").replace("-", "_")


def _task_flags() -> tuple[TaskFlag, ...]:
    return tuple(
        TaskFlag(m["flag"], f.name, m["metavar"], m["help"], m["number"])
        for f in task_fields()
        if (m := f.metadata)["flag"] is not None
    )


TASK_FLAGS = _task_flags()
TASK_KEYS = tuple(t.field for t in TASK_FLAGS)  # the [task] config keys the flags set


def task_groups_text() -> str:
    """The [task] keys by group, for help text: "rules (mode, cycles, ...), noise (...) and
    world (...)"."""
    from swarmjoco.task import TASK_GROUPS

    parts = [f"{g} ({', '.join(f.name for f in task_fields(g))})" for g in TASK_GROUPS]
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def task_default(name: str) -> str:
    """The default of TaskConfig field `name`, as its flag takes it."""
    (f,) = (f for f in fields(TaskConfig) if f.name == name)
    return flag_text(f.default)


def cycles_default() -> str:
    """Evolution's trial length, TaskConfig's default, for help text: "4000 = 400 s"."""
    from swarmjoco.geometry import CONTROL_DT

    cycles = int(task_default("cycles"))
    return f"{cycles} = {cycles * CONTROL_DT:g} s"


def add_team_options(p: argparse.ArgumentParser, config: bool = False, team_note: str = "") -> None:
    """--team, --mics, --light-angles, --ir-range: the task config's team and hardware;
    `config`: the help names each one's [task] key in a config file; `team_note` ends --team's."""
    for t in TASK_FLAGS:
        text = f"{t.help} (default {task_default(t.field)})"
        if config:
            text = text.removesuffix(")") + f"; [task] {t.field} in the config)"
        if t.field == "team":
            text += team_note
        p.add_argument(t.flag, default=None, metavar=t.metavar, help=text)


def world_values(args: argparse.Namespace) -> dict:
    """The TaskConfig fields the team and hardware flags given set, as TaskConfig holds them
    ({"team": ("IR", "IR", "IR", "AL"), "mic_angles": (90.0, -90.0)}), in the table's order,
    checked: a bad value is one line naming the flag."""
    changes, flags = {}, {}
    for t in TASK_FLAGS:
        text = getattr(args, t.dest, None)
        if text is not None:
            changes[t.field] = number(text, t.flag) if t.number else text
            flags[t.field] = t.flag
    for key, value in changes.items():
        try:
            TaskConfig(**{key: value})
        except ValueError as exc:
            raise CliError(f"{flags[key]}: {exc}") from None
    try:
        config = TaskConfig(**changes)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return {key: getattr(config, key) for key in changes}


def task_of(args: argparse.Namespace, preset: TaskConfig, files: list[str]) -> TaskConfig:
    """The task of a command's trials: `preset` (its rules) with the team and hardware flags
    and --controller (checked against the genotype files given) over it."""
    changes = world_values(args)
    name = controller(args, files)
    try:
        return replace(preset, **changes, controller=name)
    except ValueError as exc:
        raise CliError(str(exc)) from None


# ----------------------------------------------------------------------------------------------
# Library errors in the user's words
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
    if name not in controllers.NAMES:
        raise CliError(f"--controller must be {' or '.join(controllers.NAMES)}, not {name!r}")
    if name == "heuristic" and files:
        raise CliError(
            "--controller heuristic runs its own rules in place of a genotype file: drop "
            + ", ".join(files)
        )
    if name == "ctrnn" and not files:
        raise CliError("give a GENOTYPE.json file, or --controller heuristic")
    return name


# ----------------------------------------------------------------------------------------------
# Runs of many trials (postevaluate, analyze)
def add_envs_option(p: argparse.ArgumentParser) -> None:
    """--env L|R|both (checked by `envs`)."""
    p.add_argument("--env", default="both", metavar="L|R|both", help="environments (default both)")


def add_run_options(p: argparse.ArgumentParser, repeats: int | None = None) -> None:
    """--cycles, --seed and the team options; with `repeats` (a run of many trials) also
    --repeats, --workers, --scheduler and --quiet. Values are checked when the command runs."""
    if repeats is not None:
        p.add_argument(
            "--repeats",
            default=str(repeats),
            metavar="N",
            help=f"repetitions of each start (default {repeats}: 12 x {repeats} trials per env)",
        )
        p.add_argument(
            "--workers",
            default=None,
            metavar="N",
            help="local processes (default: all cores, as evolve); results do not depend on it",
        )
        p.add_argument(
            "--scheduler",
            default=None,
            metavar="ADDRESS",
            help="Dask scheduler address (tcp://host:8786); overrides --workers (default: "
            "none, local processes)",
        )
        p.add_argument(
            "--quiet", action="store_true", help="no progress bar (default: a bar on stderr)"
        )
    add_cycles_option(p)
    p.add_argument(
        "--seed", default="0", metavar="N", help="run seed of the trial seeds (default 0)"
    )
    add_team_options(p)


def add_cycles_option(p: argparse.ArgumentParser) -> None:
    """--cycles of the postevaluation's trials (sec. 8.1: 10,000 by default)."""
    cycles = POSTEVALUATION_CYCLES
    p.add_argument("--cycles", default=str(cycles), metavar="N",
                   help=f"cycles per trial (default {cycles})")  # fmt: skip


# ----------------------------------------------------------------------------------------------
# One trial (record, render, view, live)
def add_genotype_argument(p: argparse.ArgumentParser) -> None:
    """GENOTYPE.json (one file, or none with --controller heuristic) and --controller."""
    p.add_argument(
        "genotype",
        nargs="?",
        metavar="GENOTYPE.json",
        help='genotype file: {"genes": [84 numbers in [0, 1]], ...} (none with --controller '
        "heuristic)",
    )
    add_controller_option(p)


def add_genotype_and_env(p: argparse.ArgumentParser) -> None:
    add_genotype_argument(p)
    p.add_argument(
        "--env",
        required=True,
        metavar="L|R",
        help="where the light is: L (-0.65, -0.60) m or R (+0.65, -0.60) m (required)",
    )


def add_trial_arguments(p: argparse.ArgumentParser, suffix: str, what: str) -> None:
    """The arguments that pick one trial and its output file (`record`, `render`)."""
    add_genotype_and_env(p)
    p.add_argument(
        "--out",
        required=True,
        metavar=f"FILE{suffix}",
        help=f"the {what} to write; its name must end in {suffix}; an existing file is "
        "refused unless --force (required)",
    )
    add_force(p)
    add_trial_options(p)


def add_trial_options(p: argparse.ArgumentParser) -> None:
    """--seed, --start, --cycles, --noise, --mode and the team options of one trial."""
    p.add_argument(
        "--seed", default="0", metavar="N", help="trial seed: start and noise (default 0)"
    )
    p.add_argument(
        "--start",
        default="random",
        metavar="P1..P12|random",
        help="start positions: one of the postevaluation starts P1..P12 (P1..P{4N} for a team "
        "of N; docs/model.md, Task) or a random start as in evolution (default random)",
    )
    p.add_argument(
        "--cycles",
        default=task_default("cycles"),
        metavar="N",
        help=f"most control cycles of 0.1 s (default {cycles_default()}); the trial stops earlier "
        "when the group reaches the light, is lost or collides more than 4 times",
    )
    p.add_argument(
        "--noise",
        default="on",
        metavar="on|off",
        help="10%% uniform noise on readings, wheel speeds and displacement (default on)",
    )
    p.add_argument(
        "--mode",
        default="evolution",
        metavar="evolution|postevaluation",
        help="end rules: evolution's (default) or postevaluation's (the first collision ends it)",
    )
    add_team_options(p)


def trial_values(args: argparse.Namespace) -> dict:
    """The trial options checked, as the fields of a `swarmjoco.jobs.Film`: genotype, env,
    seed, start and task (its rules: evolution's by default, where the trial stops when the
    group reaches the light, is lost or has collided more than four times, so a video shows the
    collisions it pays for; --mode postevaluation stops it at the first collision)."""
    env_ = env(args.env)
    seed = option(args, "seed")
    cycles = option(args, "cycles", positive)
    noise = on_off(args.noise)
    if args.mode not in ("evolution", "postevaluation"):
        raise CliError(f"--mode must be evolution or postevaluation, not {args.mode!r}")
    mode_preset = preset(args.mode, cycles=cycles, noise=noise)
    task = task_of(args, mode_preset, [args.genotype] if args.genotype else [])
    start(args.start, n_starts=task.layout.n_starts)
    return {"genotype": args.genotype, "env": env_, "seed": seed, "start": args.start,
            "task": task}  # fmt: skip


def trial_from_args(args: argparse.Namespace) -> dict:
    """The trial `view` and `live` play: its genes, the trial and its task rules
    (swarmjoco.jobs.one_trial), every option checked before anything is simulated."""
    return one_trial(**trial_values(args))


def speed(text: str, flag: str = "--speed") -> float:
    """A playback speed in (0, 1000] times real time."""
    value = number(text, flag)
    if not 0.0 < value <= 1000.0:
        raise CliError(f"{flag} must be in (0, 1000], not {text!r}")
    return value


# ----------------------------------------------------------------------------------------------
# Foxglove's live server (live; evolve --live)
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


def open_server(
    host: str, port_text: str, flag: str, n_robots: int, sizes: tuple[int, int] | None = None
):
    """The live server, or a one-line error; the exposure warning on stderr. `sizes`: the
    controller's state and parameter sizes (None: the CTRNN's)."""
    from swarmjoco.live import LiveServer, exposure_warning

    port = integer(port_text, flag, 0)
    if port > 65535:
        raise CliError(f"{flag} must be <= 65535, not {port}")
    try:
        server = LiveServer(host, port, n_robots, sizes)
    except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types on bind
        raise CliError(f"cannot serve on {host}:{port} ({exc})") from None
    warning = exposure_warning(host, server.port)
    if warning:
        print(f"swarmjoco: {warning}", file=sys.stderr)
    return server

"""Command lines rendered from values, and the library's errors said in the flags' words.

The library and its jobs (swarmjoco.jobs) take values: a `TaskConfig`, a `RunSpec`, paths and
numbers. Where an output must carry the command that remakes it (a reproduction's commands.sh,
an evolution's best.json), the job's command line is rendered from those values here, and an
orchestration that reports a job's error as its command would (a plan's worker log) says the
parameters an error names as their flags. Parsing flags is the commands' own business
(swarmjoco.commands); nothing here reads a command line.

A task field's flag is in its metadata (swarmjoco.task: `flag`), so the rendering and the
commands' parser read the one table.
"""

from __future__ import annotations

from collections.abc import Iterable

from swarmjoco.errors import ParameterError
from swarmjoco.geometry import ENVS
from swarmjoco.io import os_error_line
from swarmjoco.task import TaskConfig, task_fields


def flag_name(key: str) -> str:
    """A library field's flag: "cpu_seconds" -> "--cpu-seconds"."""
    return "--" + key.replace("_", "-")


# The library parameters (swarmjoco.errors.Param) whose flag is not `flag_name` of their name:
# the one table from a parameter a library error names to the flag that sets it.
PARAMETER_FLAGS = {
    "n_trials": "--trials",  # evaluation.evaluation_trials
    "labels": "--label",  # postevaluation.load_genotypes: one --label per file
    "restart": "--force",  # postevaluation.postevaluate(restart=True): start afresh
    "require_success": "--allow-failure",  # analysis.find_trial(require_success=False)
    "config.cycles": "--cycles",  # a run's TaskConfig: analysis.reassignment_test(config=)
}


def parameter_flag(name: str) -> str:
    """The flag of a parameter a library error names: "n_trials" -> "--trials", "out" ->
    "--out"."""
    return PARAMETER_FLAGS.get(name, flag_name(name))


def error_line(exc: Exception) -> str:
    """The one line of an input error: a ValueError's text, with the parameters a library
    error names said as their flags (`parameter_flag`); an OSError in words."""
    if isinstance(exc, OSError):
        # "[Errno 30] Read-only file system: 'x'" -> "x: read-only file system"
        return os_error_line(exc)
    if isinstance(exc, ParameterError):  # "out x.mp4 exists" -> "--out x.mp4 exists"
        return exc.say({name: parameter_flag(name) for name in exc.names})
    return str(exc)


def flag_text(value) -> str:
    """A value as its flag takes it: ("IR", "AL") -> "IR,AL", (45.0, -45.0) -> "45,-45", 0.13
    -> "0.13", 2 -> "2"."""
    if isinstance(value, tuple | list):
        return ",".join(v if isinstance(v, str) else f"{v:g}" for v in value)
    return value if isinstance(value, str) else f"{value:g}"


def world_of(task: TaskConfig) -> dict:
    """The team and hardware of `task` where they are not the paper's: the TaskConfig fields
    that the commands' team and hardware flags set, and their values, in the fields' order."""
    paper = TaskConfig()
    return {
        f.name: getattr(task, f.name)
        for f in task_fields("world")
        if f.metadata["flag"] is not None and getattr(task, f.name) != getattr(paper, f.name)
    }


def world_words(task: TaskConfig) -> list[str]:
    """The flags of the task's team and hardware where they are not the paper's, in the fields'
    order (("--team", "IR,IR,IR,AL", "--mics", "90,-90")); the task's other fields are the
    job's own flags."""
    flags = {f.name: f.metadata["flag"] for f in task_fields("world")}
    return [w for name, value in world_of(task).items() for w in (flags[name], flag_text(value))]


def controller_words(genotype: str | None, task: TaskConfig) -> list[str]:
    """GENOTYPE.json, or --controller NAME for a controller that runs without one."""
    if task.controller == "ctrnn":
        return [str(genotype)]
    return ["--controller", task.controller, *([genotype] if genotype else [])]


def env_words(envs: tuple[str, ...]) -> list[str]:
    """--env of a job's environments (none for both, the commands' default)."""
    if tuple(envs) == ENVS:
        return []
    if len(envs) != 1 or envs[0] not in ENVS:
        raise ValueError(f"envs must be {ENVS}, ('L',) or ('R',), not {envs!r}")
    return ["--env", envs[0]]


def changed_words(values: Iterable[tuple[str, object, object]]) -> list[str]:
    """The flags of the (name, value, default) whose value is not the default, in that order: a
    job made with the defaults keeps the command line it always had."""
    return [
        w for name, value, default in values if value != default
        for w in (flag_name(name), flag_text(value))
    ]  # fmt: skip

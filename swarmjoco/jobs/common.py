"""What the jobs share: the check that a job's task is one its command line can say, the genes
of a genotype file or the heuristic, and the words of a run of many trials."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from swarmjoco.argv import changed_words, env_words, world_words
from swarmjoco.controllers import heuristic
from swarmjoco.postevaluation import load_genotypes
from swarmjoco.runspec import RunSpec
from swarmjoco.task import POSTEVALUATION, TaskConfig, task_fields


def parse_levels(text: str | None, test: str) -> tuple[float, ...] | None:
    """The levels of a disruption test from their text: alphas in degrees (A, B) or IID
    reductions in % (iid, returned as fractions); None: the test's defaults."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ValueError(f"levels must be numbers separated by commas, not {text!r}") from None
    if not values:
        raise ValueError("levels is empty")
    if test == "iid":
        if any(not 0 < v <= 100 for v in values):
            raise ValueError("levels for iid are reductions in % in (0, 100]")
        values = tuple(v / 100.0 for v in values)
    return values


OUTPUT_ORDER = (".csv", ".png", ".json")
# the fields of a job's TaskConfig that its command sets with flags of its own (the world's
# fields have theirs: argv.world_words); every other field keeps its preset's value
OWN_FIELDS = ("mode", "cycles", "noise", "collisions_allowed", "controller")


def wrote(files: dict) -> str:
    return "wrote " + ", ".join(files.values())


def check_task(task: TaskConfig, preset: TaskConfig, what: str) -> None:
    """A job's task: `preset`'s rules, with only what its command line can say changed (the
    team and hardware flags, and the job's own: `OWN_FIELDS`)."""
    said = set(OWN_FIELDS) | {f.name for f in task_fields("world") if f.metadata["flag"]}
    for f in fields(TaskConfig):
        if f.name not in said and getattr(task, f.name) != getattr(preset, f.name):
            raise ValueError(f"task: {what} has no flag for {f.name}; it must stay "
                             f"{getattr(preset, f.name)!r}")  # fmt: skip


def postevaluation_task(task: TaskConfig, what: str) -> None:
    if task.mode != "postevaluation":
        raise ValueError(f"task: {what} runs the postevaluation's rules (mode postevaluation)")
    check_task(task, POSTEVALUATION, what)


def genes_of(genotype: str | None, task: TaskConfig):
    """The genes of a genotype file (postevaluation's reading of it), or the parameters of the
    heuristic controller, which runs in place of a genotype file."""
    if task.controller == "ctrnn":
        return load_genotypes([genotype])[0].genes
    return heuristic.default_params()


def bar_words(run: RunSpec) -> list[str]:
    return [] if run.progress else ["--quiet"]


def run_words(run: RunSpec, task: TaskConfig) -> list[str]:
    """The run's flags as the commands of many trials record them: --workers, --repeats,
    --cycles, the team and hardware flags and --env."""
    return [
        *bar_words(run), "--workers", str(run.workers), "--repeats", str(run.repeats),
        "--cycles", str(task.cycles), *world_words(task), *env_words(run.envs),
    ]  # fmt: skip


# ----------------------------------------------------------------------------------------------
class ReadsGenotype:
    """A job of one genotype file, its `genotype` field (None with the heuristic controller)."""

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: its genotype file (none for the heuristic)."""
        return () if self.genotype is None else (Path(self.genotype),)  # type: ignore[attr-defined]


def interrupted_line(command: str, kept: Path, pattern: str, again: str) -> str:
    """What an interrupted resumable job says: whether finished chunks wait in `kept`."""
    if any(kept.glob(pattern)):
        said = f"the finished chunks of trials are kept in {kept}: {again}"
    else:
        said = "no chunk of trials had finished yet: nothing to continue from"
    return f"swarmjoco {command}: interrupted; {said}"


def seed_words(spec: RunSpec) -> list[str]:
    """--seed and --scheduler where they are not the analyses' defaults (0, none)."""
    return changed_words([("seed", spec.seed, 0), ("scheduler", spec.scheduler, None)])

"""The reproduction of one evolved group: the paper's sec. 8 analyses of one genotype, resumable.

`swarmjoco reproduce GENOTYPE.json --out DIR` (or `python scripts/reproduce.py`) runs these
steps in its own process, each a library call (swarmjoco.jobs), adds the equivalent
`swarmjoco` command line of each to DIR/commands.sh once (so every figure has the command that
remakes it; a job resumed after a stop is not listed again) and its command line and report,
every time it runs, to DIR/logs/STEP.log:

    postevaluation/         postevaluate, seed 0: Fig. 6, Table 1 (paper sec. 8.1)
    postevaluation-seed1/   the same with seed 1: a second, independent sample of 2 x 1,200
    trajectory/             analyze trajectory, Env. L and R: Fig. 7 (sec. 8.2)
    sound/                  analyze sound, Env. L and R: self share, heading, spectra (sec. 8.3)
    disrupt/                analyze disrupt A and B (Fig. 9, sec. 8.4) and iid (Fig. 10, sec. 8.5)
    video/                  render (MP4) and record (MCAP) the trajectory's trial, L and R

The trial of trajectory, sound and video in each environment is the first success of the seed-0
postevaluation in the order P1..P12 of repetition 0, then of repetition 1, and so on (the trial
`swarmjoco analyze` looks for, found here from postevaluation/trials.csv). Where none of that
environment's postevaluation trials succeeds, it is P1 of repetition 0, analysed with
--allow-failure (the figures then say the trial failed).

A job whose outputs all exist is skipped, so a stopped reproduction resumes where it was;
`--force` runs every chosen step again. DIR/settings.json records the command line each set of
outputs was made with (less `--workers`, `--quiet` and `--force`, which change nothing in them)
and the SHA-256 of every file it read (a genotype file replaced since is refused, not skipped):
a rerun with other settings (e.g. `--repeats 2` after `--repeats 1`) is refused before any work,
naming the first difference, instead of skipping a step whose outputs were made otherwise;
`--force` then remakes those steps with the new settings.

The genotype's world (its team and hardware) comes from its file's `config.task` (a run's
best.json or champion.json); a genotype evolved with other noise or dispersal rules than the
paper's is refused, since the analyses use the paper's.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarmjoco import jobs
from swarmjoco.argv import error_line, world_of
from swarmjoco.controllers.ctrnn import GenotypeError, load_genotype
from swarmjoco.errors import Param, ParameterError, parts
from swarmjoco.geometry import ENVS
from swarmjoco.rendering import VideoOptions
from swarmjoco.runspec import RunSpec
from swarmjoco.task import END_NAMES, SUCCESS, TaskConfig, postevaluation_config

STEPS = ("postevaluate", "reseed", "trajectory", "sound", "disrupt", "video", "mcap")
TESTS = ("A", "B", "iid")
SUCCESS = END_NAMES[SUCCESS]
VIDEO_EVERY = 2  # one frame per 2 control cycles ...
VIDEO_FPS = 20  # ... at 20 frames/s: 4x real time
FILM = VideoOptions(every=VIDEO_EVERY, fps=VIDEO_FPS)  # the video step's


class ReproductionError(ParameterError):
    """A reproduction that cannot go on (bad input, a failed step): one line."""


@dataclass(frozen=True)
class Reproduction:
    """One reproduction: its genotype, its folder and the settings its steps are made with."""

    genotype: Path
    out: Path
    label: str
    workers: int
    repeats: int
    cycles: int
    alphas: str | None  # --levels of tests A and B (None: the command's default)
    iid_levels: str | None
    world: tuple[tuple[str, object], ...] = ()  # the genotype's team and hardware (world_values)

    @property
    def task(self) -> TaskConfig:
        """The rules of every step's trials: the postevaluation's, of `cycles`, in the world."""
        return postevaluation_config(self.cycles, **dict(self.world))

    @property
    def n_starts(self) -> int:
        """P1..P12 (P1..P4N for a team of N)."""
        return self.task.layout.n_starts


@dataclass(frozen=True)
class Step:
    name: str
    commands: Callable[[], list[jobs.Job]]  # built when the step runs (may read earlier steps)
    needs: str | None = None  # the step whose outputs it reads
    derived: bool = False  # a summary of other outputs: redone, not refused, when they change


# ----------------------------------------------------------------------------------------------
# The genotype's world
def world_task(genotype: dict) -> TaskConfig:
    """The genotype's world (its file's `config.task`) under the postevaluation's rules.

    Raises ReproductionError if the task is not valid, or differs from the paper's in anything
    the analysis commands cannot be told: noise, dispersal, start circle, role change."""
    task = dict((genotype.get("config") or {}).get("task") or {})
    try:
        config = TaskConfig(**{**task, "mode": "postevaluation"})
    except (TypeError, ValueError) as exc:
        raise ReproductionError(f"the genotype's config.task is not valid: {exc}") from None
    paper = TaskConfig()
    for key in ("noise", "noise_mode", "dispersal"):
        if getattr(config, key) != getattr(paper, key):
            raise ReproductionError(
                f"the genotype was evolved with {key} = {task[key]!r}, not the paper's "
                f"{getattr(paper, key)!r}; its analyses would not be the paper's "
                "(docs/model.md, Task)"
            )
    for key in ("start_radius", "reassign_cycle", "reassign_team"):
        if getattr(config, key) is not None:
            raise ReproductionError(
                f"the genotype was evolved with {key} = {task[key]!r}, which the analysis "
                "commands have no option for"
            )
    return config


def world_values(genotype: dict) -> tuple[tuple[str, object], ...]:
    """The team and hardware the genotype was evolved with, where they are not the paper's
    (TaskConfig field, value). Raises ReproductionError as world_task does."""
    return tuple(world_of(world_task(genotype)).items())


def read_genotype(path: Path) -> dict:
    """The genotype file's metadata, after controller.load_genotype has checked its genes."""
    if not path.exists():
        raise ReproductionError(f"{path}: no such genotype file")
    try:
        return load_genotype(path)[1]
    except GenotypeError as exc:
        raise ReproductionError(str(exc)) from None


# ----------------------------------------------------------------------------------------------
# The analysed trial
def first_success(trials_csv: Path, env: str, n_starts: int) -> int | None:
    """1-based attempt number (repeat * n_starts + start index + 1) of genotype 0's first
    successful postevaluation trial in `env`, in `analyze`'s order; None if none succeeded."""
    best = None
    with open(trials_csv, newline="") as f:
        for row in csv.DictReader(f):
            if row["genotype"] != "0" or row["env"] != env or row["end"] != SUCCESS:
                continue
            attempt = int(row["repeat"]) * n_starts + int(row["start"].lstrip("P"))
            best = attempt if best is None else min(best, attempt)
    return best


def trial_attempts(s: Reproduction, env: str) -> int | None:
    """The attempts an analysis of one trial makes: up to the first success of the seed-0
    postevaluation, or None where it had none (the first trial, analysed as failed)."""
    return first_success(s.out / "postevaluation" / "trials.csv", env, s.n_starts)


def analysed_trial(s: Reproduction, env: str) -> tuple[int, str]:
    """The seed and start (P1..) of the trajectory analysis's trial, for render and record."""
    info = json.loads((s.out / "trajectory" / f"trajectory_{env}.json").read_text())["trial"]
    return int(info["seed"]), str(info["start"])


# ----------------------------------------------------------------------------------------------
# The steps
def steps(s: Reproduction) -> list[Step]:
    genotype, out, task = str(s.genotype), s.out, s.task

    def spec(seed: int = 0) -> RunSpec:
        return RunSpec(repeats=s.repeats, seed=seed, workers=s.workers)

    def postevaluate(folder: str, seed: int) -> Callable[[], list[jobs.Job]]:
        job = jobs.Postevaluate(genotype, str(out / folder), s.label, task, spec(seed))
        return lambda: [job]

    def single(analysis: str) -> Callable[[], list[jobs.Job]]:
        return lambda: [
            jobs.Analyze(analysis, genotype, env, str(out / analysis), task, trial_attempts(s, env))
            for env in ENVS
        ]

    def disrupt() -> list[jobs.Job]:
        return [
            jobs.Disrupt(
                genotype,
                test,
                str(out / "disrupt"),
                task,
                spec(),
                levels=s.iid_levels if test == "iid" else s.alphas,
            )  # fmt: skip
            for test in TESTS
        ]

    def film(command: str, suffix: str, **extra) -> Callable[[], list[jobs.Job]]:
        return lambda: [
            jobs.Film(
                command,
                genotype,
                env,
                str(out / "video" / f"trial_{env}.{suffix}"),
                *analysed_trial(s, env),
                task,
                **extra,
            )  # fmt: skip
            for env in ENVS
        ]

    return [
        Step("postevaluate", postevaluate("postevaluation", 0)),
        Step("reseed", postevaluate("postevaluation-seed1", 1)),
        Step("trajectory", single("trajectory"), "postevaluate"),
        Step("sound", single("sound"), "postevaluate"),
        Step("disrupt", disrupt),
        Step("video", film("render", "mp4", video=FILM), "trajectory"),
        Step("mcap", film("record", "mcap"), "trajectory"),
    ]


# ----------------------------------------------------------------------------------------------
# What each command's outputs were made with
SETTINGS_FILE = "settings.json"
_NEUTRAL = {"--workers": 1, "--quiet": 0, "--force": 0}  # flags (and their values) ignored


def made_with(argv: Sequence[str]) -> list[str]:
    """A command line without the flags that change nothing in its outputs."""
    out, skip = [], 0
    for word in argv:
        if skip:
            skip -= 1
        elif word in _NEUTRAL:
            skip = _NEUTRAL[word]
        else:
            out.append(word)
    return out


def _key(cmd: jobs.Job, out: Path) -> str:
    return cmd.outputs[0].relative_to(out).as_posix()


def file_digest(path: Path) -> str | None:
    """The SHA-256 of a file's bytes (None if it does not exist)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        return None


def made(cmd: jobs.Job) -> dict:
    """What a job's outputs are made with: its command line (less the neutral flags) and the
    digest of every file it reads."""
    return {
        "argv": made_with(cmd.argv),
        "inputs": {str(p): file_digest(p) for p in cmd.inputs},
    }


def read_settings(out: Path) -> dict[str, dict]:
    """DIR/settings.json: output -> {"argv": [...], "inputs": {file: sha256} or None}; a record
    from before inputs were kept (output -> argv) reads with inputs None (not compared)."""
    path = out / SETTINGS_FILE
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ReproductionError(f"{path}: not readable ({exc}); move it away") from None

    def words(v) -> bool:
        return isinstance(v, list) and all(isinstance(w, str) for w in v)

    def entry(v) -> dict | None:
        if words(v):
            return {"argv": v, "inputs": None}
        if isinstance(v, dict) and words(v.get("argv")) and isinstance(v.get("inputs"), dict):
            return {"argv": v["argv"], "inputs": v["inputs"]}
        return None

    record = {k: entry(v) for k, v in data.items()} if isinstance(data, dict) else None
    if record is None or any(v is None for v in record.values()):
        raise ReproductionError(f"{path}: not a settings record; move it away")
    return record  # type: ignore[return-value]


def difference(old: Sequence[str], new: Sequence[str]) -> str:
    """The first difference of two command lines, in words ('--repeats 1 there, 2 here')."""

    def flags(argv: Sequence[str]) -> dict[str, str]:
        d, i = {"": " ".join(w for w in argv[:3])}, 3
        while i < len(argv):
            if argv[i].startswith("--"):
                has_value = i + 1 < len(argv) and not argv[i + 1].startswith("--")
                d[argv[i]] = argv[i + 1] if has_value else "(set)"
                i += 2 if has_value else 1
            else:
                d[f"#{i}"] = argv[i]
                i += 1
        return d

    a, b = flags(old), flags(new)
    for k in [*a, *(k for k in b if k not in a)]:
        if a.get(k) != b.get(k):
            name = k if k.startswith("--") else "the command"
            return f"{name} {a.get(k, '(absent)')} there, {b.get(k, '(absent)')} here"
    return "the same"


def changed(old: dict, new: dict) -> str | None:
    """How what an output was made with (`old`, a settings record's entry) differs from what a
    job would make it with now (`new`, `made`), in words; None if it does not."""
    if old["argv"] != new["argv"]:
        return f"made with other settings ({difference(old['argv'], new['argv'])})"
    if old["inputs"] is None:
        return None  # recorded before inputs were: only the command line is known
    for path in sorted(set(old["inputs"]) | set(new["inputs"])):
        was, now = old["inputs"].get(path), new["inputs"].get(path)
        if was != now:
            if now is None:
                return f"made from {path}, which is gone"
            return f"made from another version of {path} (it has changed since)"
    return None


def refuse_other_settings(
    name: str, cmds: Sequence[jobs.Job], record: dict[str, dict], out: Path
) -> None:
    """Raise ReproductionError if an output of `cmds` was made with another command line or
    from other input files than the jobs would use now."""
    for cmd in cmds:
        old = record.get(_key(cmd, out))
        why = None if old is None else changed(old, made(cmd))
        if why is not None:
            raise ReproductionError(
                f"step {name}: {_key(cmd, out)} was {why}; use another ", Param("out"),
                ", the same settings, or ", Param("force", True), " to remake it",
            )  # fmt: skip


def check_settings(s: Reproduction, chosen: Sequence[str], force: bool) -> None:
    """Refuse (before any work) a rerun whose settings differ from those a chosen step's
    existing outputs were made with, unless `force` (then those steps are remade)."""
    check_step_settings(s.out, steps(s), chosen, force)


def check_step_settings(out: Path, step_list: Sequence[Step], chosen, force: bool) -> None:
    record = read_settings(out)
    for st in step_list:
        if st.name not in chosen or force or st.derived:
            continue
        try:
            cmds = st.commands()
        except FileNotFoundError:  # it reads an earlier step's output: checked when it runs
            continue
        refuse_other_settings(st.name, cmds, record, out)


def _record(out: Path, cmd: jobs.Job) -> None:
    from swarmjoco.io import atomic_write_text

    record = read_settings(out)
    record[_key(cmd, out)] = made(cmd)
    atomic_write_text(out / SETTINGS_FILE, json.dumps(record, indent=1, sort_keys=True) + "\n")


def record_command(path: Path, line: str) -> None:
    """Add a command line to a commands.sh, unless it is there already (a job resumed after a
    stop runs the same command again; listed twice, the script would refuse its own outputs)."""
    if path.exists() and line in path.read_text().splitlines():
        return
    with open(path, "a") as sh:
        sh.write(line + "\n")


def step_done(step: Step) -> bool:
    """Whether every output of a step exists (a step that needs another is not done while
    that one is not)."""
    try:
        return all(p.exists() for c in step.commands() for p in c.outputs)
    except FileNotFoundError:  # it reads an earlier step's output that is not there yet
        return False


# ----------------------------------------------------------------------------------------------
# Running
def run_steps(s: Reproduction, chosen: Sequence[str], force: bool = False, echo=print) -> dict:
    """Run the chosen steps in order, each job in this process; a job whose outputs all exist
    is skipped unless `force`. Returns {step: "done" | "skipped"}. Raises ReproductionError if
    a job fails (its error, also in its step's log) or a step needs one whose outputs are
    missing; KeyboardInterrupt stops it, and the same call resumes (a postevaluation or a
    disruption test from its finished chunks)."""
    return run_step_list(s.out, steps(s), chosen, force, echo)


def run_step_list(
    out: Path, step_list: Sequence[Step], chosen: Sequence[str], force: bool = False, echo=print
) -> dict:
    """run_steps for any steps writing into `out` (in the order of `step_list`). A derived
    step (a summary of other outputs) whose outputs were made otherwise is redone, not
    refused."""
    by_name = {st.name: st for st in step_list}
    status: dict[str, str] = {}
    check_step_settings(out, step_list, chosen, force)
    for name in chosen:  # refused before anything is written
        need = by_name[name].needs
        if need and need not in chosen and not step_done(by_name[need]):
            raise ReproductionError(f"step {name} needs step {need}'s outputs; run it first")
    (out / "logs").mkdir(parents=True, exist_ok=True)
    for st in (st for st in step_list if st.name in chosen):
        name = st.name
        if st.needs and not step_done(by_name[st.needs]):
            raise ReproductionError(f"step {name} needs step {st.needs}'s outputs; run it first")
        t0 = time.time()
        ran, why = 0, None
        log = out / "logs" / f"{name}.log"
        cmds = st.commands()
        if not force and not st.derived:  # its inputs exist now: the check that had to wait
            refuse_other_settings(name, cmds, read_settings(out), out)
        for cmd in cmds:
            present = [p.exists() for p in cmd.outputs]
            old = read_settings(out).get(_key(cmd, out))
            stale = st.derived and old is not None and changed(old, made(cmd))
            if all(present) and not force and not stale:
                continue
            why = why or stale
            # outputs left by an interrupted job (each file is written atomically) are
            # replaced: the job is deterministic, so they come back the same
            replace = any(present)
            line = shlex.join(["swarmjoco", *cmd.argv, *(["--force"] if replace else [])])
            record_command(out / "commands.sh", line)
            with open(log, "a") as f:
                f.write(f"$ {line}\n")
                f.flush()
                try:
                    with contextlib.redirect_stdout(f), contextlib.redirect_stderr(f):
                        said = cmd.run(force=replace)
                except (ValueError, OSError) as exc:  # the library's errors: one line each
                    f.write(f"error: {error_line(exc)}\n")  # the log's lines are commands
                    raise ReproductionError(
                        f"step {name}: ", *parts(exc), f" (see {log})"
                    ) from None
                f.write("".join(x + "\n" for x in said))
            _record(out, cmd)
            ran += 1
        if ran:
            redone = f" (redone: its outputs were {why})" if why else ""
            echo(f"{name}: {ran} command(s) in {time.time() - t0:.0f} s{redone}")
            status[name] = "done"
        else:
            echo(f"{name}: done before, skipped")
            status[name] = "skipped"
    return status


def default_label(path: Path) -> str:
    """A genotype's name: its run's folder (results/search/cmaes-s0 for .../run-00/champion.json,
    with the run number when it is not run 0)."""
    parent = path.resolve().parent
    if parent.name.startswith("run-"):
        return parent.parent.name + ("" if parent.name == "run-00" else f"/{parent.name}")
    return parent.name


def parse_steps(text: str) -> tuple[str, ...]:
    chosen = tuple(x.strip() for x in text.split(",") if x.strip())
    unknown = [x for x in chosen if x not in STEPS]
    if unknown or not chosen:
        raise ReproductionError(
            f"--steps takes a comma-separated list of {', '.join(STEPS)}, not {text!r}"
        )
    return chosen

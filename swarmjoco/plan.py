"""A plan of evolution runs (a study, a campaign), continued across sittings by one command.

A plan is a TOML file beside its runs:

    [defaults]              # keys every run gets unless it sets its own
    workers = 1
    [[run]]
    name = "cmaes-s0"       # the run's folder, next to the plan (or `out`, relative to it)
    cpu_hours = 2.0         # its evaluation budget
    goal = 0.9              # optional: see below (postevaluation_repeats, _cycles: its size;
                            # postevaluate_at: the validated success that calls for it)
    algorithm = "cmaes"     # then any key of an evolve --config file ([task] included)
    seed = 0

`run_plan` (`swarmjoco study --plan PLAN.toml`) works through the runs whose budget is not
spent, `jobs` at a time, each in a worker process of its own that calls the library's evolution
(swarmjoco.jobs.Evolve: what `swarmjoco evolve --out NAME --config NAME/config.toml` does, so a
run's folder holds the exact command that also continues it), and stops them with SIGINT at
the sitting's deadline: every completed generation is in each run's checkpoint, and the next
call resumes there. A run's output goes to NAME/evolve.log. Every run folder is checked
against its settings before any work (`check_folders`), and `status` says where each run is.

A run may also have a `goal` (a success rate, e.g. 0.9). Whenever its champion's validated
success reaches `postevaluate_at` (default: the goal; a validation of 2 x 48 trials misses a
group at the goal about half the time, so a lower bar catches more) in both environments, the
run is paused and the champion gets the
full postevaluation (swarmjoco.jobs.Postevaluate, 2 x 1,200 trials of 10,000 cycles, in a
worker process too) into NAME/postevaluation/gen-GGGGG/ (of a copy of the champion kept there as
genotype.json, since the run's champion.json moves on), in the run's own team and hardware
(as its validation); if it succeeds at the goal in both environments the run is done
(NAME/goal.json says so, with the postevaluation's figures), otherwise evolution resumes. A
postevaluation cut off by the deadline resumes from the chunks of trials it kept.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from swarmjoco import stopping
from swarmjoco.argv import error_line, world_of
from swarmjoco.errors import parts
from swarmjoco.evolution.checkpoint import read_meta
from swarmjoco.evolution.params import EvolutionError, Settings, build_settings
from swarmjoco.evolution.run import CHECKPOINT, POSTEVALUATIONS, prepare, run_directory
from swarmjoco.io import atomic_write_bytes
from swarmjoco.jobs import Evolve, Job, Postevaluate
from swarmjoco.runspec import POSTEVALUATION_REPEATS, RunSpec
from swarmjoco.task import POSTEVALUATION_CYCLES, postevaluation_config, preset

GOAL = "goal.json"
KEPT_GENOTYPE = "genotype.json"  # a postevaluated champion's genotype, beside its postevaluation
POLL = 2.0  # s between two looks at the running children


@dataclass(frozen=True)
class PlannedRun:
    name: str
    cpu_seconds: float
    config: dict  # an evolve --config table (cpu_seconds and runs = 1 included)
    directory: Path  # the --out folder; the run itself is in directory/run-00
    goal: float | None = None  # stop once the champion's postevaluation reaches this in both
    postevaluate_at: float | None = None  # validated success that calls for it (None: goal)
    postevaluation_repeats: int = POSTEVALUATION_REPEATS  # the paper's 1,200 trials per env
    postevaluation_cycles: int = POSTEVALUATION_CYCLES
    settings: Settings | None = field(default=None, compare=False, repr=False)  # as checked

    @property
    def run_dir(self) -> Path:
        return run_directory(self.directory, 0)

    def spent(self) -> float:
        """Evaluation CPU-seconds spent so far (0 before the first checkpoint)."""
        ckpt = self.run_dir / CHECKPOINT
        return float(read_meta(ckpt)["cpu"]) if ckpt.exists() else 0.0

    def complete(self) -> bool:
        return self.spent() >= self.cpu_seconds or (self.directory / GOAL).exists()

    def champion(self) -> dict | None:
        """The champion's metadata (its validation, generation), or None."""
        path = self.run_dir / "champion.json"
        if not path.exists():
            return None
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError):
            return None  # being replaced: look again later
        return {k: v for k, v in meta.items() if k != "genes"}

    def champion_due(self) -> dict | None:
        """The champion, if it reached the goal in validation and was not postevaluated yet."""
        c = self.champion() if self.goal is not None else None
        bar = self.goal if self.postevaluate_at is None else self.postevaluate_at
        if c is None or min(c["validation"]["success"].values()) < bar:
            return None
        if (self.postevaluation_dir(c) / "postevaluation.json").exists():
            return None
        return c

    def postevaluation_dir(self, champion: dict) -> Path:
        return self.directory / POSTEVALUATIONS / f"gen-{int(champion['generation']):05d}"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def config_toml(config: dict) -> str:
    """An evolve --config file of a run's settings."""
    task = config.get("task", {})
    lines = [f"{k} = {_toml_value(v)}" for k, v in config.items() if k != "task"]
    if task:
        lines += ["", "[task]"] + [f"{k} = {_toml_value(v)}" for k, v in task.items()]
    return "\n".join(lines) + "\n"


def read_plan(path: str | Path) -> list[PlannedRun]:
    """The plan's runs, each checked as `evolve` would check it (errors before any work)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise EvolutionError(f"{path}: no such plan file") from None
    except tomllib.TOMLDecodeError as exc:
        raise EvolutionError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(raw) - {"defaults", "run"})
    if unknown:
        raise EvolutionError(f"{path}: unknown key {unknown[0]!r}; a plan has [defaults], [[run]]")
    defaults = raw.get("defaults", {})
    runs = []
    for i, entry in enumerate(raw.get("run", [])):
        entry = {**defaults, **entry}
        name = entry.pop("name", None)
        if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
            raise EvolutionError(f"{path}: run {i + 1} needs a name (a folder name), not {name!r}")
        out = entry.pop("out", name)
        if not isinstance(out, str) or not out:
            raise EvolutionError(f"{path}: run {name!r}: out must be a folder, not {out!r}")
        goal = entry.pop("goal", None)
        if goal is not None and (
            isinstance(goal, bool) or not isinstance(goal, int | float) or not 0 < goal <= 1
        ):
            raise EvolutionError(f"{path}: run {name!r}: goal must be in (0, 1], not {goal!r}")
        at = entry.pop("postevaluate_at", None)
        if at is not None and (
            goal is None
            or isinstance(at, bool)
            or not isinstance(at, int | float)
            or not 0 < at <= goal
        ):
            raise EvolutionError(
                f"{path}: run {name!r}: postevaluate_at must be in (0, goal] with a goal, "
                f"not {at!r}"
            )
        pe = {}
        sizes = (("postevaluation_repeats", POSTEVALUATION_REPEATS),
                 ("postevaluation_cycles", POSTEVALUATION_CYCLES))  # fmt: skip
        for key, default in sizes:
            v = entry.pop(key, default)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise EvolutionError(f"{path}: run {name!r}: {key} must be an integer >= 1")
            pe[key] = v
        hours = entry.pop("cpu_hours", None)
        if isinstance(hours, bool) or not isinstance(hours, int | float) or hours <= 0:
            raise EvolutionError(f"{path}: run {name!r} needs cpu_hours > 0, not {hours!r}")
        config = {**entry, "cpu_seconds": float(hours) * 3600.0, "runs": 1}
        config.pop("generations", None)
        checked = config
        start = config.get("initial_genotype")
        if isinstance(start, str) and start and not Path(start).is_absolute():
            # named relative to the plan's folder; the run's config.toml sits in its own folder
            config["initial_genotype"] = os.path.relpath(path.parent / start, path.parent / out)
            checked = {**config, "initial_genotype": os.path.abspath(path.parent / start)}
        try:
            settings = _check(checked)
        except EvolutionError as exc:
            raise EvolutionError(f"{path}: run {name!r}: ", *parts(exc)) from None
        goal = None if goal is None else float(goal)
        runs.append(
            PlannedRun(
                name,
                float(hours) * 3600.0,
                config,
                path.parent / out,
                goal,
                None if at is None else float(at),
                **pe,
                settings=settings,
            )
        )
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise EvolutionError(f"{path}: two runs share a name")
    if not runs:
        raise EvolutionError(f"{path}: no [[run]] in the plan")
    return runs


def _check(config: dict) -> Settings:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "config.toml"
        f.write_text(config_toml(config))
        return build_settings(f)


def check_folders(runs: list[PlannedRun]) -> None:
    """Check every unfinished run's folder against its settings (swarmjoco.evolution.prepare:
    a checkpoint of other parameters, a log that is not the checkpoint's, a folder that is not
    a run); reads only. Raises EvolutionError naming the run."""
    for r in runs:
        if r.settings is None or r.complete():
            continue
        try:
            prepare(r.directory, r.settings)
        except EvolutionError as exc:
            raise EvolutionError(f"run {r.name!r}: ", *parts(exc)) from None


def status(runs: list[PlannedRun]) -> list[str]:
    """One line per run: its CPU-hours against its budget, its champion's validated success
    (L / R) and what it waits for."""
    lines = []
    for r in runs:
        line = f"{r.name}: {r.spent() / 3600:.2f} of {r.cpu_seconds / 3600:.2f} CPU-h"
        c = r.champion()
        if c is not None and "validation" in c:
            rate = c["validation"]["success"]
            line += (
                f", champion of generation {c['generation']} validated at "
                f"{100 * rate['L']:.1f}% / {100 * rate['R']:.1f}%"
            )
        if (r.directory / GOAL).exists():
            line += ", goal reached"
        elif r.complete():
            line += ", budget spent"
        else:
            due = r.champion_due()
            if due is not None:
                line += f", the generation-{due['generation']} champion due for postevaluation"
        lines.append(line)
    return lines


def evolve_job(run: PlannedRun) -> Evolve:
    return Evolve(str(run.directory), str(run.directory / "config.toml"))


# ----------------------------------------------------------------------------------------------
# Worker processes
def _work(job: Job, log: str, force: bool, errors) -> None:
    """A worker process: its own session (so that a Ctrl-C at the runner's terminal reaches
    only the runner, which stops its workers in order), SIGINT raising KeyboardInterrupt (a
    runner started in the background ignores SIGINT, and would pass that on), its output
    appended to `log`. Exit status 0, 130 (interrupted), 2 (a library error, sent to
    `errors`) or 1 (anything else, its traceback in the log)."""
    os.setsid()
    signal.signal(signal.SIGINT, stopping.ask_stop)  # as Python's own, and not lost (stopping)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(fd, 1)  # also this worker's own pool processes and C libraries write here
    os.dup2(fd, 2)
    os.close(fd)
    code = 0
    try:
        for line in job.run(force=force):
            print(line, flush=True)
    except KeyboardInterrupt:
        print(job.interrupted(), file=sys.stderr, flush=True)
        code = 130
    except (ValueError, OSError) as exc:
        line = error_line(exc)  # as the command says it: its parameters are flags
        print(f"swarmjoco {job.argv[0]}: error: {line}", file=sys.stderr, flush=True)
        errors.send(line)
        code = 2
    sys.exit(code)


class Worker:
    """A job in a worker process (multiprocessing, spawned: a fresh interpreter, as a command
    would be), with the poll/stop interface the runner needs."""

    def __init__(self, job: Job, log: Path, force: bool = False):
        ctx = multiprocessing.get_context("spawn")
        self._errors, sender = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_work, args=(job, str(log), force, sender))
        self.process.start()
        sender.close()

    @property
    def pid(self) -> int:
        return int(self.process.pid)

    def poll(self) -> int | None:
        """The exit status, or None while it runs."""
        return self.process.exitcode

    @property
    def returncode(self) -> int | None:
        return self.process.exitcode

    def error(self) -> str | None:
        """The library error it stopped on, if any."""
        try:
            return str(self._errors.recv()) if self._errors.poll() else None
        except (EOFError, OSError):
            return None

    def signal(self, sig: int) -> None:
        """`sig` to its session (its own pool processes too), or to it alone before it has one."""
        try:
            os.killpg(self.pid, sig)
        except ProcessLookupError:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self) -> None:
        """SIGINT (it saves what is complete), then SIGKILL after STOP_GRACE seconds."""
        if self.poll() is None:
            self.signal(signal.SIGINT)
        self.process.join(STOP_GRACE)
        if self.poll() is None:
            self.signal(signal.SIGKILL)
            self.process.join()


def _failed(what: str, run: PlannedRun, worker: Worker) -> EvolutionError:
    why = worker.error() or f"exit {worker.returncode}"
    return EvolutionError(f"{run.name}: {what} failed ({why}); see {run.directory}/evolve.log")


def _start(run: PlannedRun) -> Worker:
    run.directory.mkdir(parents=True, exist_ok=True)
    cfg = run.directory / "config.toml"
    text = config_toml(run.config)
    if not cfg.exists() or cfg.read_text() != text:
        cfg.write_text(text)
    with open(run.directory / "evolve.log", "ab") as log:
        log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} start\n".encode())
    return Worker(evolve_job(run), run.directory / "evolve.log")


def champion_postevaluation(run: PlannedRun, champion: dict, workers: int) -> Postevaluate:
    """The full postevaluation of the run's champion, in the run's own team and hardware (as its
    validation: swarmjoco.evolution.validation.validation_config)."""
    if run.settings is not None:
        task = run.settings.params.task
    else:
        task = preset("evolution", **run.config.get("task", {}))
    return Postevaluate(
        str(run.postevaluation_dir(champion) / KEPT_GENOTYPE),
        str(run.postevaluation_dir(champion)),
        f"{run.name} gen {champion['generation']}",
        postevaluation_config(run.postevaluation_cycles, **world_of(task)),
        RunSpec(repeats=run.postevaluation_repeats, workers=workers),
    )


def keep_champion(run: PlannedRun, champion: dict) -> Path:
    """The champion's genotype file, copied once into its postevaluation folder (the
    postevaluation is made from the copy): a run's champion.json moves on, and a group that was
    postevaluated stays one that can be reproduced and analysed."""
    kept = run.postevaluation_dir(champion) / KEPT_GENOTYPE
    if kept.exists():
        return kept
    source = run.run_dir / "champion.json"
    data = source.read_bytes()
    try:
        generation = json.loads(data)["generation"]
    except (ValueError, KeyError, TypeError):
        raise EvolutionError(f"{source}: not a champion file (no generation)") from None
    if generation != champion["generation"]:
        raise EvolutionError(
            f"{source}: the champion of generation {generation}, not {champion['generation']}"
        )
    kept.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(kept, data)
    return kept


def postevaluate_champion(run: PlannedRun, champion: dict, workers: int, deadline: float) -> bool:
    """The full postevaluation of the run's champion (of its copy kept beside it); True if it
    reached the goal in both. One cut off (at the deadline, or by a stop) resumes from the
    chunks of trials it kept."""
    keep_champion(run, champion)
    job = champion_postevaluation(run, champion, workers)
    log = run.directory / "evolve.log"
    with open(log, "ab") as f:
        f.write(
            f"# postevaluation of the champion of generation {champion['generation']}\n".encode()
        )
    # outputs written only in part (stopped while writing them) are replaced: it starts afresh
    worker = Worker(job, log, force=any(Path(f).exists() for f in job.outputs))
    try:
        while worker.poll() is None:
            if time.monotonic() > deadline:
                worker.stop()
                return False
            time.sleep(POLL)
    finally:
        worker.stop()  # also when this runner is interrupted
    if worker.returncode != 0:
        raise _failed("postevaluation", run, worker)
    return judge(run, champion)


def judge(run: PlannedRun, champion: dict) -> bool:
    """Read the champion's postevaluation; at the goal in both environments, write goal.json."""
    out = run.postevaluation_dir(champion)
    report = json.loads((out / "postevaluation.json").read_text())
    envs = report["genotypes"][0]["envs"]
    rates = {e: envs[e]["success_rate"] for e in envs}
    reached = min(rates.values()) >= run.goal
    if reached:
        (run.directory / GOAL).write_text(
            json.dumps(
                {
                    "goal": run.goal,
                    "success_rate": rates,
                    "generation": champion["generation"],
                    "cpu_seconds": champion["cpu_seconds"],
                    "postevaluation": str(out.relative_to(run.directory)),
                },
                indent=1,
            )
            + "\n"
        )
    return reached


STOP_GRACE = 120.0  # s a worker has after SIGINT before it is killed (checkpoints survive)


def run_plan(path: str | Path, hours: float, jobs: int = 1, echo=print) -> list[PlannedRun]:
    """Continue the plan's unfinished runs for at most `hours` of wall time; returns them all.

    Raises EvolutionError (one line) for a bad plan or run folder, before any work, or when a
    run's evolution or postevaluation fails; KeyboardInterrupt (SIGINT, and SIGTERM where the
    command maps it so) stops every run as the deadline does."""
    runs = read_plan(path)
    check_folders(runs)
    deadline = time.monotonic() + hours * 3600.0
    todo = [r for r in runs if not r.complete()]
    active: dict[str, tuple[PlannedRun, Worker]] = {}
    try:
        while (todo or active) and time.monotonic() < deadline:
            while todo and len(active) < jobs:
                r = todo.pop(0)
                due = r.champion_due()
                if due is not None:  # validated at the goal in an earlier sitting
                    echo(f"{r.name}: postevaluating the generation-{due['generation']} champion")
                    if postevaluate_champion(r, due, 1, deadline) or r.complete():
                        echo(f"{r.name}: goal reached" if r.complete() else f"{r.name}: done")
                        continue
                    if time.monotonic() >= deadline:
                        break
                echo(f"{r.name}: {r.spent() / 3600:.2f} of {r.cpu_seconds / 3600:.2f} CPU-h")
                active[r.name] = (r, _start(r))
            time.sleep(POLL)
            for name, (r, proc) in list(active.items()):
                if proc.poll() is None and r.champion_due() is not None:
                    proc.stop()  # paused for its champion's postevaluation, then resumed
                    del active[name]
                    todo.insert(0, r)
                    continue
                if proc.poll() is not None:
                    del active[name]
                    echo(f"{name}: exit {proc.returncode}, {r.spent() / 3600:.2f} CPU-h")
                    if proc.returncode not in (0, 130):
                        raise _failed("evolve", r, proc)
                    if r.champion_due() is not None:
                        todo.insert(0, r)
    finally:
        for _name, (_r, proc) in active.items():
            if proc.poll() is None:
                proc.signal(signal.SIGINT)  # all at once, then wait for each
        for name, (r, proc) in active.items():
            proc.stop()
            echo(f"{name}: stopped at {r.spent() / 3600:.2f} CPU-h (resumes next time)")
    return runs

"""A plan of evolution runs (a study, a campaign), continued across sittings by one command.

A plan is a TOML file beside its runs:

    [defaults]              # keys every run gets unless it sets its own
    workers = 1
    [[run]]
    name = "cmaes-s0"       # the run's folder, next to the plan (or `out`, relative to it)
    cpu_hours = 2.0         # its evaluation budget
    goal = 0.9              # optional: see below (postevaluation_repeats, _cycles: its size)
    algorithm = "cmaes"     # then any key of an evolve --config file ([task] included)
    seed = 0

`run_plan` works through the runs whose budget is not spent, `jobs` at a time, each as
`swarmjoco evolve --out NAME --config NAME/config.toml` in a child process (so a run's folder
holds the exact command that continues it), and stops them with SIGINT at the sitting's
deadline: every completed generation is in each run's checkpoint, and the next call resumes
there. A run's output goes to NAME/evolve.log.

A run may also have a `goal` (a success rate, e.g. 0.9). Whenever its champion's validated
success reaches the goal in both environments, the run is paused and the champion gets the
full postevaluation (`swarmjoco postevaluate`, 2 x 1,200 trials of 10,000 cycles) into
NAME/postevaluation/gen-GGGGG/; if it succeeds at the goal in both environments the run is done
(NAME/goal.json says so, with the postevaluation's figures), otherwise evolution resumes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from swarmjoco.evolution.checkpoint import read_meta
from swarmjoco.evolution.params import EvolutionError, build_settings
from swarmjoco.evolution.run import CHECKPOINT, run_directory

GOAL = "goal.json"
POLL = 2.0  # s between two looks at the running children


@dataclass(frozen=True)
class PlannedRun:
    name: str
    cpu_seconds: float
    config: dict  # an evolve --config table (cpu_seconds and runs = 1 included)
    directory: Path  # the --out folder; the run itself is in directory/run-00
    goal: float | None = None  # stop once the champion's postevaluation reaches this in both
    postevaluation_repeats: int = 100  # the paper's 1,200 trials per environment
    postevaluation_cycles: int = 10_000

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
        if c is None or min(c["validation"]["success"].values()) < self.goal:
            return None
        if (self.postevaluation_dir(c) / "postevaluation.json").exists():
            return None
        return c

    def postevaluation_dir(self, champion: dict) -> Path:
        return self.directory / "postevaluation" / f"gen-{int(champion['generation']):05d}"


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
        pe = {}
        for key, default in (("postevaluation_repeats", 100), ("postevaluation_cycles", 10_000)):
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
            _check(checked)
        except EvolutionError as exc:
            raise EvolutionError(f"{path}: run {name!r}: {exc}") from None
        goal = None if goal is None else float(goal)
        runs.append(PlannedRun(name, float(hours) * 3600.0, config, path.parent / out, goal, **pe))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise EvolutionError(f"{path}: two runs share a name")
    if not runs:
        raise EvolutionError(f"{path}: no [[run]] in the plan")
    return runs


def _check(config: dict) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "config.toml"
        f.write_text(config_toml(config))
        build_settings(f)


def evolve_command(run: PlannedRun) -> list[str]:
    return [
        sys.executable,
        "-m",
        "swarmjoco",
        "evolve",
        "--out",
        str(run.directory),
        "--config",
        str(run.directory / "config.toml"),
        "--quiet",
    ]


def _start(run: PlannedRun) -> subprocess.Popen:
    run.directory.mkdir(parents=True, exist_ok=True)
    cfg = run.directory / "config.toml"
    text = config_toml(run.config)
    if not cfg.exists() or cfg.read_text() != text:
        cfg.write_text(text)
    with open(run.directory / "evolve.log", "ab") as log:  # the child keeps its own descriptor
        log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} start\n".encode())
        log.flush()
        return _popen(evolve_command(run), log)


def _default_sigint() -> None:  # in the child, before exec
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _popen(cmd: list[str], log) -> subprocess.Popen:
    """A child in its own session with SIGINT at its default: a runner started in the background
    (`nohup ... &`) ignores SIGINT, and a child would inherit that and never stop cleanly."""
    return subprocess.Popen(
        cmd, stdout=log, stderr=log, start_new_session=True, preexec_fn=_default_sigint
    )


def postevaluate_champion(run: PlannedRun, champion: dict, workers: int, deadline: float) -> bool:
    """The full postevaluation of the run's champion; True if it reached the goal in both."""
    out = run.postevaluation_dir(champion)
    cmd = [
        sys.executable,
        "-m",
        "swarmjoco",
        "postevaluate",
        str(run.run_dir / "champion.json"),
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--label",
        f"{run.name} gen {champion['generation']}",
        "--repeats",
        str(run.postevaluation_repeats),
        "--cycles",
        str(run.postevaluation_cycles),
        "--quiet",
        "--force",
    ]
    with open(run.directory / "evolve.log", "ab") as log:
        log.write(
            f"# postevaluation of the champion of generation {champion['generation']}\n".encode()
        )
        log.flush()
        proc = _popen(cmd, log)
        try:
            while proc.poll() is None:
                if time.monotonic() > deadline:
                    _stop(proc)
                    return False
                time.sleep(POLL)
        finally:
            _stop(proc)  # also when this runner is interrupted
    if proc.returncode != 0:
        raise EvolutionError(f"{run.name}: postevaluation failed; see {run.directory}/evolve.log")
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


STOP_GRACE = 120.0  # s a child has to finish after SIGINT before it is killed (checkpoints survive)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=STOP_GRACE)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def run_plan(path: str | Path, hours: float, jobs: int = 1, echo=print) -> list[PlannedRun]:
    """Continue the plan's unfinished runs for at most `hours` of wall time; returns them all."""
    runs = read_plan(path)
    deadline = time.monotonic() + hours * 3600.0
    todo = [r for r in runs if not r.complete()]
    active: dict[str, tuple[PlannedRun, subprocess.Popen]] = {}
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
                    _stop(proc)  # paused for its champion's postevaluation, then resumed
                    del active[name]
                    todo.insert(0, r)
                    continue
                if proc.poll() is not None:
                    del active[name]
                    echo(f"{name}: exit {proc.returncode}, {r.spent() / 3600:.2f} CPU-h")
                    if proc.returncode not in (0, 130):
                        raise EvolutionError(f"{name}: evolve failed; see {r.directory}/evolve.log")
                    if r.champion_due() is not None:
                        todo.insert(0, r)
    finally:
        for _name, (_r, proc) in active.items():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for name, (r, proc) in active.items():
            _stop(proc)
            echo(f"{name}: stopped at {r.spent() / 3600:.2f} CPU-h (resumes next time)")
    return runs


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None, default_plan: str, description: str) -> int:
    """The command line of a plan script (scripts/study.py, scripts/campaign.py)."""
    import argparse

    parser = argparse.ArgumentParser(description=description, allow_abbrev=False)
    parser.add_argument("--plan", default=default_plan, help="plan file (default %(default)s)")
    parser.add_argument(
        "--hours", type=float, required=True, help="wall hours to work this sitting"
    )
    parser.add_argument(
        "--jobs", type=int, default=2, help="runs at a time, one core each (default 2)"
    )
    args = parser.parse_args(argv)
    if args.hours <= 0 or args.jobs < 1:
        parser.error("--hours must be > 0 and --jobs >= 1")
    # stop cleanly on SIGINT or SIGTERM, also when started in the background (which ignores
    # SIGINT): the runs are stopped, their checkpoints kept, and the next call resumes them
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        run_plan(args.plan, args.hours, args.jobs, echo=lambda m: print(m, flush=True))
    except EvolutionError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: stopped; run the same command to resume", file=sys.stderr)
        return 130
    return 0

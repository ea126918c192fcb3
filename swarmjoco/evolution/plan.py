"""A plan of evolution runs (a study, a campaign), continued across sittings by one command.

A plan is a TOML file beside its runs:

    [defaults]              # keys every run gets unless it sets its own
    workers = 1
    [[run]]
    name = "cmaes-s0"       # the run's folder, next to the plan (or `out`, relative to it)
    cpu_hours = 2.0         # its evaluation budget
    algorithm = "cmaes"     # then any key of an evolve --config file ([task] included)
    seed = 0

`run_plan` works through the runs whose budget is not spent, `jobs` at a time, each as
`swarmjoco evolve --out NAME --config NAME/config.toml` in a child process (so a run's folder
holds the exact command that continues it), and stops them with SIGINT at the sitting's
deadline: every completed generation is in each run's checkpoint, and the next call resumes
there. A run's output goes to NAME/evolve.log.
"""

from __future__ import annotations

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


@dataclass(frozen=True)
class PlannedRun:
    name: str
    cpu_seconds: float
    config: dict  # an evolve --config table (cpu_seconds and runs = 1 included)
    directory: Path  # the --out folder; the run itself is in directory/run-00

    @property
    def run_dir(self) -> Path:
        return run_directory(self.directory, 0)

    def spent(self) -> float:
        """Evaluation CPU-seconds spent so far (0 before the first checkpoint)."""
        ckpt = self.run_dir / CHECKPOINT
        return float(read_meta(ckpt)["cpu"]) if ckpt.exists() else 0.0

    def complete(self) -> bool:
        return self.spent() >= self.cpu_seconds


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
        hours = entry.pop("cpu_hours", None)
        if isinstance(hours, bool) or not isinstance(hours, int | float) or hours <= 0:
            raise EvolutionError(f"{path}: run {name!r} needs cpu_hours > 0, not {hours!r}")
        config = {**entry, "cpu_seconds": float(hours) * 3600.0, "runs": 1}
        config.pop("generations", None)
        try:
            _check(config)
        except EvolutionError as exc:
            raise EvolutionError(f"{path}: run {name!r}: {exc}") from None
        runs.append(PlannedRun(name, float(hours) * 3600.0, config, path.parent / out))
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
    log = open(run.directory / "evolve.log", "ab")  # noqa: SIM115 - the child owns it
    log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} start\n".encode())
    log.flush()
    return subprocess.Popen(evolve_command(run), stdout=log, stderr=log, start_new_session=True)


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
                echo(f"{r.name}: {r.spent() / 3600:.2f} of {r.cpu_seconds / 3600:.2f} CPU-h")
                active[r.name] = (r, _start(r))
            time.sleep(2.0)
            for name, (r, proc) in list(active.items()):
                if proc.poll() is not None:
                    del active[name]
                    echo(f"{name}: exit {proc.returncode}, {r.spent() / 3600:.2f} CPU-h")
                    if proc.returncode not in (0, 130):
                        raise EvolutionError(f"{name}: evolve failed; see {r.directory}/evolve.log")
    finally:
        for _name, (_r, proc) in active.items():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for name, (r, proc) in active.items():
            try:
                proc.wait(timeout=600)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            echo(f"{name}: stopped at {r.spent() / 3600:.2f} CPU-h (resumes next time)")
    return runs

"""A run folder and the generation loop: evaluate, tell the optimiser, validate, log, checkpoint.

Outputs. `evolve(out, settings)` writes run k (seed `seed + k`) to `out/run-XX/`:
`evolution.jsonl` (one object per generation), `best.json` (the highest best-of-generation
fitness, with its trial seeds), `champion.json` (the best validated candidate, validation.py),
`fitness.png` (rewritten every generation; cma-mae also `archive.png`) and `checkpoint.npz`;
with several runs `out/fitness.png` shows the best of every run, like the paper's Fig. 4. Run
0's champions fully postevaluated in `out/postevaluation/gen-GGGGG/` (a plan's champion
postevaluations) are ranked by that postevaluation (validation.champion_bar): the one input of
the champion's choice from outside the run, which never changes what evolution does.

A log line holds: generation, best, mean, std, min (cm, over the generation's genotypes), the
optimiser's fields (CMA-ES: sigma, popsize, restart), elapsed_seconds and cpu_seconds (both
cumulative; evaluation only), evaluation_cpu_seconds (this generation), trial_cycles (cumulative,
simulated by evaluation), validation_cpu_seconds (cumulative), best_eta_emitted (the best
genotype's mean emitted eta per robot type over its trials), best_ends (how its trials ended:
light, lost, collisions, time), best_descriptors (its turn contingency, first legs, cohesion,
R_AL's lead and per-environment fitness: docs/model.md, Behaviour descriptors), `validation`
when one ran (every candidate's summary and the champion), then the generation's trial seeds
and the best genes.

Resume. Each generation appends its line to evolution.jsonl (fsync), updates best.json and
champion.json, then replaces the checkpoint, so after a kill at any instant the log holds at least
the checkpoint's generations; on resume lines beyond them (or a torn last line) are dropped,
best.json and champion.json are rewritten from the checkpoint, and the run continues to the same
results as an uninterrupted one. A finished run's log may be kept compressed
(evolution.jsonl.gz, docs/repository.md): it reads the same, and a run that goes on writes it
back as evolution.jsonl first. A checkpoint whose identity differs (other algorithm,
population, seed, trials, operators or task rules; written by the fingerprint scheme that made
the run, params.FINGERPRINT_SCHEMES) is refused with the differing parameters named; the
stopping rules (generations, CPU seconds) are not part of it, so the same command with a larger
--generations extends a run.

CPU seconds. Each evaluation task measures `time.thread_time()` around its engine call, and a
run sums them over its completed generations: the paper's "CPU time" of evaluation, whatever the
number of workers. Validation is counted apart. A run stops at the first generation end at which
its total reaches `cpu_seconds`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import swarmjoco
from swarmjoco import seeds, stopping
from swarmjoco.controllers import ctrnn
from swarmjoco.errors import Param
from swarmjoco.evolution import validation
from swarmjoco.evolution.checkpoint import RunState, load_checkpoint, save_checkpoint
from swarmjoco.evolution.generation import behaviour, evaluate
from swarmjoco.evolution.optimisers import make_algorithm
from swarmjoco.evolution.params import EvolutionError, Settings, fingerprint, genotype_digest
from swarmjoco.evolution.plots import plot_archive, plot_fitness, plot_runs
from swarmjoco.io import atomic_write_bytes, compressed, read_stored, stored
from swarmjoco.machine import differences, machine
from swarmjoco.parallel import SerialMap

CHECKPOINT = "checkpoint.npz"
LOG = "evolution.jsonl"
BEST = "best.json"
POSTEVALUATIONS = "postevaluation"  # beside the run folders: a plan's champion postevaluations
CHAMPION = "champion.json"
PLOT = "fitness.png"
ARCHIVE_PLOT = "archive.png"  # cma-mae's elite archive (plots.plot_archive)
OUR_FILES = (CHECKPOINT, LOG, BEST, CHAMPION, PLOT, ARCHIVE_PLOT)
# the log fields that depend on when and where a session ran, not on the run's numbers
TIMING_KEYS = (
    "elapsed_seconds", "cpu_seconds", "evaluation_cpu_seconds", "validation_cpu_seconds", "session"
)  # fmt: skip


trial_seeds = seeds.generation_seeds  # the n trial seeds of a generation (swarmjoco.seeds)


# ----------------------------------------------------------------------------------------------
@dataclass
class GenerationReport:
    """What one generation cost, for progress displays and benchmarks (seconds)."""

    run: int
    record: dict
    generation_wall: float  # the whole generation, writes included
    evaluation_wall: float  # inside the map call
    task_wall: list  # inside each evaluation task
    cpu: float  # evaluation CPU, summed over tasks
    chunks: int


@dataclass
class RunResult:
    run: int
    seed: int
    directory: Path
    generations: int
    best_fitness: float
    best_generation: int
    stopped: str  # "generations", "cpu_seconds" or "already complete"
    champion: dict | None = None  # the champion's validation summary


def json_line(obj: dict) -> bytes:
    return (json.dumps(obj, allow_nan=False) + "\n").encode()


def read_log(path: str | Path) -> list[dict]:
    """The complete lines of an evolution.jsonl, or of its compressed form evolution.jsonl.gz
    where only that is there (a torn last line is ignored)."""
    data = read_stored(path)
    lines = data.split(b"\n")[:-1]  # the part after the last newline is not a complete line
    return [json.loads(line) for line in lines]


def log_file(directory: str | Path) -> Path | None:
    """The run folder's log as it is kept: evolution.jsonl, or evolution.jsonl.gz (a finished
    run's, docs/repository.md); None where the folder has neither (no run started there)."""
    return stored(Path(directory) / LOG)


def validation_points(log: list[dict]) -> list[dict]:
    """Per validation in a log: generation, cumulative evaluation CPU, the best candidate."""
    points = []
    for rec in log:
        v = rec.get("validation")
        if not v:
            continue
        best = max(v["candidates"], key=validation.champion_key)
        points.append(
            {
                "generation": rec["generation"],
                "cpu_seconds": rec["cpu_seconds"],
                "trial_cycles": rec.get("trial_cycles", 0),
                "best": best,
                "champion": v["champion"],
            }
        )
    return points


def _is_stale_tmp(name: str) -> bool:
    return (
        name.startswith(".")
        and name.endswith(".tmp")
        and any(name.startswith(f".{f}.") for f in OUR_FILES)
    )


class RunFolder:
    """One run's folder: checks it (prepare), then evolves it generation by generation."""

    def __init__(self, directory: Path, index: int, settings: Settings, command: str):
        self.dir = Path(directory)
        self.index = index
        self.seed = settings.seed + index
        self.settings = settings
        self.params = settings.params
        self.command = command
        self.identity = self.params.identity(self.seed)  # a new run's (FINGERPRINT_VERSION)
        self.state: RunState | None = None
        self.log_fix: bytes | None = None  # the log to write back on resume, if it had extra lines
        self.session_first_generation = 0
        self.points: list[dict] = []  # validations so far (for the plot)
        self.interval = validation.interval_trial_cycles(settings.validation)
        # run 0's champions postevaluated in full by a plan (OUT/postevaluation/gen-GGGGG/):
        # a champion is ranked by its postevaluation once it has one (validation.champion_bar)
        self.postevaluations = self.dir.parent / POSTEVALUATIONS
        self.session: dict | None = None  # for the log line of this session's first generation

    # -- checks, no writes ---------------------------------------------------------------------
    def prepare(self) -> None:
        d = self.dir
        if d.exists() and not d.is_dir():
            raise EvolutionError(f"{d} exists and is not a folder")
        ckpt = d / CHECKPOINT
        if not ckpt.exists():
            others = (
                [p.name for p in d.iterdir() if not _is_stale_tmp(p.name)] if d.exists() else []
            )
            if others:
                raise EvolutionError(
                    f"{d} holds {', '.join(sorted(others)[:3])} but no {CHECKPOINT}: it is not a "
                    "swarmjoco evolution run (or it was damaged); move it away or choose "
                    "another ", Param("out"),
                )  # fmt: skip
            return
        st = load_checkpoint(ckpt)
        # the identity these parameters have under the fingerprint scheme that made the run
        identity = self.params.identity(self.seed, st.fingerprint_version)
        if st.identity != identity:
            diff = _differences(st.identity, identity)
            raise EvolutionError(
                f"{d} holds a run with other parameters ({'; '.join(diff)}): use the same "
                "parameters to resume it, or another ", Param("out"), " for a new run",
            )  # fmt: skip
        self._check_log(st)
        self.state = st

    def _check_log(self, st: RunState) -> None:
        path = self.dir / LOG
        n = st.generation
        found = stored(path)
        if found is None:
            if n:
                raise EvolutionError(
                    f"{path} is missing but the checkpoint has {n} generations; restore it "
                    "or start afresh elsewhere"
                )
            return
        data = read_stored(path)
        lines = data.split(b"\n")
        complete = lines[:-1]
        if len(complete) < n:
            raise EvolutionError(
                f"{path} has {len(complete)} generations but the checkpoint {n}: the log "
                "was edited or truncated; restore it or start afresh in another ", Param("out"),
            )  # fmt: skip
        kept = []
        for i in range(n):
            try:
                obj = json.loads(complete[i])
                ok = (
                    obj["generation"] == i
                    and obj["best"] == st.history_best[i]
                    and obj["mean"] == st.history_mean[i]
                )
            except (ValueError, KeyError, TypeError):
                ok = False
            if not ok:
                raise EvolutionError(
                    f"{path}: line {i + 1} does not match the checkpoint; the log is not this run's"
                )
            kept.append(obj)
        self.points = validation_points(kept)
        if len(complete) > n or lines[-1] or found != path:  # found: the .gz of a finished run
            self.log_fix = b"".join(line + b"\n" for line in complete[:n])

    # -- writes ----------------------------------------------------------------------------------
    def open(self, algo) -> None:
        """Create or repair the folder so that it agrees with its checkpoint."""
        self.dir.mkdir(parents=True, exist_ok=True)
        for p in self.dir.iterdir():
            if _is_stale_tmp(p.name):
                p.unlink(missing_ok=True)
        if self.state is None:
            self.state = RunState(identity=self.identity, optimiser=algo.init(self.seed))
            self.state.next_validation = self.interval
            save_checkpoint(self.dir / CHECKPOINT, self.state)
            (self.dir / LOG).unlink(missing_ok=True)
            atomic_write_bytes(self.dir / LOG, b"")
            return
        if self.log_fix is not None:
            atomic_write_bytes(self.dir / LOG, self.log_fix)
            self.log_fix = None
        compressed(self.dir / LOG).unlink(missing_ok=True)  # a run that goes on logs plainly
        if self.state.generation:
            self._write_best()
        if self.state.champion is not None:
            self._write_champion()

    def done(self) -> str | None:
        """Why the run is complete ("generations" or "cpu_seconds"), or None."""
        st, s = self.state, self.settings
        if s.generations is not None and st.generation >= s.generations:
            return "generations"
        if s.cpu_seconds is not None and st.cpu >= s.cpu_seconds:
            return "cpu_seconds"
        return None

    def _meta(self) -> dict:
        return {
            "run": self.index,
            "seed": self.seed,
            "algorithm": self.params.algorithm,
            "version": swarmjoco.__version__,
            "fingerprint": fingerprint(self.state.identity, self.state.fingerprint_version),
            "config": {**self.settings.to_dict(), "seed": self.seed},
        }

    def _write_best(self) -> None:
        st, m = self.state, self._meta()
        ctrnn.save_genotype(
            self.dir / BEST,
            st.best_genes,
            fitness=st.best_fitness,
            generation=st.best_generation,
            run=m["run"],
            seed=m["seed"],
            algorithm=m["algorithm"],
            trial_seeds=st.best_seeds,
            command=st.best_command,
            version=m["version"],
            fingerprint=m["fingerprint"],
            config=m["config"],
        )

    def _write_champion(self) -> None:
        ch = dict(self.state.champion)
        genes = np.array(ch.pop("genes"), dtype=float)
        ctrnn.save_genotype(self.dir / CHAMPION, genes, **ch, **self._meta())

    def _validate(self, algo, genes, fitness, map_fn, chunks, record: dict) -> None:
        st = self.state
        cands = algo.candidates(st.optimiser, genes, fitness)
        summaries, cpu, cycles = validation.validate(
            cands, self.settings.validation, map_fn, chunks, self.params.task
        )
        st.validation_cpu += cpu
        st.validation_trial_cycles += cycles
        st.next_validation = st.trial_cycles + self.interval
        best_i = max(range(len(cands)), key=lambda i: validation.champion_key(summaries[i]))
        best = summaries[best_i]
        old = st.champion
        postevaluated = (
            validation.read_postevaluated(self.postevaluations) if self.index == 0 else {}
        )
        if old is None or validation.champion_key(best) > validation.champion_bar(
            old, postevaluated
        ):
            st.champion = {
                "genes": [float(x) for x in cands[best_i][1]],
                "validation": best,
                "generation": st.generation - 1,
                "candidate": best["label"],
                "cpu_seconds": st.cpu,
                "trial_cycles": st.trial_cycles,
                "validation_set": {
                    "starts": f"P1..P{self.params.task.layout.n_starts}",
                    "repeats": self.settings.validation.repeats,
                    "cycles": self.settings.validation.cycles,
                    "rule": "strict: the first collision fails the trial",
                },
            }
            self._write_champion()
        record["validation"] = {
            "candidates": summaries,
            "cpu_seconds": cpu,
            "trial_cycles": cycles,
            "champion": {
                "generation": st.champion["generation"],
                "candidate": st.champion["candidate"],
                "success": st.champion["validation"]["success"],
                "mean_fitness": st.champion["validation"]["mean_fitness"],
            },
        }
        if postevaluated:  # what the champion was ranked against (validation.champion_bar)
            record["validation"]["postevaluated"] = {str(g): v for g, v in postevaluated.items()}
        record["validation_cpu_seconds"] = st.validation_cpu

    def step(self, algo, map_fn, session_start: float, elapsed0: float) -> GenerationReport:
        """Evaluate one generation, then validate if due, log it, update the files, checkpoint."""
        t0 = time.perf_counter()
        st, p = self.state, self.params
        g = st.generation
        trials = trial_seeds(self.seed, g, p.trials)
        genes, st.optimiser = algo.ask(st.optimiser)
        chunks = int(getattr(map_fn, "parallelism", 1))
        ev = evaluate(genes, trials, p.task, map_fn, chunks, p.fitness_over_envs)
        with stopping.deferred():  # a quick update, whose lazy imports (scipy) must not break
            st.optimiser, extra = algo.tell(st.optimiser, genes, ev.fitness, ev)
        f = ev.fitness
        ib = int(np.argmax(f))
        st.cpu += ev.cpu
        st.trial_cycles += ev.trial_cycles
        st.elapsed = elapsed0 + (time.perf_counter() - session_start)
        record: dict[str, Any] = {
            "generation": g,
            "best": float(f[ib]),
            "mean": float(np.mean(f)),
            "std": float(np.std(f)),
            "min": float(np.min(f)),
            "elapsed_seconds": st.elapsed,
            "cpu_seconds": st.cpu,
            **extra,
            "evaluation_cpu_seconds": ev.cpu,
            "trial_cycles": st.trial_cycles,
            "validation_cpu_seconds": st.validation_cpu,
            **behaviour(ev, ib, p.task.layout),
        }
        st.generation = g + 1
        st.evaluated, st.evaluated_fitness = np.array(genes, dtype=float), f
        st.history_best.append(record["best"])
        st.history_mean.append(record["mean"])
        due = self.interval > 0 and (st.trial_cycles >= st.next_validation or self.done())
        if due:
            self._validate(algo, genes, f, map_fn, chunks, record)
        if self.session is not None:  # this session's first generation: where it runs
            record["session"], self.session = self.session, None
        record["seeds"] = trials
        record["genes"] = [float(x) for x in genes[ib]]
        with open(self.dir / LOG, "ab") as fh:
            fh.write(json_line(record))
            fh.flush()
            os.fsync(fh.fileno())
        if due:
            self.points += validation_points([record])
        if record["best"] > st.best_fitness:
            st.best_fitness, st.best_generation = record["best"], g
            st.best_genes, st.best_seeds = np.array(genes[ib], dtype=float), trials
            st.best_command = self.command
            self._write_best()
        save_checkpoint(self.dir / CHECKPOINT, st)
        return GenerationReport(
            self.index, record, time.perf_counter() - t0, ev.wall, ev.task_wall, ev.cpu, chunks
        )

    def note_machine(self) -> None:
        """Record the machine this session runs on; a resume on another machine or stack goes
        on (its results stay valid, equal within the goldens' tolerance, only not bit-identical
        to a run on one machine) and says so on stderr and in the log."""
        st, here = self.state, machine()
        self.session = {"machine": here}
        last = st.machines[-1]["machine"] if st.machines else None
        if last == here:
            return
        st.machines.append({"generation": st.generation, "machine": here})
        if last is None:
            if st.generation:
                self.session["earlier"] = "not recorded (before machines were recorded)"
            return
        changed = differences(last, here)
        self.session["changed"] = changed
        more = f"; and {len(changed) - 3} more" if len(changed) > 3 else ""
        print(
            f"note: {self.dir} ran on another machine or stack until generation {st.generation} "
            f"({'; '.join(changed[:3])}{more}); it goes on here, no longer bit-identical to a "
            "run on one machine (README, Reproducibility)",
            file=sys.stderr,
        )

    def plot(self) -> None:
        """Its figures: whole, even if a stop is asked meanwhile (stopping.deferred: a
        KeyboardInterrupt within matplotlib's first import or its finalizers breaks it)."""
        with stopping.deferred():
            self._plot()

    def _plot(self) -> None:
        st = self.state
        plot_fitness(
            self.dir / PLOT,
            f"run {self.index} (seed {self.seed}, {self.params.algorithm})",
            st.history_best,
            st.history_mean,
            self.points,
            st.cpu / 3600.0,
        )
        if self.params.algorithm == "cma-mae":
            plot_archive(
                self.dir / ARCHIVE_PLOT,
                f"run {self.index} (seed {self.seed}, cma-mae), generation {st.generation}",
                self.params,
                st,
            )


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            if key == "initial_genotype":  # 84 genes each: their digests
                a, b = (None if v is None else f"genes {genotype_digest(v)}" for v in (a, b))
            out.append(f"{prefix}{key}: {a!r} there, {b!r} here")
    return out


def run_directory(out: Path, index: int) -> Path:
    return Path(out) / f"run-{index:02d}"


# ----------------------------------------------------------------------------------------------
# The job
def prepare(out: str | Path, settings: Settings, command: str = "") -> list[RunFolder]:
    """Check every run folder of `out` against `settings`; raise before any work if one is bad."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise EvolutionError(Param("out"), f" {out} exists and is not a folder")
    folders = [RunFolder(run_directory(out, k), k, settings, command) for k in range(settings.runs)]
    for f in folders:
        f.prepare()
    return folders


def evolve(
    out: str | Path,
    settings: Settings,
    map: Callable | None = None,  # noqa: A002 - DEAP's name for it
    command: str = "",
    progress: bool = True,
    observer: Callable[[GenerationReport], None] | None = None,
    folders: list[RunFolder] | None = None,
    until: Callable[[RunFolder], str | None] | None = None,
) -> list[RunResult]:
    """Run (or resume) `settings.runs` evolutions into `out/run-XX/`.

    Args:
      out: the output folder.
      settings: parameters, seed, stopping rules (workers/scheduler are the caller's business:
        pass the matching `map`, e.g. from `evaluation_map`).
      map: a map(func, *iterables) for evaluation tasks; it may have a `parallelism` attribute
        (the number of chunks per generation). Default: this process.
      command: the command line, recorded in best.json.
      progress: show a tqdm bar per run on stderr.
      observer: called with a GenerationReport after every generation.
      folders: the result of `prepare(out, settings, command)` if already done.
      until: called with the run's folder before its first generation of this session and
        after every generation (its files written and checkpointed); a non-empty string stops
        the run there, as its RunResult.stopped. What it decides must follow from the folder's
        files alone (a recipe's rules: swarmjoco.evolution.recipe), so that a resume after a
        kill stops where an uninterrupted run would.
    """
    map_fn = map if map is not None else SerialMap()
    if folders is None:
        folders = prepare(out, settings, command)
    results = []
    for folder in folders:
        results.append(
            _evolve_run(folder, make_algorithm(settings.params), map_fn, progress, observer, until)
        )
        if settings.runs > 1:
            with stopping.deferred():  # as RunFolder.plot
                plot_runs(
                    Path(out) / PLOT,
                    {f"run {f.index}": f.state.history_best for f in folders if f.state},
                )
    return results


def _result(folder: RunFolder, stopped: str) -> RunResult:
    st = folder.state
    champ = st.champion["validation"] if st.champion else None
    return RunResult(
        folder.index,
        folder.seed,
        folder.dir,
        st.generation,
        st.best_fitness,
        st.best_generation,
        stopped,
        champ,
    )


def _evolve_run(folder: RunFolder, algo, map_fn, progress: bool, observer, until=None) -> RunResult:
    from tqdm import tqdm

    def done() -> str | None:
        return folder.done() or (until(folder) if until is not None else None) or None

    if folder.state is not None and folder.done() is not None:
        return _result(folder, "already complete")  # its files stay as they are
    folder.open(algo)
    st, s = folder.state, folder.settings
    folder.session_first_generation = st.generation
    stopped = done()
    if stopped is not None:
        return _result(folder, stopped)
    folder.note_machine()
    bar = tqdm(
        total=s.generations,
        initial=st.generation,
        desc=f"{folder.dir.name}",
        unit="gen",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    start, elapsed0, cpu0 = time.perf_counter(), st.elapsed, st.cpu
    try:
        while stopped is None:
            rep = folder.step(algo, map_fn, start, elapsed0)
            stopped = done()
            folder.plot()
            bar.update(1)
            champ = st.champion["validation"]["success"] if st.champion else None
            val = f" champion L {champ['L']:.0%} R {champ['R']:.0%}" if champ else ""
            bar.set_postfix_str(
                f"gen {rep.record['generation']} best {rep.record['best']:.2f} "
                f"mean {rep.record['mean']:.2f}{val} left {_time_left(folder, start, cpu0)}"
            )
            if observer is not None:
                observer(rep)
            stopping.check()  # a Ctrl-C swallowed by a finalizer (the plot's) stops here
    finally:
        bar.close()
    return _result(folder, stopped)


def _time_left(folder: RunFolder, start: float, cpu0: float) -> str:
    """Wall time left at this session's pace: to the generation limit or the CPU budget."""
    st, s = folder.state, folder.settings
    wall = time.perf_counter() - start
    options = []
    if s.generations is not None:
        done_here = max(1, st.generation - folder.session_first_generation)
        options.append(wall / done_here * max(0, s.generations - st.generation))
    if s.cpu_seconds is not None and st.cpu > cpu0:
        options.append(wall * max(0.0, s.cpu_seconds - st.cpu) / (st.cpu - cpu0))
    if not options:
        return "?"
    secs = int(round(min(options)))
    return f"{secs // 3600}:{secs % 3600 // 60:02d}:{secs % 60:02d}"

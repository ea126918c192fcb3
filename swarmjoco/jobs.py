"""The work of a `swarmjoco` command as a library call, for the orchestration that runs it.

`swarmjoco reproduce` (swarmjoco.reproduction) and `swarmjoco study` (swarmjoco.evolution.plan)
run evolutions, postevaluations, analyses and films in their own process (or, for a plan's
parallel runs, in worker processes), not through the command line. Each job here is one such
call, described by the values the command would take: `run(force)` does it in this process and
returns the lines the command prints; `argv` is the equivalent command line (without
"swarmjoco"), which the orchestration writes down (commands.sh, settings.json) so that every
output has the command that remakes it; `outputs` are the files it writes, `inputs` the files
it reads (settings.json keeps their digests). Library errors are raised as they come
(ValueError or OSError subclasses, one line each).

The commands themselves (swarmjoco.commands.*) check their flags, build the same job and run it,
so the command line and the orchestration share one implementation. A field left at its
default adds nothing to `argv`, so the jobs the orchestration makes keep their command lines.

A job is a frozen dataclass of plain values: it pickles, so a plan can hand it to a worker.
"""

from __future__ import annotations

import shlex
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from swarmjoco import analysis as an
from swarmjoco import postevaluation as pe
from swarmjoco import task as tk
from swarmjoco.commands import options as op
from swarmjoco.controller import load_genotype
from swarmjoco.engine import Trial
from swarmjoco.geometry import ENVS
from swarmjoco.io import check_output_file
from swarmjoco.trace import trace_trial

# swarmjoco.evolution (DEAP, pycma, pyribs), rendering (GL) and recording (the foxglove-sdk) are
# imported by the jobs that need them: the command line imports this module at every start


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


_ORDER = (".csv", ".png", ".json")


def _wrote(files: dict) -> str:
    return "wrote " + ", ".join(files.values())


def _env_words(envs: tuple[str, ...]) -> list[str]:
    """--env of a job's environments (none for both, the commands' default)."""
    if tuple(envs) == ENVS:
        return []
    if len(envs) != 1 or envs[0] not in ENVS:
        raise ValueError(f"envs must be {ENVS}, ('L',) or ('R',), not {envs!r}")
    return ["--env", envs[0]]


def _extra_words(job, defaults: dict) -> list[str]:
    """The flags of the fields that differ from their defaults (`defaults`: field -> its
    default), in that order: a job made with the defaults keeps the command line it always
    had."""
    words: list[str] = []
    for name, default in defaults.items():
        value = getattr(job, name)
        if value != default:
            words += [op.flag_name(name), value if isinstance(value, str) else f"{value:g}"]
    return words


def _task(world: tuple[str, ...], controller: str) -> dict:
    """The TaskConfig fields of a job's team and hardware flags and its controller."""
    return {**op.task_changes(world), **op.controller_changes(controller)}


def _genes(genotype: str | None, controller: str):
    """The genes of a genotype file (postevaluation's reading of it), or the parameters of the
    heuristic controller, which runs in place of a genotype file."""
    if controller == "ctrnn":
        return pe.load_genotypes([genotype])[0].genes
    return op.heuristic_params()


def _controller_words(genotype: str | None, controller: str) -> list[str]:
    if controller == "ctrnn":
        return [str(genotype)]
    return ["--controller", controller, *([genotype] if genotype else [])]


# ----------------------------------------------------------------------------------------------
class _ReadsGenotype:
    """A job of one genotype file, its `genotype` field (None with the heuristic controller)."""

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: its genotype file (none for the heuristic)."""
        return () if self.genotype is None else (Path(self.genotype),)  # type: ignore[attr-defined]


def _interrupted(command: str, kept: Path, pattern: str, again: str) -> str:
    """What an interrupted resumable job says: whether finished chunks wait in `kept`."""
    if any(kept.glob(pattern)):
        said = f"the finished chunks of trials are kept in {kept}: {again}"
    else:
        said = "no chunk of trials had finished yet: nothing to continue from"
    return f"swarmjoco {command}: interrupted; {said}"


@dataclass(frozen=True)
class Postevaluate:
    """`swarmjoco postevaluate`: genotype files (one, or several: group n. k is the k-th; none
    with the heuristic controller) on P1..P12 x repeats in both environments (or `envs`; paper
    sec. 8.1), resumable from the chunks kept in `out` (postevaluation.PARTIAL_DIR). `label`: a
    group's name, one per file (None: each file's stem; the controller's name for the
    heuristic)."""

    genotype: str | tuple[str, ...]
    out: str
    label: str | tuple[str, ...] | None
    seed: int = 0
    repeats: int = 100
    cycles: int = 10_000
    workers: int = 1
    world: tuple[str, ...] = ()
    envs: tuple[str, ...] = ENVS
    collisions_allowed: int = 0
    controller: str = "ctrnn"
    scheduler: str | None = None
    progress: bool = False  # a bar on stderr

    def __post_init__(self) -> None:
        for name in ("genotype", "label"):  # one file (one label) as a tuple of one
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, (value,) if isinstance(value, str) else tuple(value))

    @property
    def files(self) -> tuple[str, ...]:
        return self.genotype  # type: ignore[return-value]

    @property
    def labels(self) -> tuple[str, ...] | None:
        return self.label  # type: ignore[return-value]

    @property
    def argv(self) -> list[str]:
        controller = [] if self.controller == "ctrnn" else ["--controller", self.controller]
        labels = [w for label in self.labels or () for w in ("--label", label)]
        return [
            "postevaluate", *self.files, *controller, "--out", self.out, *labels,
            "--seed", str(self.seed), *([] if self.progress else ["--quiet"]),
            "--workers", str(self.workers), "--repeats", str(self.repeats),
            "--cycles", str(self.cycles), *self.world, *_env_words(self.envs),
            *_extra_words(self, {"collisions_allowed": 0, "scheduler": None}),
        ]  # fmt: skip

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: its genotype files."""
        return tuple(Path(f) for f in self.files)

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in pe.OUTPUT_FILES.values())

    def run(self, force: bool = False) -> list[str]:
        """Postevaluate and write the outputs; `force` replaces them and starts afresh."""
        if self.controller == "ctrnn":
            labels = None if self.labels is None else list(self.labels)
            genotypes = pe.load_genotypes(list(self.files), labels=labels)
        else:
            label = (self.labels or (self.controller,))[0]
            source = f"--controller {self.controller}"
            genotypes = [pe.Genotype(op.heuristic_params(), label, source)]
        out = pe.prepare_out_dir(self.out, pe.OUTPUT_FILES.values(), force=force)
        report, rows = pe.postevaluate(
            genotypes,
            envs=self.envs,
            repeats=self.repeats,
            cycles=self.cycles,
            collisions_allowed=self.collisions_allowed,
            seed=self.seed,
            workers=self.workers,
            scheduler=self.scheduler,
            progress=self.progress,
            task=_task(self.world, self.controller),
            resume=out,
            restart=force,
        )
        files = pe.write_postevaluation(report, rows, out)
        pe.discard_partial(out)
        lines = []
        for g in report["genotypes"]:
            for env, e in g["envs"].items():
                lo, hi = e["ci95"]
                f = e["failures"]
                lines.append(
                    f"n. {g['index'] + 1} {g['label']} Env. {env}: "
                    f"success {100 * e['success_rate']:.1f}% "
                    f"[{100 * lo:.1f}, {100 * hi:.1f}] of {e['trials']}; failures robot-robot "
                    f"{f['robot_robot']}, robot-wall {f['robot_wall']}, timeout {f['timeout']}"
                )
        return [*lines, _wrote(files)]

    def interrupted(self, again: str = "the same call continues") -> str:
        return _interrupted("postevaluate", Path(self.out) / pe.PARTIAL_DIR, "*.npz", again)


@dataclass(frozen=True)
class Combine:
    """`swarmjoco postevaluate --combine DIR ...`: the postevaluations in `folders` (of the same
    settings) as one, group n. k the k-th (Fig. 6 and Table 1 of them all); runs no trial.
    `label`: a name per group (None: each group's own)."""

    folders: tuple[str, ...]
    out: str
    label: tuple[str, ...] | None = None

    @property
    def argv(self) -> list[str]:
        labels = [w for label in self.label or () for w in ("--label", label)]
        return ["postevaluate", "--combine", *self.folders, "--out", self.out, *labels]

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: each postevaluation's report and trials."""
        names = (pe.OUTPUT_FILES["json"], pe.OUTPUT_FILES["trials"])
        return tuple(Path(f) / n for f in self.folders for n in names)

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in pe.OUTPUT_FILES.values())

    def run(self, force: bool = False) -> list[str]:
        report, rows = pe.combine(self.folders, self.label)
        out = pe.prepare_out_dir(self.out, pe.OUTPUT_FILES.values(), force=force)
        files = pe.write_postevaluation(report, rows, out)
        lines = [
            f"n. {g['index'] + 1} {g['label']}: "
            + ", ".join(
                f"Env. {env} {100 * e['success_rate']:.1f}%" for env, e in g["envs"].items()
            )
            for g in report["genotypes"]
        ]
        return [*lines, _wrote(files)]


@dataclass(frozen=True)
class Compare:
    """`swarmjoco compare RUN_DIR ... --out DIR`: the runs' learning curves (fig4.png, Fig. 4 of
    the paper) and their champions' validated success against CPU-hours (compare.png,
    compare.md, compare.json)."""

    runs: tuple[str, ...]
    out: str

    @property
    def argv(self) -> list[str]:
        return ["compare", *self.runs, "--out", self.out]

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: each run's log (its folder's, or its run-XX folders')."""
        from swarmjoco.evolution.compare import LOG, run_folders

        return tuple(d / LOG for d in run_folders(list(self.runs)))

    @property
    def outputs(self) -> tuple[Path, ...]:
        names = ("fig4.png", "compare.png", "compare.md", "compare.json")
        return tuple(Path(self.out) / n for n in names)

    def run(self, force: bool = False) -> list[str]:
        from swarmjoco.evolution.compare import compare

        summary = compare(list(self.runs), self.out, force=force)
        lines = []
        for r in summary["runs"]:
            c = r["final_champion"]
            champ = (
                "no validation"
                if c is None
                else f"champion L {c['success']['L']:.1%} R {c['success']['R']:.1%}"
            )
            lines.append(
                f"{r['label']} ({r['setting']}): {r['generations']} generations, "
                f"{r['cpu_hours']:.2f} CPU-h, {champ}"
            )
        return [*lines, f"wrote {', '.join(str(p) for p in self.outputs)}"]


@dataclass(frozen=True)
class Analyze(_ReadsGenotype):
    """`swarmjoco analyze trajectory|sound`: one trial of one genotype in one environment (Fig.
    7, sec. 8.3), the `attempts`-th postevaluation trial at most (None: the first trial,
    analysed whether or not it succeeds: --allow-failure); `skip_cycles` (sound) are left out
    of its summary and spectra."""

    analysis: str  # "trajectory" or "sound"
    genotype: str | None  # None with the heuristic controller
    env: str
    out: str
    cycles: int = 10_000
    world: tuple[str, ...] = ()
    attempts: int | None = None
    seed: int = 0
    skip_cycles: int = 0
    controller: str = "ctrnn"

    @property
    def argv(self) -> list[str]:
        trial = ["--allow-failure"] if self.attempts is None else ["--attempts", str(self.attempts)]
        return [
            "analyze", self.analysis, *_controller_words(self.genotype, self.controller),
            "--env", self.env, "--out", self.out, "--cycles", str(self.cycles), *self.world,
            *trial, *_extra_words(self, {"seed": 0, "skip_cycles": 0}),
        ]  # fmt: skip

    def _files(self) -> dict:
        if self.analysis == "trajectory":
            return an.trajectory_files(self.env)
        if self.analysis == "sound":
            return an.sound_files(self.env)
        raise ValueError(f"no single-trial analysis {self.analysis!r}; trajectory or sound")

    @property
    def outputs(self) -> tuple[Path, ...]:
        # the data first, then the figures, then the summary: the order a reproduction's
        # settings.json has always been keyed by (its first output)
        names = sorted(self._files().values(), key=lambda n: _ORDER.index(Path(n).suffix))
        return tuple(Path(self.out) / n for n in names)

    def run(self, force: bool = False) -> list[str]:
        files = self._files()
        genes = _genes(self.genotype, self.controller)
        out = pe.prepare_out_dir(self.out, files.values(), force=force)
        attempts = an.ATTEMPTS if self.attempts is None else self.attempts
        strict, task = self.attempts is not None, _task(self.world, self.controller)
        if self.analysis == "trajectory":
            summary, rec = an.trajectory_analysis(
                genes, self.env, self.seed, attempts, self.cycles, require_success=strict,
                task=task,
            )  # fmt: skip
            written = an.write_trajectory(out, summary, rec)
            f = summary.get("formation")
            extra = [] if f is None else [
                f"R_AL behind the R_IRs in {100 * f['al_behind_share']:.1f}% of the cycles "
                f"(mean lead {f['al_lead_mean_m']:+.3f} m)"
            ]  # fmt: skip
        else:
            summary, rec, spectra = an.sound_analysis(
                genes, self.env, self.seed, attempts, self.cycles, self.skip_cycles,
                require_success=strict, task=task,
            )  # fmt: skip
            written = an.write_sound_analysis(out, summary, rec, spectra)
            extra = [f"self share of what is heard: {summary['self_share']['overall']:.3f}"]
            extra += [
                f"{name} ({r['kind']}): rotation {r['rotation_rate_rad_s']:+.3f} rad/s, "
                f"turning {r['turning_speed_rad_s']:.3f} rad/s, speed {r['speed_m_s']:.3f} m/s"
                for name, r in summary["robots"].items()
            ]
        t = summary["trial"]
        first = (
            f"Env. {self.env}: {t['start']} repetition {t['repeat']}, {t['end']} after "
            f"{t['cycles']} cycles"
        )
        return [first, *extra, _wrote(written)]


@dataclass(frozen=True)
class Disrupt(_ReadsGenotype):
    """`swarmjoco analyze disrupt`: test A, B (sec. 8.4, Fig. 9) or iid (sec. 8.5, Fig. 10) in
    both environments (or `envs`); `levels` as the command takes them (None: the test's own)."""

    genotype: str | None  # None with the heuristic controller
    test: str  # "A", "B" or "iid"
    out: str
    repeats: int = 100
    cycles: int = 10_000
    workers: int = 1
    world: tuple[str, ...] = ()
    levels: str | None = None
    envs: tuple[str, ...] = ENVS
    seed: int = 0
    controller: str = "ctrnn"
    scheduler: str | None = None
    progress: bool = False  # a bar on stderr

    def __post_init__(self) -> None:
        if self.test not in ("A", "B", "iid"):
            raise ValueError(f"test must be A, B or iid, not {self.test!r}")
        parse_levels(self.levels, self.test)  # a bad level is refused before any work

    @property
    def argv(self) -> list[str]:
        return [
            "analyze", "disrupt", *_controller_words(self.genotype, self.controller),
            "--test", self.test, "--out", self.out, *([] if self.progress else ["--quiet"]),
            "--workers", str(self.workers), "--repeats", str(self.repeats),
            "--cycles", str(self.cycles), *self.world,
            *(["--levels", self.levels] if self.levels else []), *_env_words(self.envs),
            *_extra_words(self, {"seed": 0, "scheduler": None}),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in an.disruption_files(self.test).values())

    def run(self, force: bool = False) -> list[str]:
        genes = _genes(self.genotype, self.controller)
        out = pe.prepare_out_dir(self.out, an.disruption_files(self.test).values(), force=force)
        report = an.disruption_sweep(
            genes,
            self.test,
            repeats=self.repeats,
            cycles=self.cycles,
            seed=self.seed,
            envs=self.envs,
            levels=parse_levels(self.levels, self.test),
            workers=self.workers,
            scheduler=self.scheduler,
            progress=self.progress,
            task=_task(self.world, self.controller),
            resume=out,
            restart=force,
        )
        files = an.write_disruption(out, report)
        shutil.rmtree(an.disruption_partial_dir(out, self.test), ignore_errors=True)
        lines = []
        for r in report["conditions"]:
            what = {
                k: v
                for k, v in r.items()
                if k in ("env", "alpha_deg", "robot_type", "mic", "reduction_pct")
            }
            pct = r["failure_pct"]
            lines.append(
                " ".join(f"{k}={v}" for k, v in what.items())
                + f": failure {pct['total']:.1f}% (timeout {pct['timeout']:.1f}, robot-robot "
                f"{pct['robot_robot']:.1f}, robot-wall {pct['robot_wall']:.1f})"
            )
        return [*lines, _wrote(files)]

    def interrupted(self, again: str = "the same call continues") -> str:
        kept = an.disruption_partial_dir(self.out, self.test)
        return _interrupted("analyze disrupt", kept, "*/*.npz", again)


@dataclass(frozen=True)
class Failures(_ReadsGenotype):
    """`swarmjoco analyze failures`: where a group's postevaluation trials (P1..P12 x `repeats`
    per environment) end at a collision, who hit what (swarmjoco.analysis.failures; not the
    paper's: a diagnostic of the search)."""

    genotype: str | None  # None with the heuristic controller
    out: str
    repeats: int = 4
    cycles: int = 10_000
    workers: int = 1
    world: tuple[str, ...] = ()
    envs: tuple[str, ...] = ENVS
    seed: int = 0
    controller: str = "ctrnn"
    scheduler: str | None = None
    progress: bool = False  # a bar on stderr

    @property
    def argv(self) -> list[str]:
        return [
            "analyze", "failures", *_controller_words(self.genotype, self.controller),
            "--out", self.out, *([] if self.progress else ["--quiet"]),
            "--workers", str(self.workers), "--repeats", str(self.repeats),
            "--cycles", str(self.cycles), *self.world, *_env_words(self.envs),
            *_extra_words(self, {"seed": 0, "scheduler": None}),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        from swarmjoco.analysis.failures import failure_files

        return tuple(Path(self.out) / n for n in failure_files().values())

    def run(self, force: bool = False) -> list[str]:
        from swarmjoco.analysis.failures import failure_files, failure_map, write_failures

        genes = _genes(self.genotype, self.controller)
        out = pe.prepare_out_dir(self.out, failure_files().values(), force=force)
        report = failure_map(
            genes, envs=self.envs, repeats=self.repeats, cycles=self.cycles, seed=self.seed,
            workers=self.workers, task=_task(self.world, self.controller),
            progress=self.progress, scheduler=self.scheduler,
        )  # fmt: skip
        files = write_failures(out, report)
        lines = []
        for env, e in report["envs"].items():
            ends = ", ".join(f"{k.replace('_', '-')} {v}" for k, v in e["ends"].items())
            lines.append(f"Env. {env}: {e['trials']} trials: {ends}")
            lines += [f"  {n} x {place}" for place, n in e["collisions_by_place"].items()]
        return [*lines, _wrote(files)]


@dataclass(frozen=True)
class Reassign(_ReadsGenotype):
    """`swarmjoco analyze reassign`: the role change of sec. 9, from cycle `at` the robots have
    the types `to` (None: the first R_IR and the first R_AL swap), success with and without it
    in both environments (or `envs`)."""

    genotype: str | None  # None with the heuristic controller
    out: str
    at: int
    to: str | None = None
    repeats: int = 100
    cycles: int = 10_000
    workers: int = 1
    world: tuple[str, ...] = ()
    envs: tuple[str, ...] = ENVS
    seed: int = 0
    controller: str = "ctrnn"
    scheduler: str | None = None
    progress: bool = False  # a bar on stderr

    def __post_init__(self) -> None:
        self.after()  # a bad `to` is refused before any work

    def after(self) -> tuple[str, ...] | None:
        """The types from cycle `at`, checked (None: the default swap)."""
        if self.to is None:
            return None
        changes = {**_task(self.world, self.controller), "reassign_team": self.to,
                   "reassign_cycle": self.at}  # fmt: skip
        try:
            return tk.TaskConfig(**changes).reassign_team
        except ValueError as exc:
            raise ValueError(f"to: {exc}") from None

    @property
    def argv(self) -> list[str]:
        return [
            "analyze", "reassign", *_controller_words(self.genotype, self.controller),
            "--out", self.out, "--at", str(self.at), *(["--to", self.to] if self.to else []),
            *([] if self.progress else ["--quiet"]), "--workers", str(self.workers),
            "--repeats", str(self.repeats), "--cycles", str(self.cycles), *self.world,
            *_env_words(self.envs), *_extra_words(self, {"seed": 0, "scheduler": None}),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        from swarmjoco.analysis.reassign import reassignment_files

        return tuple(Path(self.out) / n for n in reassignment_files().values())

    def run(self, force: bool = False) -> list[str]:
        from swarmjoco.analysis.reassign import (
            reassignment_files,
            reassignment_test,
            write_reassignment,
        )

        genes = _genes(self.genotype, self.controller)
        out = pe.prepare_out_dir(self.out, reassignment_files().values(), force=force)
        report = reassignment_test(
            genes,
            self.after(),
            cycle=self.at,
            repeats=self.repeats,
            cycles=self.cycles,
            seed=self.seed,
            envs=self.envs,
            workers=self.workers,
            scheduler=self.scheduler,
            progress=self.progress,
            task=_task(self.world, self.controller),
        )
        files = write_reassignment(out, report)
        s = report["settings"]
        lines = [f"{s['team_before']} -> {s['team_after']} at cycle {s['cycle']}:"]
        for r in report["conditions"]:
            f = r["failure_pct"]
            lo, hi = r["ci95_pct"]
            lines.append(
                f"Env. {r['env']} {r['condition']}: success {r['success_pct']:.1f}% "
                f"[{lo:.1f}, {hi:.1f}] of {r['trials']}; failures robot-robot "
                f"{f['robot_robot']:.1f}%, robot-wall {f['robot_wall']:.1f}%, timeout "
                f"{f['timeout']:.1f}%"
            )
        return [*lines, _wrote(files)]


def one_trial(
    genotype: str | None,
    env: str,
    seed: int,
    start: str,
    cycles: int,
    noise: bool = True,
    mode: str = "postevaluation",
    world: tuple[str, ...] = (),
    controller: str = "ctrnn",
) -> dict:
    """The genes, the trial (`seed` and `start`, P1.. or random) and the task rules of one
    trial, as `trace_trial` takes them (film, view, live)."""
    task = _task(world, controller)
    trial_start = tk.parse_start(start, tk.TaskConfig(**task).layout.n_starts)
    genes = load_genotype(genotype)[0] if controller == "ctrnn" else op.heuristic_params()
    config = tk.preset(mode, cycles=cycles, noise=noise, **task)
    return {"genes": genes, "trial": Trial(0, env, seed, trial_start), "config": config}


@dataclass(frozen=True)
class Film(_ReadsGenotype):
    """`swarmjoco render` (an MP4: `every` cycles a frame at `fps`, `width` x `height` pixels
    from the `camera`, `samples` anti-aliasing samples) or `swarmjoco record` (an MCAP file) of
    one trial: `seed` and `start` (P1.., or random) name it, `mode` its end rules."""

    command: str  # "render" or "record"
    genotype: str | None  # None with the heuristic controller
    env: str
    out: str
    seed: int
    start: str
    cycles: int = 10_000
    world: tuple[str, ...] = ()
    every: int = 1
    fps: float = 10
    mode: str = "postevaluation"
    noise: bool = True
    controller: str = "ctrnn"
    width: int = 640
    height: int = 480
    camera: str = "top"
    samples: int = 0
    progress: bool = False  # render: a bar of the frames on stderr, if it is a terminal

    @property
    def argv(self) -> list[str]:
        video = ["--every", str(self.every), "--fps", f"{self.fps:g}",
                 *_extra_words(self, {"width": 640, "height": 480, "camera": "top",
                                      "samples": 0})]  # fmt: skip
        return [
            self.command, *_controller_words(self.genotype, self.controller), "--env", self.env,
            "--out", self.out, "--mode", self.mode, "--cycles", str(self.cycles), *self.world,
            "--seed", str(self.seed), "--start", self.start,
            *([] if self.noise else ["--noise", "off"]),
            *(video if self.command == "render" else []),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        return (Path(self.out),)

    def video_options(self):
        """The video's rendering.VideoOptions (render)."""
        from swarmjoco.rendering import VideoOptions

        return VideoOptions(
            width=self.width,
            height=self.height,
            fps=float(self.fps),
            every=self.every,
            camera=self.camera,
            samples=self.samples,
        )

    def run(self, force: bool = False) -> list[str]:
        if self.command not in ("render", "record"):
            raise ValueError(f"a film is made by render or record, not {self.command!r}")
        options = self.video_options() if self.command == "render" else None
        trial = one_trial(self.genotype, self.env, self.seed, self.start, self.cycles,
                          self.noise, self.mode, self.world, self.controller)  # fmt: skip
        suffix = ".mp4" if self.command == "render" else ".mcap"
        out = check_output_file(Path(self.out), suffix, force=force)
        log = trace_trial(**trial)
        r = log.result
        team = "" if log.layout.is_paper else f" (team {','.join(log.kinds)})"
        if options is None:
            from swarmjoco.recording import write_mcap

            path = write_mcap(log, out)
            return [
                f"wrote {path}{team}: {log.n_cycles} cycles ({log.n_cycles * 0.1:.1f} s), end "
                f"{r['end']}, fitness {r['fitness']:.2f} cm, final distance "
                f"{r['final_distance']:.3f} m, success {str(r['success']).lower()}"
            ]
        from swarmjoco.rendering import render_video

        bar = None
        if self.progress and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(options.frame_rows(log)), unit="frame", leave=False)
        try:
            n = render_video(log, out, options, progress=None if bar is None else bar.update)
        finally:
            if bar is not None:
                bar.close()
        return [
            f"wrote {self.out}{team}: {n} frames {options.width}x{options.height} at "
            f"{options.fps:g} fps ({options.speed:g}x real time); trial: {log.n_cycles} cycles, "
            f"end {r['end']}, fitness {r['fitness']:.2f} cm"
        ]


@dataclass(frozen=True)
class Evolve:
    """`swarmjoco evolve --out OUT [--config CONFIG] [flags]`: run or resume the evolutions a
    config file describes (swarmjoco.evolution.evolve), with `overrides` (settings keys and
    values, as evolution.build_settings takes them, in the order of their flags) and the team
    and hardware flags `world` over the file; `progress`: the bars on stderr."""

    out: str
    config: str | None = None
    overrides: tuple[tuple[str, object], ...] = ()
    world: tuple[str, ...] = ()
    progress: bool = False

    @property
    def argv(self) -> list[str]:
        config = [] if self.config is None else ["--config", self.config]
        flags = [w for k, v in self.overrides for w in (op.flag_name(k), str(v))]
        return ["evolve", "--out", self.out, *config, *flags, *self.world]

    @property
    def command(self) -> str:
        """The command line recorded in best.json (as `swarmjoco evolve` records its own)."""
        return shlex.join(["swarmjoco", *self.argv])

    @property
    def outputs(self) -> tuple[Path, ...]:
        return ()

    def setting_overrides(self) -> dict:
        """What the job sets over the config file, as evolution.build_settings takes it."""
        return {**dict(self.overrides), **op.task_changes(self.world)}

    def settings(self):
        """The runs' settings (evolution.Settings): the file's, then the overrides; an error
        names the field or the file (EvolutionError)."""
        from swarmjoco import evolution as evo

        config = None if self.config is None else Path(self.config)
        return evo.build_settings(config, self.setting_overrides())

    def run(self, force: bool = False, settings=None, live=None) -> list[str]:
        """Evolve (`force` changes nothing: a run resumes from its checkpoint). `settings`: the
        job's settings when the caller has them already; `live(settings)`: an object whose
        `observe` sees each generation's report and whose `close` ends it (evolve --live)."""
        from swarmjoco import evolution as evo

        settings = self.settings() if settings is None else settings
        folders = evo.prepare(self.out, settings, self.command)  # refuses a bad folder first
        stream = None if live is None else live(settings)
        try:
            with evo.evaluation_map(settings.workers, settings.scheduler) as map_fn:
                if self.progress:
                    from swarmjoco.commands.progress import ProgressMap

                    map_fn = ProgressMap(map_fn)  # each generation's chunks
                results = evo.evolve(
                    self.out,
                    settings,
                    map=map_fn,
                    command=self.command,
                    progress=self.progress,
                    observer=None if stream is None else stream.observe,
                    folders=folders,
                )
        finally:
            if stream is not None:
                stream.close()
        lines = []
        for r in results:
            best = (
                f"best {r.best_fitness:.2f} at generation {r.best_generation}"
                if r.generations
                else "no generation yet"
            )
            why = {
                "generations": "reached --generations",
                "cpu_seconds": "reached --cpu-seconds",
            }.get(r.stopped, r.stopped)
            champ = ""
            if r.champion is not None:
                c = r.champion["success"]
                champ = f"; champion validated L {c['L']:.1%} R {c['R']:.1%}"
            lines.append(f"{r.directory}: {r.generations} generations ({why}), {best}{champ}")
        # champion.json only where a validation made one (none with --validation-interval 0)
        written = [
            f for f in evo.OUR_FILES if any((Path(r.directory) / f).exists() for r in results)
        ]
        lines.append(f"outputs: {', '.join(written)} in each of the folders above")
        if settings.runs > 1:
            lines.append(f"all runs: {Path(self.out) / evo.PLOT}")
        return lines

    def interrupted(self) -> str:
        return (
            "swarmjoco evolve: interrupted; every completed generation is saved. Resume with:\n"
            f"  {self.command}"
        )


Job = Postevaluate | Analyze | Disrupt | Reassign | Film | Evolve

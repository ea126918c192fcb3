"""The jobs of many trials: `postevaluate` (and its --combine) and `analyze disrupt`,
`failures` and `reassign`, each on a TaskConfig (the trials' rules, team, hardware and
controller) and a RunSpec (which trials, on which workers)."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, replace
from pathlib import Path

from swarmjoco import analysis, postevaluation
from swarmjoco.argv import changed_words, controller_words, env_words, world_words
from swarmjoco.controllers import heuristic
from swarmjoco.jobs.common import (
    ReadsGenotype,
    bar_words,
    genes_of,
    interrupted_line,
    parse_levels,
    postevaluation_task,
    run_words,
    seed_words,
    wrote,
)
from swarmjoco.runspec import RunSpec
from swarmjoco.task import POSTEVALUATION, TaskConfig


@dataclass(frozen=True)
class Postevaluate:
    """`swarmjoco postevaluate`: genotype files (one, or several: group n. k is the k-th; none
    with the heuristic controller) on P1..P12 x repeats in both environments (or the run's
    `envs`; paper sec. 8.1) under `task` (postevaluation rules: its cycles, collisions allowed,
    team, hardware and controller), resumable from the chunks kept in `out`
    (postevaluation.PARTIAL_DIR). `label`: a group's name, one per file (None: each file's stem;
    the controller's name for the heuristic)."""

    genotype: str | tuple[str, ...]
    out: str
    label: str | tuple[str, ...] | None
    task: TaskConfig = POSTEVALUATION
    spec: RunSpec = RunSpec()

    def __post_init__(self) -> None:
        for name in ("genotype", "label"):  # one file (one label) as a tuple of one
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, (value,) if isinstance(value, str) else tuple(value))
        postevaluation_task(self.task, "postevaluate")

    @property
    def files(self) -> tuple[str, ...]:
        return self.genotype  # type: ignore[return-value]

    @property
    def labels(self) -> tuple[str, ...] | None:
        return self.label  # type: ignore[return-value]

    @property
    def argv(self) -> list[str]:
        t, r = self.task, self.spec
        controller = [] if t.controller == "ctrnn" else ["--controller", t.controller]
        labels = [w for label in self.labels or () for w in ("--label", label)]
        return [
            "postevaluate", *self.files, *controller, "--out", self.out, *labels,
            "--seed", str(r.seed), *run_words(r, t),
            *changed_words([("collisions_allowed", t.collisions_allowed, 0),
                            ("scheduler", r.scheduler, None)]),
        ]  # fmt: skip

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files it reads: its genotype files."""
        return tuple(Path(f) for f in self.files)

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in postevaluation.OUTPUT_FILES.values())

    def run(self, force: bool = False) -> list[str]:
        """Postevaluate and write the outputs; `force` replaces them and starts afresh."""
        if self.task.controller == "ctrnn":
            labels = None if self.labels is None else list(self.labels)
            genotypes = postevaluation.load_genotypes(list(self.files), labels=labels)
        else:
            label = (self.labels or (self.task.controller,))[0]
            source = f"--controller {self.task.controller}"
            genotypes = [postevaluation.Genotype(heuristic.default_params(), label, source)]
        out = postevaluation.prepare_out_dir(
            self.out, postevaluation.OUTPUT_FILES.values(), force=force
        )
        report, rows = postevaluation.postevaluate(
            genotypes, self.task, self.spec, resume=out, restart=force
        )
        files = postevaluation.write_postevaluation(report, rows, out)
        postevaluation.discard_partial(out)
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
        return [*lines, wrote(files)]

    def interrupted(self, again: str = "the same call continues") -> str:
        return interrupted_line(
            "postevaluate", Path(self.out) / postevaluation.PARTIAL_DIR, "*.npz", again
        )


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
        names = (postevaluation.OUTPUT_FILES["json"], postevaluation.OUTPUT_FILES["trials"])
        return tuple(Path(f) / n for f in self.folders for n in names)

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in postevaluation.OUTPUT_FILES.values())

    def run(self, force: bool = False) -> list[str]:
        report, rows = postevaluation.combine(self.folders, self.label)
        out = postevaluation.prepare_out_dir(
            self.out, postevaluation.OUTPUT_FILES.values(), force=force
        )
        files = postevaluation.write_postevaluation(report, rows, out)
        lines = [
            f"n. {g['index'] + 1} {g['label']}: "
            + ", ".join(
                f"Env. {env} {100 * e['success_rate']:.1f}%" for env, e in g["envs"].items()
            )
            for g in report["genotypes"]
        ]
        return [*lines, wrote(files)]


@dataclass(frozen=True)
class Disrupt(ReadsGenotype):
    """`swarmjoco analyze disrupt`: test A, B (sec. 8.4, Fig. 9) or iid (sec. 8.5, Fig. 10) in
    the run's environments under `task` (postevaluation rules); `levels` as the command takes
    them (None: the test's own)."""

    genotype: str | None  # None with the heuristic controller
    test: str  # "A", "B" or "iid"
    out: str
    task: TaskConfig = POSTEVALUATION
    spec: RunSpec = RunSpec()
    levels: str | None = None

    def __post_init__(self) -> None:
        if self.test not in ("A", "B", "iid"):
            raise ValueError(f"test must be A, B or iid, not {self.test!r}")
        parse_levels(self.levels, self.test)  # a bad level is refused before any work
        postevaluation_task(self.task, "analyze disrupt")

    @property
    def argv(self) -> list[str]:
        t, r = self.task, self.spec
        return [
            "analyze", "disrupt", *controller_words(self.genotype, t), "--test", self.test,
            "--out", self.out, *bar_words(r), "--workers", str(r.workers), "--repeats",
            str(r.repeats), "--cycles", str(t.cycles), *world_words(t),
            *(["--levels", self.levels] if self.levels else []), *env_words(r.envs),
            *seed_words(r),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        return tuple(Path(self.out) / n for n in analysis.disruption_files(self.test).values())

    def run(self, force: bool = False) -> list[str]:
        genes = genes_of(self.genotype, self.task)
        out = postevaluation.prepare_out_dir(
            self.out, analysis.disruption_files(self.test).values(), force=force
        )
        levels = parse_levels(self.levels, self.test)
        report = analysis.disruption_sweep(
            genes, self.test, self.task, self.spec, levels, resume=out, restart=force
        )
        files = analysis.write_disruption(out, report)
        shutil.rmtree(analysis.disruption_partial_dir(out, self.test), ignore_errors=True)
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
        return [*lines, wrote(files)]

    def interrupted(self, again: str = "the same call continues") -> str:
        kept = analysis.disruption_partial_dir(self.out, self.test)
        return interrupted_line("analyze disrupt", kept, "*/*.npz", again)


@dataclass(frozen=True)
class Failures(ReadsGenotype):
    """`swarmjoco analyze failures`: where a group's postevaluation trials (P1..P12 x the run's
    repeats per environment, under `task`) end at a collision, who hit what
    (swarmjoco.analysis.failures; not the paper's: a diagnostic of the search)."""

    genotype: str | None  # None with the heuristic controller
    out: str
    task: TaskConfig = POSTEVALUATION
    spec: RunSpec = RunSpec(repeats=4)

    def __post_init__(self) -> None:
        postevaluation_task(self.task, "analyze failures")

    @property
    def argv(self) -> list[str]:
        t, r = self.task, self.spec
        return [
            "analyze", "failures", *controller_words(self.genotype, t), "--out", self.out,
            *run_words(r, t),
            *seed_words(r),
        ]  # fmt: skip

    @property
    def outputs(self) -> tuple[Path, ...]:
        from swarmjoco.analysis.failures import failure_files

        return tuple(Path(self.out) / n for n in failure_files().values())

    def run(self, force: bool = False) -> list[str]:
        from swarmjoco.analysis.failures import failure_files, failure_map, write_failures

        genes = genes_of(self.genotype, self.task)
        out = postevaluation.prepare_out_dir(self.out, failure_files().values(), force=force)
        report = failure_map(genes, self.task, self.spec)
        files = write_failures(out, report)
        lines = []
        for env, e in report["envs"].items():
            ends = ", ".join(f"{k.replace('_', '-')} {v}" for k, v in e["ends"].items())
            lines.append(f"Env. {env}: {e['trials']} trials: {ends}")
            lines += [f"  {n} x {place}" for place, n in e["collisions_by_place"].items()]
        return [*lines, wrote(files)]


@dataclass(frozen=True)
class Reassign(ReadsGenotype):
    """`swarmjoco analyze reassign`: the role change of sec. 9, from cycle `at` the robots have
    the types `to` (None: the first R_IR and the first R_AL swap), success with and without it
    in the run's environments under `task` (postevaluation rules)."""

    genotype: str | None  # None with the heuristic controller
    out: str
    at: int
    to: str | None = None
    task: TaskConfig = POSTEVALUATION
    spec: RunSpec = RunSpec()

    def __post_init__(self) -> None:
        postevaluation_task(self.task, "analyze reassign")
        self.after()  # a bad `to` is refused before any work

    def after(self) -> tuple[str, ...] | None:
        """The types from cycle `at`, checked (None: the default swap)."""
        if self.to is None:
            return None
        try:
            return replace(self.task, reassign_team=self.to, reassign_cycle=self.at).reassign_team
        except ValueError as exc:
            raise ValueError(f"to: {exc}") from None

    @property
    def argv(self) -> list[str]:
        t, r = self.task, self.spec
        return [
            "analyze", "reassign", *controller_words(self.genotype, t), "--out", self.out,
            "--at", str(self.at), *(["--to", self.to] if self.to else []), *run_words(r, t),
            *seed_words(r),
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

        genes = genes_of(self.genotype, self.task)
        out = postevaluation.prepare_out_dir(self.out, reassignment_files().values(), force=force)
        report = reassignment_test(genes, self.after(), self.at, self.task, self.spec)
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
        return [*lines, wrote(files)]

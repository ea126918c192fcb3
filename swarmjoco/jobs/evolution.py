"""The jobs of evolution: `evolve` (run or resume the evolutions of a config file and flags)
and `compare` (runs' learning curves and champions)."""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path

from swarmjoco.argv import flag_name, flag_text
from swarmjoco.task import TaskConfig, task_fields

# swarmjoco.evolution (DEAP, pycma, pyribs) is imported by the jobs when they run: the command
# line imports this package at every start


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
        """The files it reads: each run's log (its folder's, or its run-XX folders'), as kept
        (evolution.jsonl or, a finished run's, evolution.jsonl.gz)."""
        from swarmjoco.evolution.compare import LOG, run_folders
        from swarmjoco.evolution.run import log_file

        return tuple(log_file(d) or d / LOG for d in run_folders(list(self.runs)))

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
class Evolve:
    """`swarmjoco evolve --out OUT [--config CONFIG] [flags]`: run or resume the evolutions a
    config file describes (swarmjoco.evolution.evolve), with `overrides` (settings keys and
    values, as evolution.build_settings takes them, in the order of their flags) and `task`
    (TaskConfig fields of the team and hardware and their values, over the file's [task]
    table); `progress`: the bars on stderr."""

    out: str
    config: str | None = None
    overrides: tuple[tuple[str, object], ...] = ()
    task: tuple[tuple[str, object], ...] = ()
    progress: bool = False

    def __post_init__(self) -> None:
        flags = {f.name: f.metadata["flag"] for f in task_fields("world")}
        for name, value in self.task:
            if flags.get(name) is None:
                raise ValueError(f"task: evolve has no flag for {name}; set it in the config")
            TaskConfig(**{name: value})  # a bad value is refused before any work

    @property
    def argv(self) -> list[str]:
        config = [] if self.config is None else ["--config", self.config]
        flags = [w for k, v in self.overrides for w in (flag_name(k), str(v))]
        by_name = {f.name: f.metadata["flag"] for f in task_fields("world")}
        world = [w for k, v in self.task for w in (by_name[k], flag_text(v))]
        return ["evolve", "--out", self.out, *config, *flags, *world]

    @property
    def command(self) -> str:
        """The command line recorded in best.json (as `swarmjoco evolve` records its own)."""
        return shlex.join(["swarmjoco", *self.argv])

    @property
    def outputs(self) -> tuple[Path, ...]:
        return ()

    def setting_overrides(self) -> dict:
        """What the job sets over the config file, as evolution.build_settings takes it."""
        return {**dict(self.overrides), **dict(self.task)}

    def settings(self):
        """The runs' settings (evolution.Settings): the file's, then the overrides; an error
        names the field or the file (EvolutionError)."""
        from swarmjoco import evolution

        config = None if self.config is None else Path(self.config)
        return evolution.build_settings(config, self.setting_overrides())

    def run(self, force: bool = False, settings=None, live=None) -> list[str]:
        """Evolve (`force` changes nothing: a run resumes from its checkpoint). `settings`: the
        job's settings when the caller has them already; `live(settings)`: an object whose
        `observe` sees each generation's report and whose `close` ends it (evolve --live)."""
        from swarmjoco import evolution

        settings = self.settings() if settings is None else settings
        folders = evolution.prepare(self.out, settings, self.command)  # refuses a bad folder first
        stream = None if live is None else live(settings)
        try:
            with evolution.evaluation_map(settings.workers, settings.scheduler) as map_fn:
                if self.progress:
                    from swarmjoco.progress import ProgressMap

                    map_fn = ProgressMap(map_fn)  # each generation's chunks
                results = evolution.evolve(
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
            f for f in evolution.OUR_FILES if any((Path(r.directory) / f).exists() for r in results)
        ]
        lines.append(f"outputs: {', '.join(written)} in each of the folders above")
        if settings.runs > 1:
            lines.append(f"all runs: {Path(self.out) / evolution.PLOT}")
        return lines

    def interrupted(self) -> str:
        return (
            "swarmjoco evolve: interrupted; every completed generation is saved. Resume with:\n"
            f"  {self.command}"
        )

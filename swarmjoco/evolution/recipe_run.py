"""A recipe run: one search from one seed, stage by stage, to the goal or its budget.

`RecipeRun(out, recipe, seed).run()` (`swarmjoco evolve --recipe goal --seed S`) works through a
recipe's stages (swarmjoco.evolution.recipe) in one folder:

    OUT/recipe.toml            the recipe, as it was read (a resume refuses another)
    OUT/recipe.jsonl           one line per event: the run, each stage's start and end (the rule
                               that ended it, its metrics and costs), each held-apart
                               postevaluation, the end; every line carries the recipe's digest
    OUT/stages/aNN-K-NAME/     stage K of attempt NN: an `evolve` output folder (run-00/ with its
                               log, champion and checkpoint; start.json, the genotype it started
                               from; postevaluation/gen-GGGGG/, its champions' selection
                               postevaluations, which also rank them: validation.champion_bar)
    OUT/held-apart/NAME/       the held-apart postevaluations (the recipe's held_apart_seed),
                               read by nothing that selects or stops
    OUT/champion.json          the group the run reports (its genes and figures)
    OUT/report.json, report.md each stage's costs and end, the CPU-h to a validated 50/80/90%,
                               the selection and held-apart postevaluations, the release
    OUT/lineage.png            validated success against the run's CPU-h, a colour per stage

Every decision follows from the files (the stage's checkpoint and log, its postevaluations),
and costs are nominal (NOMINAL_TRIAL_CYCLE_SECONDS per simulated trial-cycle), so a run killed
at any instant and resumed with the same command ends with the same bytes as an uninterrupted
one, whatever the worker count, apart from the measured times (the log's TIMING_KEYS and the
events' `measured`).

The end. When a rule says `goal`, the stage's champion is the run's group; it gets the
held-apart postevaluation, then the recipe's [release] stage (if any) searches from it on its
own budget (outside `cpu_hours`), and the release's champion, if one was postevaluated, gets the
held-apart postevaluation too; the run reports the better of the two there (worse environment).
When `cpu_hours` is spent first, the best group of the whole run (by its selection
postevaluation, then its validation) gets the held-apart postevaluation and is reported.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarmjoco import postevaluation, seeds
from swarmjoco.controllers import ctrnn
from swarmjoco.evolution.checkpoint import read_meta
from swarmjoco.evolution.params import EvolutionError, build_settings
from swarmjoco.evolution.recipe import PREVIOUS, Recipe, RecipeError, Stage
from swarmjoco.evolution.recipe_metrics import (
    best_group,
    nominal_hours,
    selection_success,
    stage_measured,
    stage_metrics,
)
from swarmjoco.evolution.recipe_report import (
    LINEAGE,
    REPORT,
    REPORT_MD,
    percent,
    write_report,
)
from swarmjoco.evolution.run import (
    CHECKPOINT,
    LOG,
    POSTEVALUATIONS,
    RunFolder,
    evolve,
    json_line,
    prepare,
    read_log,
    run_directory,
)
from swarmjoco.evolution.validation import read_postevaluated, report_success
from swarmjoco.io import atomic_write_bytes, atomic_write_text
from swarmjoco.parallel import evaluation_map
from swarmjoco.runspec import RunSpec
from swarmjoco.task import postevaluation_config

EVENTS = "recipe.jsonl"
RECIPE_COPY = "recipe.toml"
STAGES = "stages"
HELD_APART = "held-apart"
START = "start.json"
KEPT = "genotype.json"  # a postevaluated champion's genotype, beside its postevaluation
CHAMPION = "champion.json"
NO_LIMIT = 10**9  # generations: a stage ends by the recipe's rules, never by a count
MEASURED = "measured"  # the events' key of measured (machine-dependent) times


@dataclass
class Place:
    """A stage of an attempt: where it runs and how it starts."""

    attempt: int
    index: int  # the stage's index in the recipe; len(recipe.stages) for the release
    stage: Stage
    seed: int
    folder: Path
    cpu_before: float  # the run's nominal CPU-h before this stage (the release's: its own 0)
    start_from: dict | None = None  # {"folder", "generation"}: the previous stage's champion
    sigma: float | None = None  # the previous stage's last CMA-ES step (cmaes_sigma previous)

    @property
    def label(self) -> str:
        return self.folder.name


@dataclass
class RunState:
    """What the events say so far."""

    events: list[dict] = field(default_factory=list)
    place: Place | None = None  # the stage that is running (started, not ended)
    ended: list[dict] = field(default_factory=list)  # "end" events
    held_apart: dict[str, dict] = field(default_factory=dict)  # group label -> its event
    done: dict | None = None


class RecipeRun:
    """One run's folder and its progression."""

    def __init__(
        self,
        out: str | Path,
        recipe: Recipe,
        seed: int,
        cpu_hours: float | None = None,
        workers: int = 1,
        progress: bool = False,
        echo=print,
    ):
        self.out = Path(out)
        self.recipe = recipe
        self.seed = int(seed)
        self.cpu_hours = float(recipe.cpu_hours if cpu_hours is None else cpu_hours)
        if not math.isfinite(self.cpu_hours) or self.cpu_hours <= 0:
            raise RecipeError(f"cpu_hours must be > 0, not {cpu_hours!r}")
        self.workers = int(workers)
        self.progress = progress
        self.echo = echo
        self.state = RunState()
        self._bar = None

    # -- the folder ----------------------------------------------------------------------------
    def check(self) -> None:
        """Refuse, before any work, a folder that is not this run's (reads only)."""
        out = self.out
        if out.exists() and not out.is_dir():
            raise RecipeError(f"{out} exists and is not a folder")
        events = out / EVENTS
        if not events.exists():
            if out.exists() and any(out.iterdir()):
                raise RecipeError(
                    f"{out} holds files but no {EVENTS}: it is not a recipe run; choose another "
                    "--out"
                )
            return
        self.state = self._replay(_read_events(events))
        first = self.state.events[0]
        if first.get("digest") != self.recipe.digest:
            raise RecipeError(
                f"{out} was made by another recipe ({first.get('recipe')!r}, digest "
                f"{str(first.get('digest'))[:12]}; this one {self.recipe.digest[:12]}): a "
                "changed recipe is a new recipe; choose another --out"
            )
        if first.get("seed") != self.seed:
            raise RecipeError(f"{out} is the run of seed {first.get('seed')}, not {self.seed}")
        place = self.state.place
        if place is not None and (place.start_from is None or (place.folder / START).exists()):
            prepare(place.folder, self._settings(place))  # its run folder: this stage's

    def _replay(self, events: list[dict]) -> RunState:
        st = RunState(events=events)
        if not events or events[0].get("event") != "run":
            raise RecipeError(f"{self.out / EVENTS}: not a recipe run's events")
        for e in events[1:]:
            kind = e.get("event")
            if kind == "stage":
                st.place = self._place_of(e)
            elif kind == "end":
                st.ended.append(e)
                st.place = None
            elif kind == "held_apart":
                st.held_apart[e["group"]] = e
            elif kind == "done":
                st.done = e
        return st

    def _place_of(self, e: dict) -> Place:
        index = int(e["stage"])
        stages = self.recipe.stages
        stage = stages[index] if index < len(stages) else self.recipe.release
        if stage is None or stage.name != e["name"]:
            raise RecipeError(f"{self.out / EVENTS}: stage {e['name']!r} is not this recipe's")
        return Place(
            attempt=int(e["attempt"]),
            index=index,
            stage=stage,
            seed=int(e["seed"]),
            folder=self.out / e["folder"],
            cpu_before=float(e["cpu_before"]),
            start_from=e.get("start_from"),
            sigma=e.get("cmaes_sigma"),
        )

    def _event(self, event: dict) -> dict:
        """Append an event (fsync); returns it as the file has it (a resume reads that)."""
        event = {**event, "recipe_digest": self.recipe.digest}
        with open(self.out / EVENTS, "ab") as fh:
            fh.write(json_line(event))
            fh.flush()
            os.fsync(fh.fileno())
        self.state.events.append(event)
        return event

    # -- settings ------------------------------------------------------------------------------
    def _settings(self, place: Place):
        evolve_table = dict(place.stage.evolve)
        task = dict(evolve_table.pop("task", {}))
        if evolve_table.get("cmaes_sigma") == PREVIOUS:
            evolve_table["cmaes_sigma"] = place.sigma
        overrides = {
            **evolve_table,
            **task,
            "seed": place.seed,
            "runs": 1,
            "generations": NO_LIMIT,
            "validation_interval": self.recipe.validation_interval,
            "validation_repeats": self.recipe.validation_repeats,
            "validation_cycles": self.recipe.validation_cycles,
            "workers": self.workers,
        }
        if place.stage.start == "previous" and place.start_from is not None:
            overrides["initial_genotype"] = str(place.folder / START)
        try:
            return build_settings(None, overrides)
        except EvolutionError as exc:
            raise RecipeError(f"stage {place.stage.name!r}: {exc}") from None

    # -- the run -------------------------------------------------------------------------------
    def run(self) -> list[str]:
        """Run or resume to the end; returns the lines to print."""
        self.check()
        if self.state.done is not None:
            return [f"{self.out}: already complete ({self.state.done['why']}); nothing to do"]
        self.out.mkdir(parents=True, exist_ok=True)
        if not self.state.events:
            atomic_write_text(self.out / RECIPE_COPY, self.recipe.text)
            self._event(
                {
                    "event": "run",
                    "recipe": self.recipe.name,
                    "digest": self.recipe.digest,
                    "seed": self.seed,
                }
            )
        self._open_bar()
        try:
            why = self._search()
            return self._finish(why)
        finally:
            if self._bar is not None:
                self._bar.close()

    def _open_bar(self) -> None:
        if not self.progress:
            return
        from tqdm import tqdm

        self._bar = tqdm(
            total=round(self.cpu_hours, 2), unit="CPU-h", file=sys.stderr, dynamic_ncols=True,
            bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} CPU-h {postfix}",
        )  # fmt: skip

    def _say(self, line: str) -> None:
        if self._bar is not None:
            self._bar.write(line, file=sys.stderr)
        else:
            self.echo(line)

    def _search(self) -> str:
        """Stages until the goal ("goal") or the run's budget ("budget")."""
        while True:
            st = self.state
            if st.place is None:
                if st.ended and st.ended[-1]["then"] in ("goal", "budget"):
                    return st.ended[-1]["then"]
                st.place = self._next_place()
                self._begin(st.place)
            end = self._event(self._run_stage(st.place))
            st.ended.append(end)
            st.place = None
            self._say(
                f"{end['folder']}: {end['why']} after {end['hours']:.2f} CPU-h "
                f"(run {end['cpu_after']:.2f}); champion {_rates(end['champion'])}"
            )

    def _next_place(self) -> Place:
        st = self.state
        if not st.ended:
            return self._new_place(0, 0, None)
        last = st.ended[-1]
        attempt, index = int(last["attempt"]), int(last["stage"])
        if last["then"] == "next" and last["champion"] is not None:
            return self._new_place(attempt, index + 1, last)
        # restart (also a "next" without a champion to start from): a new attempt
        return self._new_place(attempt + 1, 0, None)

    def _new_place(self, attempt: int, index: int, previous: dict | None) -> Place:
        stages = self.recipe.stages
        stage = stages[index] if index < len(stages) else self.recipe.release
        release = index >= len(stages)
        cpu_before = 0.0 if release else self._cpu_after()
        folder = self.out / STAGES / f"a{attempt:02d}-{index + 1}-{stage.name}"
        start_from = sigma = None
        if stage.start == "previous" and previous is not None:
            start_from = {
                "folder": previous["folder"],
                "generation": previous["champion"]["generation"],
            }
            if stage.sigma_from_previous:
                sigma = previous["last_sigma"]
        return Place(
            attempt, index, stage, seeds.recipe_stage_seed(self.seed, attempt, index), folder,
            cpu_before, start_from, sigma,
        )  # fmt: skip

    def _cpu_after(self) -> float:
        """The run's nominal CPU-h so far (the release apart)."""
        search = [e for e in self.state.ended if int(e["stage"]) < len(self.recipe.stages)]
        return float(search[-1]["cpu_after"]) if search else 0.0

    def _begin(self, place: Place) -> None:
        event = {
            "event": "stage",
            "attempt": place.attempt,
            "stage": place.index,
            "name": place.stage.name,
            "folder": str(place.folder.relative_to(self.out)),
            "seed": place.seed,
            "cpu_before": place.cpu_before,
            "start_from": place.start_from,
            "cmaes_sigma": place.sigma,
        }
        self._event(event)
        self._say(
            f"{event['folder']}: stage {place.stage.name!r} of attempt {place.attempt} (seed "
            f"{place.seed}) from "
            + (
                "a random start"
                if place.start_from is None
                else f"{place.start_from['folder']} generation {place.start_from['generation']}"
            )
            + (f", step {place.sigma:.4g}" if place.sigma is not None else "")
        )

    def _write_start(self, place: Place) -> None:
        """The stage's start genotype: the previous stage's group (stage_group)."""
        path = place.folder / START
        if place.start_from is None or path.exists():
            return
        source = self.out / place.start_from["folder"]
        genes, validation = group_genes(source, int(place.start_from["generation"]))
        place.folder.mkdir(parents=True, exist_ok=True)
        ctrnn.save_genotype(
            path,
            genes,
            source=str(place.start_from["folder"]),
            generation=place.start_from["generation"],
            validation=validation,
        )

    def _run_stage(self, place: Place) -> dict:
        self._write_start(place)
        settings = self._settings(place)
        decision: dict = {}

        def until(folder: RunFolder) -> str | None:
            self._postevaluate_due(place, folder)
            metrics = stage_metrics(folder, place.folder)
            decision.clear()
            decision.update(metrics=metrics)
            run_hours = place.cpu_before + metrics["spent"]
            self._progress(place, folder, metrics, run_hours)
            release = place.index >= len(self.recipe.stages)
            if not release and run_hours >= self.cpu_hours:
                decision.update(why="the run's budget", then="budget")
                return "budget"
            for rule in place.stage.rules:
                if rule.holds(metrics):
                    decision.update(why=rule.text, then=rule.then)
                    return rule.text
            if metrics["spent"] >= place.stage.cpu_hours:
                decision.update(why="the stage's budget", then=place.stage.on_budget)
                return "budget"
            return None

        folders = prepare(place.folder, settings)
        with evaluation_map(settings.workers, settings.scheduler) as map_fn:
            evolve(place.folder, settings, map=map_fn, progress=False, folders=folders,
                   until=until)  # fmt: skip
        folder = folders[0]
        metrics = decision["metrics"]
        champion = stage_group(folder, place.folder)
        log = read_log(folder.dir / LOG)[: folder.state.generation]
        last_sigma = log[-1].get("sigma") if log else None
        return {
            "event": "end",
            "attempt": place.attempt,
            "stage": place.index,
            "name": place.stage.name,
            "folder": str(place.folder.relative_to(self.out)),
            "why": decision["why"],
            "then": decision["then"],
            "metrics": metrics,
            "generations": folder.state.generation,
            "hours": metrics["spent"],
            "cpu_after": place.cpu_before + metrics["spent"],
            "last_sigma": last_sigma,
            "champion": champion,
            MEASURED: stage_measured(folder, place.folder),
        }

    def _progress(self, place: Place, folder: RunFolder, metrics: dict, run_hours: float):
        if self._bar is None:
            return
        self._bar.n = (
            round(min(run_hours, self.cpu_hours), 2)
            if place.index < len(self.recipe.stages)
            else self._bar.n
        )
        self._bar.set_description_str(f"{place.label} gen {folder.state.generation}")
        self._bar.set_postfix_str(
            f"validated {100 * metrics['validated']:.0f}% postevaluated "
            f"{100 * metrics['postevaluated']:.0f}% stalled {metrics['stalled']:.2f} h"
        )

    # -- postevaluations -----------------------------------------------------------------------
    def _postevaluate_due(self, place: Place, folder: RunFolder) -> None:
        """The selection postevaluation of the stage's champion, once it has validated at
        postevaluate_at in both environments (resumed from its kept chunks after a stop)."""
        champion = folder.state.champion
        if champion is None:
            return
        if min(champion["validation"]["success"].values()) < self.recipe.postevaluate_at:
            return
        out = place.folder / POSTEVALUATIONS / f"gen-{int(champion['generation']):05d}"
        if (out / postevaluation.OUTPUT_FILES["json"]).exists():
            return
        kept = out / KEPT
        if not kept.exists():
            out.mkdir(parents=True, exist_ok=True)
            ctrnn.save_genotype(
                kept, np.array(champion["genes"], dtype=float),
                generation=champion["generation"], validation=champion["validation"],
                stage=place.label,
            )  # fmt: skip
        self._say(
            f"{place.label}: postevaluating the champion of generation "
            f"{champion['generation']} (selection seed {self.recipe.selection_seed})"
        )
        rates = self._postevaluate(
            kept, out, f"{place.label} gen {champion['generation']}",
            self.recipe.selection_seed, folder.params.task,
        )  # fmt: skip
        self._say(f"{place.label}: generation {champion['generation']} postevaluated at "
                  f"{percent(rates)}")  # fmt: skip

    def _postevaluate(self, genotype: Path, out: Path, label: str, seed: int, task) -> dict:
        """A full postevaluation into `out` (resumable); its success per environment."""
        genes, _ = ctrnn.load_genotype(genotype)
        source = str(genotype.relative_to(self.out))  # the same whatever the folder is called
        genotypes = [postevaluation.Genotype(genes, label, source)]
        config = postevaluation_config(self.recipe.postevaluation_cycles, **task.group("world"))
        spec = RunSpec(repeats=self.recipe.postevaluation_repeats, seed=seed, workers=self.workers)
        report, rows = postevaluation.postevaluate(genotypes, config, spec, resume=out)
        postevaluation.write_postevaluation(report, rows, out)
        postevaluation.discard_partial(out)
        return report_success(out / postevaluation.OUTPUT_FILES["json"])

    # -- the end -------------------------------------------------------------------------------
    def _finish(self, why: str) -> list[str]:
        st = self.state
        search = [e for e in st.ended if int(e["stage"]) < len(self.recipe.stages)]
        group = search[-1] if why == "goal" else best_group(search)
        lines = []
        if group is None or group["champion"] is None:
            self._done(why, None)
            return [f"{self.out}: no champion to report ({why})"]
        candidates = [self._held_apart(group)]
        if why == "goal" and self.recipe.release is not None:
            release = next((e for e in st.ended if int(e["stage"]) >= len(self.recipe.stages)),
                           None)  # fmt: skip
            if release is None:
                place = self._new_place(group["attempt"], len(self.recipe.stages), group)
                self._begin(place)
                release = self._event(self._run_stage(place))
                st.ended.append(release)
            if release["champion"] is not None and release["champion"]["postevaluated"]:
                candidates.append(self._held_apart(release))
        reported = max(candidates, key=lambda e: min(e["success"].values()))
        self._report(why, reported, candidates)
        self._done(why, reported)
        for c in candidates:
            lines.append(f"{c['group']}: held-apart postevaluation {percent(c['success'])}")
        lines.append(
            f"{self.out}: {why}; reported group {reported['group']} "
            f"({percent(reported['success'])} on seed {self.recipe.held_apart_seed}); wrote "
            f"{CHAMPION}, {REPORT}, {REPORT_MD}, {LINEAGE}"
        )
        return lines

    def _held_apart(self, end: dict) -> dict:
        """The held-apart postevaluation of a stage's champion (once; kept in held-apart/)."""
        label = f"{end['folder'].split('/')[-1]}-gen-{int(end['champion']['generation']):05d}"
        if label in self.state.held_apart:
            return self.state.held_apart[label]
        stage_dir = self.out / end["folder"]
        generation = int(end["champion"]["generation"])
        genes_file = stage_dir / POSTEVALUATIONS / f"gen-{generation:05d}" / KEPT
        out = self.out / HELD_APART / label
        out.mkdir(parents=True, exist_ok=True)
        if not genes_file.exists():  # a champion below postevaluate_at: its genes from the run
            genes_file = out / KEPT
            if not genes_file.exists():
                genes, validation = group_genes(stage_dir, generation)
                ctrnn.save_genotype(genes_file, genes, generation=generation, validation=validation)
        self._say(f"{label}: held-apart postevaluation (seed {self.recipe.held_apart_seed})")
        rates = self._postevaluate(
            genes_file, out, label, self.recipe.held_apart_seed, self._stage_task(end)
        )
        report = json.loads((out / postevaluation.OUTPUT_FILES["json"]).read_text())
        event = {
            "event": "held_apart",
            "group": label,
            "folder": str(out.relative_to(self.out)),
            "genotype": str(genes_file.relative_to(self.out)),
            "stage": end["folder"],
            "generation": end["champion"]["generation"],
            "success": rates,
            "hours": nominal_hours(report["trial_cycles"]),
            MEASURED: {"postevaluation_wall_seconds": report["elapsed_s"]},
        }
        event = self._event(event)
        self.state.held_apart[label] = event
        return event

    def _stage_task(self, end: dict):
        """The task (TaskConfig) a stage evolved in: its team and hardware are the
        postevaluation's."""
        index = int(end["stage"])
        stages = self.recipe.stages
        stage = stages[index] if index < len(stages) else self.recipe.release
        task = stage.evolve.get("task", {})
        return build_settings(None, {**task, "generations": 1}).params.task

    def _report(self, why: str, reported: dict, candidates: list[dict]) -> None:
        genes, _ = ctrnn.load_genotype(self.out / reported["genotype"])
        ctrnn.save_genotype(
            self.out / CHAMPION, genes,
            recipe=self.recipe.name, recipe_digest=self.recipe.digest, seed=self.seed,
            stage=reported["stage"], generation=reported["generation"],
            held_apart={"seed": self.recipe.held_apart_seed, "success": reported["success"]},
        )  # fmt: skip
        write_report(self.out, self.recipe, self.seed, self.state, why, reported, candidates)

    def _done(self, why: str, reported: dict | None) -> None:
        self._event(
            {
                "event": "done",
                "why": why,
                "reported": None if reported is None else reported["group"],
                "cpu_hours": self._cpu_after(),
            }
        )


def stage_group(folder: RunFolder, stage_dir: Path) -> dict | None:
    """A stage's group, the one the next stage starts from and the run may report: of its
    champions with a selection postevaluation, the best there (worse environment; the earlier
    of equals), else its champion; None before any validation."""
    post = read_postevaluated(stage_dir / POSTEVALUATIONS)
    champion = folder.state.champion
    if post:
        generation = max(post, key=lambda g: (post[g], -g))
        _genes, validation = group_genes(stage_dir, generation)
        return {
            "generation": generation,
            "validated": validation["success"],
            "postevaluated": selection_success(stage_dir, generation),
        }
    if champion is None:
        return None
    return {
        "generation": champion["generation"],
        "validated": champion["validation"]["success"],
        "postevaluated": None,
    }


def group_genes(stage_dir: Path, generation: int) -> tuple[np.ndarray, dict]:
    """(genes, validation) of a stage's champion of `generation`: the copy kept beside its
    postevaluation, else the run's champion (its checkpoint's)."""
    kept = stage_dir / POSTEVALUATIONS / f"gen-{generation:05d}" / KEPT
    if kept.exists():
        genes, meta = ctrnn.load_genotype(kept)
        return genes, meta["validation"]
    champion = read_meta(run_directory(stage_dir, 0) / CHECKPOINT)["champion"]
    if champion is None or champion["generation"] != generation:
        raise RecipeError(f"{stage_dir}: no champion of generation {generation} kept")
    return np.array(champion["genes"], dtype=float), champion["validation"]


def _read_events(path: Path) -> list[dict]:
    data = path.read_bytes()
    lines = data.split(b"\n")
    events = []
    for line in lines[:-1]:  # a torn last line (a kill while writing) is not an event
        try:
            events.append(json.loads(line))
        except ValueError:
            raise RecipeError(f"{path}: a damaged line; restore it or start afresh") from None
    if lines[-1]:
        atomic_write_bytes(path, b"".join(line + b"\n" for line in lines[:-1]))
    return events


def _rates(champion: dict | None) -> str:
    if champion is None:
        return "none"
    text = f"gen {champion['generation']} validated {percent(champion['validated'])}"
    if champion.get("postevaluated"):
        text += f", postevaluated {percent(champion['postevaluated'])}"
    return text

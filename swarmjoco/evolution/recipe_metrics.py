"""A recipe stage's metrics and costs, read from its files (swarmjoco.evolution.recipe_run).

The metrics are the ones a recipe's rules read (swarmjoco.evolution.recipe, METRICS); the
costs are nominal (simulated trial-cycles at NOMINAL_TRIAL_CYCLE_SECONDS each: the same on any
machine) or measured (this machine's CPU and wall time, reported beside them).
"""

from __future__ import annotations

import json
from pathlib import Path

from swarmjoco.evolution.params import NOMINAL_TRIAL_CYCLE_SECONDS
from swarmjoco.evolution.run import POSTEVALUATIONS, RunFolder
from swarmjoco.evolution.validation import generation_files, read_postevaluated, report_success
from swarmjoco.postevaluation import OUTPUT_FILES


def nominal_hours(trial_cycles: float) -> float:
    """CPU-hours of `trial_cycles` simulated trial-cycles at the nominal cost per cycle."""
    return float(trial_cycles) * NOMINAL_TRIAL_CYCLE_SECONDS / 3600.0


def postevaluated_cycles(stage_dir: Path) -> int:
    """Trial-cycles of the stage's finished selection postevaluations."""
    total = 0
    for _g, path in generation_files(stage_dir / POSTEVALUATIONS, OUTPUT_FILES["json"]):
        total += int(json.loads(path.read_text()).get("trial_cycles", 0))
    return total


def stage_metrics(folder: RunFolder, stage_dir: Path) -> dict[str, float]:
    """The recipe's metrics of a stage (swarmjoco.evolution.recipe, METRICS)."""
    st = folder.state
    champion = st.champion
    validated = min(champion["validation"]["success"].values()) if champion else 0.0
    postevaluated = read_postevaluated(stage_dir / POSTEVALUATIONS)
    best, since = -1.0, 0
    for point in folder.points:
        w = min(point["champion"]["success"].values())
        if w > best:
            best, since = w, int(point["trial_cycles"])
    spent = st.trial_cycles + st.validation_trial_cycles + postevaluated_cycles(stage_dir)
    return {
        "validated": float(validated),
        "postevaluated": float(max(postevaluated.values(), default=0.0)),
        "stalled": nominal_hours(st.trial_cycles - since),
        "spent": nominal_hours(spent),
    }


def stage_measured(folder: RunFolder, stage_dir: Path) -> dict[str, float]:
    """A stage's measured costs: evaluation and validation CPU-seconds (thread time, as a
    run's log), and its postevaluations' wall seconds (CPU with one worker)."""
    wall = 0.0
    for _g, path in generation_files(stage_dir / POSTEVALUATIONS, OUTPUT_FILES["json"]):
        wall += float(json.loads(path.read_text()).get("elapsed_s", 0.0))
    st = folder.state
    return {
        "evaluation_cpu_seconds": st.cpu,
        "validation_cpu_seconds": st.validation_cpu,
        "postevaluation_wall_seconds": wall,
    }


def selection_success(stage_dir: Path, generation: int) -> dict[str, float]:
    report = stage_dir / POSTEVALUATIONS / f"gen-{generation:05d}" / OUTPUT_FILES["json"]
    return report_success(report)


def best_group(ended: list[dict]) -> dict | None:
    """The best stage champion of the run: by its selection postevaluation (worse
    environment), then its validation; the earlier of equals."""
    best, key = None, None
    for e in ended:
        c = e["champion"]
        if c is None:
            continue
        k = (
            min(c["postevaluated"].values()) if c["postevaluated"] else -1.0,
            min(c["validated"].values()),
        )
        if key is None or k > key:
            best, key = e, k
    return best

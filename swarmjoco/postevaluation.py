"""Postevaluation (paper sec. 8.1; docs/model.md, Postevaluation): success rates, Table 1, Fig. 6.

Every genotype meets, in each environment, the twelve starts P1..P12 `repeats` times under the
strict rule (the first collision ends a trial as a failure; `collisions_allowed` relaxes it). A
trial's seed is derived from the run seed, the genotype's index, the environment, the start and
the repetition, so results never depend on chunking, worker count or evaluation order.

Trials go through `swarmjoco.parallel.run_trial_jobs`: in this process, over a local process
pool or over a Dask cluster; a resumable postevaluation keeps its finished chunks in its output
folder (`swarmjoco.partial_run.PartialRun`, in PARTIAL_DIR). Seeds come from
`swarmjoco.seeds.postevaluation_seed` (re-exported here as `trial_seed`). The outputs
(`write_postevaluation`: postevaluation.json, table1.md, success.png, trials.csv) are read back
and combined here too; Table 1 and Fig. 6 are drawn in `swarmjoco.postevaluation_figures`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarmjoco.controllers.ctrnn import load_genotype
from swarmjoco.errors import Param, ParameterError
from swarmjoco.io import (
    atomic_write_bytes,
    atomic_write_text,
    check_output_folder,
    open_stored_text,
    write_json,
)
from swarmjoco.parallel import TrialJob, progress_bar, run_trial_jobs
from swarmjoco.partial_run import PartialRun
from swarmjoco.postevaluation_figures import success_figure, table1_markdown
from swarmjoco.runspec import RunSpec
from swarmjoco.scene import ENVS
from swarmjoco.seeds import postevaluation_seed as trial_seed
from swarmjoco.task import END_NAMES, N_POSTEVALUATION_STARTS, POSTEVALUATION, TaskConfig, outcomes
from swarmjoco.trials import Results, Trial

CONFIDENCE = 0.95
OUTPUT_FILES = {
    "json": "postevaluation.json",
    "table": "table1.md",
    "figure": "success.png",
    "trials": "trials.csv",
}
REPORT_KIND = "swarmjoco postevaluation"
TRIAL_COLUMNS = (
    "genotype", "label", "env", "start", "repeat", "seed", "end", "cycles", "collisions",
    "final_distance",
)  # fmt: skip
# An unfinished postevaluation's finished chunks, in its output folder (postevaluate(resume=...))
PARTIAL_DIR = ".postevaluation-partial"


# ----------------------------------------------------------------------------------------------
# Trials
@dataclass(frozen=True)
class TrialKey:
    """Where a postevaluation trial sits: genotype index, env, start index (0..11), repetition."""

    genotype: int
    env: str
    start: int
    repeat: int


def postevaluation_trials(
    n_genotypes: int,
    envs: Sequence[str],
    repeats: int,
    seed: int,
    n_starts: int = N_POSTEVALUATION_STARTS,
) -> tuple[list[Trial], list[TrialKey]]:
    """All trials of a postevaluation, ordered genotype, env, repetition, start (P1..P12; for
    a team of N robots P1..P{4N}, `n_starts`)."""
    check_envs(envs)
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, not {repeats}")
    trials, keys = [], []
    for gi in range(n_genotypes):
        for env in envs:
            for rep in range(repeats):
                for start in range(n_starts):
                    s = trial_seed(seed, gi, env, start, rep)
                    trials.append(Trial(genotype=gi, env=env, seed=s, start=start))
                    keys.append(TrialKey(gi, env, start, rep))
    return trials, keys


def check_envs(envs: Sequence[str]) -> None:
    if not envs or any(e not in ENVS for e in envs) or len(set(envs)) != len(envs):
        raise ValueError(f"environments must be a non-empty selection of 'L', 'R', not {envs!r}")


def check_rules(config: TaskConfig) -> None:
    """The postevaluation's trials, and the analyses' (they are the same trials), run under the
    postevaluation's rules (sec. 8.1): a `config` of mode "postevaluation"."""
    if not isinstance(config, TaskConfig):
        raise ParameterError(
            Param("config"), " must be a task.TaskConfig (task.postevaluation_config(...)), not "
            f"{type(config).__name__}",
        )  # fmt: skip
    if config.mode != "postevaluation":
        raise ParameterError(
            Param("config"), f" has mode {config.mode!r}: these trials run under the "
            "postevaluation's rules (mode 'postevaluation': task.postevaluation_config(...))",
        )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Statistics
def clopper_pearson(successes: int, trials: int, confidence: float = CONFIDENCE) -> list[float]:
    """The exact (Clopper-Pearson) binomial interval [low, high] of a success rate."""
    if trials < 1:
        raise ValueError("a confidence interval needs at least one trial")
    from scipy.stats import binomtest  # here: scipy.stats takes a second to import

    ci = binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=confidence, method="exact"
    )
    return [float(ci.low), float(ci.high)]


def _std(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.size > 1 else 0.0


def outcome_summary(results: Results, index: np.ndarray | None = None) -> dict:
    """Counts, rates, interval, failure causes and final distance of a set of trials (the
    counts: task.outcomes)."""
    idx = np.arange(len(results.end)) if index is None else np.asarray(index)
    counts = outcomes(results.end[idx], results.collisions[idx])
    n, k, failures = counts["trials"], counts["successes"], counts["failures"]
    dist = results.final_distance[idx]
    fail_dist = dist[~results.success[idx]]
    collided = failures["robot_robot"] + failures["robot_wall"]
    return {
        "trials": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "ci95": clopper_pearson(k, n) if n else None,
        "failures": failures,
        "failure_pct": {c: 100.0 * v / n for c, v in failures.items()} if n else None,
        "collision_failure_pct": 100.0 * collided / n if n else None,
        "collision_share_of_failures": collided / (n - k) if n > k else None,
        "final_distance": {"mean": float(dist.mean()), "std": _std(dist)} if n else None,
        "final_distance_failures": (
            {"mean": float(fail_dist.mean()), "std": _std(fail_dist)} if fail_dist.size else None
        ),
        "mean_cycles": float(results.cycles[idx].mean()) if n else None,
    }


def failure_summary(results: Results) -> dict:
    """Failure percentages by cause (Fig. 9-10): timeout, robot-robot, robot-wall, total."""
    out = outcomes(results.end, results.collisions)
    pct = {c: 100.0 * v / out["trials"] for c, v in out["failures"].items()}
    pct["total"] = sum(pct.values())
    return {**out, "failure_pct": pct}


# ----------------------------------------------------------------------------------------------
# The postevaluation
@dataclass(frozen=True)
class Genotype:
    """A genotype to postevaluate and the label it is reported under."""

    genes: np.ndarray
    label: str
    source: str = ""


def labels_for(paths: Sequence[str | os.PathLike]) -> list[str]:
    """File stems, made unique (stem, stem-2, ...) when two files share one."""
    out, seen = [], {}
    for p in paths:
        stem = Path(p).stem
        seen[stem] = seen.get(stem, 0) + 1
        out.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return out


def check_labels(labels: Sequence[str], n: int, things: str, thing: str) -> None:
    """One label, not empty, for each of `n` things (ParameterError naming `labels`)."""
    if len(labels) != n:
        raise ParameterError(
            Param("labels"), f" given {len(labels)} times for {n} {things}: give one label per "
            f"{thing}, in order",
        )  # fmt: skip
    if any(not str(lab).strip() for lab in labels):
        raise ParameterError(Param("labels"), " must not be empty")


def load_genotypes(
    paths: Sequence[str | os.PathLike], labels: Sequence[str] | None = None
) -> list[Genotype]:
    """Read genotype files (controllers.ctrnn.load_genotype); GenotypeError names the bad one.

    Args:
      paths: the files.
      labels: one name per file (default: the files' stems, made unique).
    """
    if not paths:
        raise ValueError("give at least one genotype file")
    if labels is None:
        labels = labels_for(paths)
    else:
        check_labels(labels, len(paths), "genotype files", "file")
    return [
        Genotype(load_genotype(p)[0], lab, str(p)) for p, lab in zip(paths, labels, strict=True)
    ]


def postevaluate(
    genotypes: Sequence[Genotype],
    config: TaskConfig = POSTEVALUATION,
    spec: RunSpec = RunSpec(),
    resume: str | os.PathLike | None = None,
    restart: bool = False,
    chunk_size: int | None = None,
) -> tuple[dict, list[dict]]:
    """Postevaluate genotypes; returns the report (postevaluation.json) and per-trial rows.

    `config`: the trials' rules (mode "postevaluation": its cycles, collisions allowed and
    noise), team, hardware and controller; for another team the starts are its P1..P{4N}
    (docs/model.md, Starts). `spec`: which trials (repeats, envs, seed) and where (workers,
    scheduler), and whether a progress bar is drawn.

    `resume`: a folder (the command's output folder) in which every finished chunk of trials is
    kept as it finishes (PARTIAL_DIR), so that an interrupted postevaluation loses at most the
    chunks that were running, and the same call again runs only the trials not yet done. A
    trial's result does not depend on its chunk, so the report is the one an uninterrupted run
    gives. Chunks kept from other genotypes or settings are refused unless `restart` (which
    discards them). The caller removes them once the outputs are written (`discard_partial`).
    `chunk_size`: trials per chunk (default: spread over the workers, at most
    parallel.MAX_CHUNK).
    """
    check_rules(config)
    envs = spec.envs
    n_starts = config.layout.n_starts
    genes = np.stack([g.genes for g in genotypes])
    trials, keys = postevaluation_trials(len(genotypes), envs, spec.repeats, spec.seed, n_starts)
    t0 = time.perf_counter()
    kept = None
    if resume is not None:
        kept = PartialRun(
            resume, genes, trials, config, restart, name=PARTIAL_DIR, what="postevaluation"
        )
    with progress_bar(len(trials), "postevaluation", spec.progress) as bar:
        if kept is None:
            (res,) = run_trial_jobs(
                genes, [TrialJob(tuple(trials))], config, spec.workers, spec.scheduler,
                chunk_size, progress=bar.update,
            )  # fmt: skip
        else:
            res = kept.run(spec.workers, spec.scheduler, bar, chunk_size)
    elapsed = time.perf_counter() - t0 + (0.0 if kept is None else kept.elapsed_before)

    gi = np.array([k.genotype for k in keys])
    env = np.array([k.env for k in keys])
    start = np.array([k.start for k in keys])
    report_genotypes = []
    for i, g in enumerate(genotypes):
        per_env = {}
        for e in envs:
            sel = np.flatnonzero((gi == i) & (env == e))
            entry = outcome_summary(res, sel)
            entry["per_start"] = {
                f"P{s + 1}": outcome_summary(res, sel[start[sel] == s]) for s in range(n_starts)
            }
            per_env[e] = entry
        report_genotypes.append({"index": i, "label": g.label, "source": g.source, "envs": per_env})
    report = {
        "kind": REPORT_KIND,
        "settings": {
            "envs": list(envs),
            "repeats": spec.repeats,
            "starts": n_starts,
            "cycles": config.cycles,
            "collisions_allowed": config.collisions_allowed,
            "seed": spec.seed,
            "noise": config.noise,
            "success_rule": "centroid < 0.10 m from the light with C <= collisions_allowed",
            "confidence": CONFIDENCE,
            "interval": "Clopper-Pearson (exact), scipy.stats.binomtest",
            "std": "sample (ddof=1), m",
            "config": config.to_dict(),
        },
        "elapsed_s": elapsed,
        "trial_cycles": int(res.cycles.sum()),
        "genotypes": report_genotypes,
    }
    rows = [
        {
            "genotype": k.genotype,
            "label": genotypes[k.genotype].label,
            "env": k.env,
            "start": f"P{k.start + 1}",
            "repeat": k.repeat,
            "seed": t.seed,
            "end": END_NAMES[int(res.end[i])],
            "cycles": int(res.cycles[i]),
            "collisions": int(res.collisions[i]),
            "final_distance": float(res.final_distance[i]),
        }
        for i, (k, t) in enumerate(zip(keys, trials, strict=True))
    ]
    return report, rows


def discard_partial(folder: str | os.PathLike) -> None:
    """Remove the finished chunks kept in `folder` (once its outputs are written)."""
    shutil.rmtree(Path(folder) / PARTIAL_DIR, ignore_errors=True)


# ----------------------------------------------------------------------------------------------
# Outputs
def _png_bytes(fig) -> bytes:
    from swarmjoco.figures import png_bytes

    return png_bytes(fig)


def trials_csv(rows: Sequence[dict]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def write_postevaluation(
    report: dict, rows: Sequence[dict], out: str | os.PathLike
) -> dict[str, str]:
    """Write postevaluation.json, table1.md, success.png and trials.csv atomically into `out`."""
    out = Path(out)
    files = {k: out / name for k, name in OUTPUT_FILES.items()}
    fig_bytes = _png_bytes(success_figure(report))  # render before writing anything
    table = table1_markdown(report)
    write_json(files["json"], report)
    atomic_write_text(files["table"], table)
    atomic_write_bytes(files["figure"], fig_bytes)
    atomic_write_text(files["trials"], trials_csv(rows))
    return {k: str(v) for k, v in files.items()}


# ----------------------------------------------------------------------------------------------
# Combining postevaluations


def read_postevaluation(folder: str | os.PathLike) -> tuple[dict, list[dict]]:
    """A postevaluation's report and trial rows from its folder (postevaluation.json and
    trials.csv, read as data). Raises ParameterError (one line) naming what is wrong."""
    folder = Path(folder)
    path = folder / OUTPUT_FILES["json"]
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{folder}: no postevaluation there (no {path.name})") from None
    except (OSError, ValueError) as exc:
        raise ParameterError(f"{path}: not readable as JSON ({exc})") from None
    ok = (
        isinstance(report, dict)
        and report.get("kind") == REPORT_KIND
        and isinstance(report.get("settings"), dict)
        and isinstance(report.get("genotypes"), list)
        and report["genotypes"]
    )
    if not ok:
        raise ParameterError(f"{path}: not a postevaluation report")
    trials = folder / OUTPUT_FILES["trials"]
    try:
        with open_stored_text(trials) as f:  # or trials.csv.gz (docs/repository.md)
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != TRIAL_COLUMNS:
                raise ParameterError(f"{trials}: not a postevaluation's trials (its columns)")
            rows = list(reader)
    except FileNotFoundError:
        raise ParameterError(f"{folder}: no {trials.name} beside {path.name}") from None
    return report, rows


def combine(folders: Sequence[str | os.PathLike], labels: Sequence[str] | None = None):
    """One postevaluation of the groups of several (Fig. 6 and Table 1 of them all, as the
    paper's of its 10 groups): their reports and trials in the order given, group n. k the
    k-th, each with the trials (and seeds) it was postevaluated with. Runs no trial. The
    postevaluations must share their settings (trials, cycles, rule, seed, task), since one
    table compares them; `labels` renames the groups, one per group. Returns (report, rows)
    as `postevaluate` does; ParameterError (one line) for a folder that cannot be combined."""
    if not folders:
        raise ParameterError("give at least one postevaluation folder to combine")
    reports = [(Path(f), *read_postevaluation(f)) for f in folders]
    first, settings = reports[0][0], reports[0][1]["settings"]
    for folder, report, _ in reports[1:]:
        keys = sorted(set(settings) | set(report["settings"]))
        differ = [k for k in keys if settings.get(k) != report["settings"].get(k)]
        if differ:
            k = differ[0]
            raise ParameterError(
                f"{folder} was postevaluated with {k} = {report['settings'].get(k)!r}, {first} "
                f"with {settings.get(k)!r}: only postevaluations of the same settings combine"
            )
    groups, rows = [], []
    for folder, report, trials in reports:
        shift = len(groups)
        for g in report["genotypes"]:
            groups.append({**g, "index": len(groups), "source": g.get("source") or str(folder)})
        for row in trials:
            rows.append({**row, "genotype": int(row["genotype"]) + shift})
    if labels is not None:
        check_labels(labels, len(groups), "groups", "group")
        names = {i: str(lab) for i, lab in enumerate(labels)}
        groups = [{**g, "label": names[g["index"]]} for g in groups]
        rows = [{**r, "label": names[r["genotype"]]} for r in rows]
    report = {
        "kind": REPORT_KIND,
        "settings": settings,
        "combined_from": [str(f) for f, _, _ in reports],
        "elapsed_s": sum(float(r.get("elapsed_s", 0.0)) for _, r, _ in reports),
        "trial_cycles": sum(int(r.get("trial_cycles", 0)) for _, r, _ in reports),
        "genotypes": groups,
    }
    return report, rows


def prepare_out_dir(out: str | os.PathLike, names: Sequence[str] = (), force: bool = False) -> Path:
    """Check (before any long run) that `out` is, or can be made, a writable folder in which
    none of `names` exists yet (unless `force`). Creates nothing: the writers make the folder
    once there is something to put in it.
    """
    return check_output_folder(out, list(names), force=force)

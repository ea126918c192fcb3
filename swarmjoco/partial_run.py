"""Resumable runs of trials: each finished chunk of a long run kept on disk (`PartialRun`).

A postevaluation (sec. 8.1) or a disruption test's condition (sec. 8.4-8.5) runs thousands of
trials in chunks (`swarmjoco.parallel.run_trial_jobs`); a `PartialRun` keeps every chunk as it
finishes, so that an interrupted run loses at most the chunks that were running and the same
call again runs only the trials not yet done. A trial's result does not depend on its chunk
(its seed is its own), so the results are those of an uninterrupted run.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import shutil
import time
from pathlib import Path

import numpy as np

from swarmjoco.errors import Param, ParameterError
from swarmjoco.io import atomic_write_bytes, write_json
from swarmjoco.parallel import TrialJob, default_chunk_size, evaluation_map, run_trial_jobs
from swarmjoco.task import TaskConfig
from swarmjoco.trials import Results


class _KeepingMap:
    """An evaluation map that hands every finished chunk to `keep(index, results)` as well."""

    def __init__(self, inner, keep):
        self.inner, self.keep = inner, keep
        self.parallelism = inner.parallelism

    def __call__(self, fn, *iterables, on_result=None):
        def done(i, res):
            self.keep(i, res)
            if on_result is not None:
                on_result(i, res)

        return self.inner(fn, *iterables, on_result=done)


class PartialRun:
    """The finished chunks of one run of trials (a postevaluation, a disruption test's
    condition) in `folder`/`name`: an `identity.json` (what the trials are: genes, task rules,
    every trial's seed, the perturbation) and one `A-B.npz` of `trials.Results` arrays per
    finished chunk of trials A..B-1 (numbers only: loaded without pickle). `perturbation`: the
    engine perturbation every trial runs under (None: undisturbed); its repr, that of a frozen
    dataclass of numbers, is part of the identity. `name`: the folder of the chunks in
    `folder`; `what`: the run, as the refusal of another run's chunks names it."""

    def __init__(
        self,
        folder,
        genes,
        trials,
        config: TaskConfig,
        restart: bool = False,
        perturbation=None,
        *,
        name: str,
        what: str,
    ):
        self.dir = Path(folder) / name
        self.trials = trials
        self.perturbation = perturbation
        self.what = what
        ident = {
            "genes": np.asarray(genes, dtype=float).tolist(),
            "config": config.to_dict(),
            "trials": [[t.genotype, t.env, int(t.seed), t.start] for t in trials],
        }
        if perturbation is not None:  # a postevaluation's identity stays what it always was
            ident["perturbation"] = repr(perturbation)
        text = json.dumps(ident, sort_keys=True)
        self.digest = hashlib.sha256(text.encode()).hexdigest()
        self.config = config
        self.genes = np.asarray(genes, dtype=float)
        self.done: dict[int, Results] = {}  # first trial index -> its chunk's results
        self.elapsed_before = 0.0
        here = self.dir / "identity.json"
        if here.exists():
            try:
                old = json.loads(here.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("digest") != self.digest:
                if not restart:
                    raise ParameterError(
                        f"{self.dir.parent} holds an unfinished {what} of other "
                        "genotypes or settings: rerun that command to finish it, or pass ",
                        Param("restart", True), " to discard it",
                    )  # fmt: skip
                shutil.rmtree(self.dir)
            else:
                self.elapsed_before = float(old.get("elapsed_s", 0.0))
                self._load()

    def _load(self) -> None:
        names = tuple(Results.__dataclass_fields__)
        for f in sorted(self.dir.glob("*.npz")):
            try:
                a, b = (int(x) for x in f.stem.split("-"))
                with np.load(f, allow_pickle=False) as z:
                    res = Results(**{k: z[k] for k in names})
            except (OSError, ValueError, KeyError):
                continue  # a damaged chunk is simply run again
            if len(res.end) == b - a and 0 <= a < b <= len(self.trials):
                self.done[a] = res

    def _save(self, a: int, res: Results, elapsed: float) -> None:
        buf = io.BytesIO()
        np.savez(buf, **{k: getattr(res, k) for k in Results.__dataclass_fields__})
        atomic_write_bytes(self.dir / f"{a}-{a + len(res.end)}.npz", buf.getvalue())
        self._identity(elapsed)

    def _identity(self, elapsed: float) -> None:
        write_json(self.dir / "identity.json", {"digest": self.digest, "elapsed_s": elapsed})

    def missing(self) -> list[tuple[int, int]]:
        """(first, stop) trial ranges not done yet."""
        covered = np.zeros(len(self.trials), dtype=bool)
        for a, res in self.done.items():
            covered[a : a + len(res.end)] = True
        out, a = [], None
        for i, c in enumerate([*covered, True]):
            if not c and a is None:
                a = i
            elif c and a is not None:
                out.append((a, i))
                a = None
        return out

    def run(
        self, workers: int, scheduler: str | None, bar, chunk_size: int | None = None, pmap=None
    ) -> Results:
        """Run the missing trials in chunks, keeping each as it finishes; all results in order.
        `pmap`: an evaluation map already open (parallel.evaluation_map) to run them on, so that
        several runs share one pool (default: one opened for these trials)."""
        bar.update(sum(len(r.end) for r in self.done.values()))
        gaps = self.missing()
        n = sum(b - a for a, b in gaps)
        if n:
            t0 = time.perf_counter()
            size = chunk_size or default_chunk_size(n, workers)
            spans = [(c, min(c + size, b)) for a, b in gaps for c in range(a, b, size)]
            jobs = [TrialJob(tuple(self.trials[a:b]), self.perturbation) for a, b in spans]

            def keep(i: int, out) -> None:  # out: the worker task's parallel.ChunkResult
                a = spans[i][0]
                self.done[a] = out.results
                self._save(a, out.results, self.elapsed_before + time.perf_counter() - t0)

            own = 1 if len(jobs) == 1 and not scheduler else workers
            opened = (
                contextlib.nullcontext(pmap) if pmap is not None else evaluation_map(own, scheduler)
            )
            with opened as m:
                run_trial_jobs(self.genes, jobs, self.config, chunk_size=size,
                               progress=bar.update, pmap=_KeepingMap(m, keep))  # fmt: skip
        parts = [self.done[a] for a in sorted(self.done)]
        if sum(len(r.end) for r in parts) != len(self.trials):
            raise RuntimeError(f"{self.what}: chunks do not tile the trials")  # a bug, not input
        return Results.concatenate(parts)

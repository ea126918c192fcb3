"""Where trials are evaluated: in this process, in local worker processes, or on a Dask cluster.

Every map here is called as `pmap(fn, *iterables, on_result=None)` and returns the results in
order; `on_result(index, result)` is called as each task finishes (for progress bars). Only
module-level functions go to workers (no lambdas or closures). A trial's result never depends on
the chunk it runs in (swarmjoco.engine), so the backend and the number of workers never change a
result.

`run_jobs` is the one path by which trials run: lists of engine trials (`TrialJob`, each under
one perturbation) cut into chunks, each chunk run by the worker task `run_chunk` on one of these
maps; out come every trial's `trials.Results`, job by job, and the CPU and wall seconds they
took. Evolution's evaluation and validation, the postevaluation, the analyses and
`swarmjoco.api.Evaluator` all go through it (`run_trial_jobs`: the same, opening the map).
"""

from __future__ import annotations

import ast
import inspect
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from swarmjoco import stopping

if TYPE_CHECKING:  # the engine (MuJoCo) is imported only where trials run
    from swarmjoco.task import TaskConfig
    from swarmjoco.trials import Perturbation, Results, Trial

OnResult = Callable[[int, Any], None] | None


class WorkerError(ValueError):
    """Evaluation could not go on (a worker died, the scheduler is unreachable)."""


def default_workers() -> int:
    """All cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


class SerialMap:
    """Evaluation in this process."""

    parallelism = 1

    def __call__(self, fn, *iterables, on_result: OnResult = None):
        out = []
        for i, args in enumerate(zip(*iterables, strict=True)):
            out.append(fn(*args))
            if on_result is not None:
                on_result(i, out[-1])
        return out


def _die_with_parent(parent: int) -> None:
    """Pool worker initializer: exit when the main process dies (even by SIGKILL)."""
    try:  # Linux: the kernel sends SIGKILL when the parent goes
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0:  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # died before prctl took effect
                os._exit(1)
            return
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


GUARD_ERROR = (
    "{where}: local worker processes are spawned and re-run the main script as they start: "
    'put the code that evaluates under `if __name__ == "__main__":` (docs/api.md)'
)


def _guarded_lines(source: str) -> list[tuple[int, int]]:
    """(first, last) lines of every top-level `if __name__ == "__main__":` block of a script."""
    out = []
    for node in ast.parse(source).body:
        test = node.test if isinstance(node, ast.If) else None
        if (
            isinstance(test, ast.Compare)
            and isinstance(test.left, ast.Name)
            and test.left.id == "__name__"
            and len(test.ops) == 1
            and isinstance(test.ops[0], ast.Eq)
            and len(test.comparators) == 1
            and isinstance(test.comparators[0], ast.Constant)
            and test.comparators[0].value == "__main__"
        ):
            out.append((node.lineno, node.end_lineno or node.lineno))
    return out


def check_main_guard() -> None:
    """Refuse to start spawned workers from an unguarded main script, with one line that says
    what to do.

    A spawned worker imports the main script again (as `__mp_main__`) before it takes any
    task; if the script starts the pool at its top level, outside an `if __name__ ==
    "__main__":` block, every worker tries to start one in turn while bootstrapping and dies,
    and the pool breaks with a long traceback. This looks at the main script's frame on the
    call stack: a line at its top level, outside such a block, is refused.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not path:
        return  # an interactive session or `python -c`: spawn re-runs nothing
    name = getattr(getattr(main, "__spec__", None), "name", None) or ""
    if name == "__main__" or name.endswith(".__main__"):
        return  # `python -m package`: spawn does not re-run a package's __main__
    here = inspect.currentframe()
    frame = None if here is None else here.f_back
    while frame is not None:
        if frame.f_globals is main.__dict__ and frame.f_code.co_name == "<module>":
            break
        frame = frame.f_back
    if frame is None:
        return  # not under the main script's top level (a test runner, a thread): nothing re-runs
    try:
        with open(path, encoding="utf-8") as fh:
            blocks = _guarded_lines(fh.read())
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return  # cannot tell: let the pool start
    line = frame.f_lineno
    if not any(a <= line <= b for a, b in blocks):
        raise WorkerError(GUARD_ERROR.format(where=f"{path}, line {line}"))


class ProcessMap:
    """Evaluation in a local pool of worker processes.

    Spawned, not forked: a forked child would inherit MuJoCo's state and the parent's threads.
    Workers exit when the main process dies, so a killed run leaves no orphans. A main script
    that would start the pool again in every worker is refused first (`check_main_guard`).
    """

    def __init__(self, workers: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        check_main_guard()
        self.parallelism = int(workers)
        # the pool's worker processes: the children of this process that appear while tasks
        # are submitted (the executor starts its workers in submit)
        self._workers: set[multiprocessing.process.BaseProcess] = set()
        self.executor = ProcessPoolExecutor(
            max_workers=self.parallelism,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_die_with_parent,
            initargs=(os.getpid(),),
        )

    def __call__(self, fn, *iterables, on_result: OnResult = None):
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        try:
            futures = self._submit(fn, *iterables)
            index = {f: i for i, f in enumerate(futures)}
            out: list[Any] = [None] * len(futures)
            for fut in as_completed(futures):
                i = index[fut]
                out[i] = fut.result()
                if on_result is not None:
                    on_result(i, out[i])
            return out
        except BrokenProcessPool:
            raise WorkerError(
                "a local worker process died; what was saved survives: rerun to resume"
            ) from None
        except KeyboardInterrupt:
            self.abort()  # stop now: the running tasks' results would be thrown away anyway
            raise

    def _submit(self, fn, *iterables) -> list:
        import multiprocessing

        before = set(multiprocessing.active_children())
        try:
            return [self.executor.submit(fn, *args) for args in zip(*iterables, strict=True)]
        finally:
            self._workers |= set(multiprocessing.active_children()) - before

    def abort(self) -> None:
        """Stop the workers at once (Ctrl-C): running tasks are lost, queued ones cancelled."""
        self._aborted = True
        for process in self._workers:  # process objects, never a bare id another program may hold
            if process.is_alive():
                process.terminate()
        self.executor.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self.executor.shutdown(wait=not getattr(self, "_aborted", False), cancel_futures=True)


class DaskMap:
    """Evaluation on a Dask distributed cluster: client.map, results as they complete.

    A task whose worker dies is rerun on another worker by the scheduler (up to Dask's
    `distributed.scheduler.allowed-failures` times), so a lost worker costs time, not results.
    """

    def __init__(self, client):
        self.client = client

    @property
    def parallelism(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def __call__(self, fn, *iterables, on_result: OnResult = None):
        from distributed import as_completed

        futures = self.client.map(fn, *iterables, pure=False)
        try:
            index = {f.key: i for i, f in enumerate(futures)}
            out: list[Any] = [None] * len(futures)
            for fut, res in as_completed(futures, with_results=True):
                i = index[fut.key]
                out[i] = res
                if on_result is not None:
                    on_result(i, res)
            return out
        finally:
            self.client.cancel(futures)


@contextmanager
def evaluation_map(workers: int | None = None, scheduler: str | None = None) -> Iterator[Callable]:
    """The map evaluation uses: serial (1 worker), local processes, or a Dask cluster.

    Args:
      workers: local processes (default: all cores); with scheduler "local", the LocalCluster's
        worker processes.
      scheduler: None; "local" for a LocalCluster on this machine; or a scheduler address
        ("tcp://host:8786"). Dask workers should run one thread each: each worker process
        caches one engine, and the engine swaps MuJoCo's global sensor callback while it steps.
    """
    n = int(workers) if workers else default_workers()
    if n < 1:
        raise WorkerError(f"workers must be at least 1, not {workers}")
    if scheduler is None:
        if n == 1:
            yield SerialMap()
            return
        pm = ProcessMap(n)
        try:
            yield pm
        finally:
            pm.close()
        return
    from distributed import Client, LocalCluster

    # distributed logs at INFO; through the root handler that absl installs they would flood
    # the progress bar
    dlog = logging.getLogger("distributed")
    level = dlog.level
    dlog.setLevel(logging.WARNING)
    cluster = None
    try:
        if scheduler.strip().lower() == "local":
            check_main_guard()  # a LocalCluster's workers are spawned too
            # worker processes read this when they import distributed (set before they start)
            os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
            cluster = _local_cluster(n, LocalCluster)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise WorkerError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
    try:
        client.wait_for_workers(1, timeout=120)
        yield DaskMap(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        dlog.setLevel(level)


# Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which makes glibc hand memory
# back to the system after almost every free; the engine allocates many small numpy temporaries
# per cycle, and with that setting the same evaluation took 15% more CPU in a Dask worker than in
# a pool process (measured here). A LocalCluster's workers get a 128 MiB threshold instead (glibc
# trims only when that much lies free at the top of the heap); start a remote cluster's workers
# with the same environment.
WORKER_ENVIRON = {
    "MALLOC_TRIM_THRESHOLD_": str(128 * 1024 * 1024),
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}


def _local_cluster(n: int, cluster_class):
    import dask

    with dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRON}):
        return cluster_class(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,  # no dashboard server
            silence_logs=logging.ERROR,
        )


# ----------------------------------------------------------------------------------------------
# Trial jobs: lists of engine trials, each under one perturbation, run in chunks on any map
MAX_CHUNK = 200  # trials per engine batch: big enough to amortise Python per cycle, small in memory


@dataclass(frozen=True)
class TrialJob:
    """A list of trials run under one perturbation (trials.Perturbation; None: undisturbed)."""

    trials: tuple[Trial, ...]
    perturbation: Perturbation | None = None


@dataclass
class ChunkResult:
    """What the worker task returns: a chunk's results and what it cost."""

    results: Results
    cpu: float  # CPU seconds of the thread that ran it
    wall: float  # seconds


def run_chunk(genotypes, trials, config: TaskConfig, perturbation=None) -> ChunkResult:
    """The worker task of every trial job: `trials` on this process's engine
    (engine.run_trials), with the thread's CPU seconds and the wall seconds they took."""
    from swarmjoco import engine

    cpu0, wall0 = time.thread_time(), time.perf_counter()
    res = engine.run_trials(genotypes, trials, config, perturbation)
    return ChunkResult(res, time.thread_time() - cpu0, time.perf_counter() - wall0)


@dataclass
class JobResults:
    """The outcome of `run_jobs`: one `trials.Results` per job, in its trials' order, and the
    cost: CPU seconds summed over the chunks, wall seconds of the map call and of each chunk."""

    results: list[Results]
    cpu: float
    wall: float
    task_wall: list[float]

    @property
    def trial_cycles(self) -> int:
        """Cycles simulated, over every trial of every job."""
        return int(sum(int(r.cycles.sum()) for r in self.results))


def _chunks(jobs: Sequence[TrialJob], chunk_size: int) -> list[tuple[int, int, int]]:
    """(job index, first, stop) slices of at most chunk_size trials."""
    out = []
    for j, job in enumerate(jobs):
        for a in range(0, len(job.trials), chunk_size):
            out.append((j, a, min(a + chunk_size, len(job.trials))))
    return out


def default_chunk_size(n_trials: int, workers: int) -> int:
    """Trials per engine batch: the trials spread over the workers, at most MAX_CHUNK."""
    return max(1, min(MAX_CHUNK, math.ceil(n_trials / max(1, workers))))


def _chunk_genotypes(genotypes, trials: Sequence[Trial]):
    """The genotypes a chunk's trials name, and the trials renumbered into them: a worker gets
    only the rows it runs (a trial's result depends on its genes, not on their index)."""
    import numpy as np

    used = sorted({t.genotype for t in trials})
    if len(used) == len(genotypes):
        return genotypes, list(trials)
    row = {g: i for i, g in enumerate(used)}
    renumbered = [replace(t, genotype=row[t.genotype]) for t in trials]
    return genotypes[np.array(used, dtype=int)], renumbered


def run_jobs(
    genotypes,
    jobs: Sequence[TrialJob],
    config: TaskConfig,
    pmap: Callable,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    task: Callable[..., ChunkResult] = run_chunk,
) -> JobResults:
    """Run every job's trials on the map `pmap` (from `evaluation_map`): the one path for trials.

    Args:
      genotypes: (G, P) the controller's parameters (84 genes for the CTRNN) the trials index.
      jobs: the trial lists, each with its perturbation.
      config: task rules shared by all jobs.
      pmap: the map the chunks go to (`pmap.parallelism` spreads them by default).
      chunk_size: trials per engine batch (default: up to MAX_CHUNK, spread over the map).
      progress: called with the number of trials just finished.
      task: the worker task: `run_chunk`, or a module-level function that returns what it
        returns (evolution's are named for its progress bar).
    """
    import numpy as np

    from swarmjoco.trials import Results

    genotypes = np.atleast_2d(np.asarray(genotypes, dtype=float))
    n = sum(len(j.trials) for j in jobs)
    size = chunk_size or default_chunk_size(n, getattr(pmap, "parallelism", 1))
    chunks = _chunks(jobs, size)
    columns: list[list] = [[], [], [], []]
    for j, a, b in chunks:
        genes, trials = _chunk_genotypes(genotypes, jobs[j].trials[a:b])
        for col, value in zip(columns, (genes, trials, config, jobs[j].perturbation), strict=True):
            col.append(value)

    def done(c: int, out: ChunkResult) -> None:
        if progress is not None:
            progress(len(out.results.end))
        stopping.check()  # a Ctrl-C a finalizer swallowed stops the trials here (kept chunks stay)

    t0 = time.perf_counter()
    if _takes_on_result(pmap):
        parts = list(pmap(task, *columns, on_result=done))
    else:  # a plain map(func, *iterables), e.g. Python's: results in order, all at once
        parts = list(pmap(task, *columns))
        for c, out in enumerate(parts):
            done(c, out)
    wall = time.perf_counter() - t0
    results = []
    for j in range(len(jobs)):
        mine = [parts[c].results for c in range(len(chunks)) if chunks[c][0] == j]
        results.append(
            Results.concatenate(mine) if mine else Results.empty(config.layout.n)
        )
    return JobResults(
        results,
        float(sum(parts[c].cpu for c in range(len(chunks)))),
        wall,
        [parts[c].wall for c in range(len(chunks))],
    )


def _takes_on_result(pmap: Callable) -> bool:
    """Whether a map takes `on_result` (this module's maps and their wrappers do)."""
    import inspect

    try:
        params = inspect.signature(pmap).parameters.values()
    except (TypeError, ValueError):  # a builtin such as map
        return False
    return any(p.name == "on_result" or p.kind is p.VAR_KEYWORD for p in params)


def run_trial_jobs(
    genotypes,
    jobs: Sequence[TrialJob],
    config: TaskConfig,
    workers: int = 1,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    pmap: Callable | None = None,
) -> list[Results]:
    """`run_jobs` on a map it opens (or on `pmap`); one `trials.Results` per job.

    Args:
      genotypes: (G, 84) genes the trials index.
      jobs: the trial lists, each with its perturbation.
      config: task rules shared by all jobs.
      workers: local processes (1: this process, no pool). Ignored with `scheduler` or `pmap`.
      scheduler: a Dask scheduler address ("tcp://host:8786") or "local"; chunks go to its
        workers.
      chunk_size: trials per engine batch (default: up to MAX_CHUNK, spread over the workers).
      progress: called with the number of trials just finished.
      pmap: a map already open (from `evaluation_map`) to use instead of opening one.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, not {workers}")
    if pmap is not None:
        return run_jobs(genotypes, jobs, config, pmap, chunk_size, progress).results
    n = sum(len(j.trials) for j in jobs)
    size = chunk_size or default_chunk_size(n, workers)
    own = 1 if len(_chunks(jobs, size)) == 1 and not scheduler else workers
    with evaluation_map(own, scheduler) as opened:
        return run_jobs(genotypes, jobs, config, opened, size, progress).results


def progress_bar(total: int, desc: str, enabled: bool = True):
    """A tqdm bar of trials on stderr (or a no-op); use as a context manager, call `.update(n)`."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="trial", disable=not enabled, smoothing=0.05)

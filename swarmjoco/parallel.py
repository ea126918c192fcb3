"""Where trials are evaluated: in this process, in local worker processes, or on a Dask cluster.

Every map here is called as `pmap(fn, *iterables, on_result=None)` and returns the results in
order; `on_result(index, result)` is called as each task finishes (for progress bars). Only
module-level functions go to workers (no lambdas or closures). A trial's result never depends on
the chunk it runs in (swarmjoco.engine), so the backend and the number of workers never change a
result.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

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


class ProcessMap:
    """Evaluation in a local pool of worker processes.

    Spawned, not forked: a forked child would inherit MuJoCo's state and the parent's threads.
    Workers exit when the main process dies, so a killed run leaves no orphans.
    """

    def __init__(self, workers: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.parallelism = int(workers)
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
            futures = [self.executor.submit(fn, *args) for args in zip(*iterables, strict=True)]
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

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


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

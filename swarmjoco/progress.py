"""Progress on the terminal for the long commands: bars that keep their clock moving.

A tqdm bar redraws only when it is updated, so a bar of long tasks (a generation's chunks, a
champion validation, a benchmark leg) would look frozen between two of them; `ticking` redraws
it every second, so its elapsed time moves. `ProgressMap` wraps an evaluation map
(swarmjoco.parallel) and shows, under evolve's bar of generations, a transient bar of the tasks
of each evaluation or validation as they finish.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

TICK_SECONDS = 1.0


@contextmanager
def ticking(bar, seconds: float = TICK_SECONDS) -> Iterator:
    """Redraw `bar` every `seconds` until the block ends (its elapsed time keeps moving)."""
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(seconds):
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    if not bar.disable:
        thread.start()
    try:
        yield bar
    finally:
        stop.set()
        if thread.is_alive():
            thread.join()


# what a map's tasks are, by the function the map runs (swarmjoco.evolution's workers)
TASK_NAMES = {"evaluate_chunk": "evaluating", "validate_chunk": "validating the candidates"}


class ProgressMap:
    """An evaluation map that shows a bar of each call's tasks (chunks) as they finish.

    The results, their order and `on_result` are the wrapped map's: only the display changes.
    """

    def __init__(self, inner, enabled: bool = True):
        self.inner = inner
        self.enabled = enabled
        self.parallelism = getattr(inner, "parallelism", 1)

    def __call__(self, fn, *iterables, on_result=None):
        from tqdm import tqdm

        columns = [list(it) for it in iterables]
        n = len(columns[0]) if columns else 0
        desc = TASK_NAMES.get(getattr(fn, "__name__", ""), "evaluating")
        bar = tqdm(total=n, desc=f"  {desc}", unit="chunk", leave=False, position=1,
                   file=sys.stderr, disable=not self.enabled, dynamic_ncols=True)  # fmt: skip

        def done(i, res) -> None:
            bar.update(1)
            if on_result is not None:
                on_result(i, res)

        try:
            with ticking(bar):
                return self.inner(fn, *columns, on_result=done)
        finally:
            bar.close()

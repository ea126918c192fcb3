"""A Ctrl-C that lands in a finalizer is not lost, nor breaks what must finish (stopping)."""

from __future__ import annotations

import signal
import weakref

import pytest

from swarmjoco import evolution as evo
from swarmjoco import stopping
from swarmjoco.commands.options import stop_on_signals

# the KeyboardInterrupt a weakref callback swallows is reported to sys.unraisablehook, which
# pytest turns into this warning: expected here
pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")

TINY = dict(population=6, cycles=30, generations=5, seed=7, validation_interval=1e9)


class _Figure:  # stands for an object whose weakref callbacks run when it is freed (matplotlib's)
    pass


def _ctrl_c_while_freeing() -> None:
    """Free an object whose weakref callback receives SIGINT: Python runs the handler inside the
    callback, prints "Exception ignored in ..." and goes on without the KeyboardInterrupt."""
    obj = _Figure()
    ref = weakref.ref(obj, lambda _: signal.raise_signal(signal.SIGINT))
    del obj  # the callback runs here, the KeyboardInterrupt it raised is swallowed
    assert ref() is None


def test_a_swallowed_ctrl_c_is_remembered_and_raised_at_check():
    with stop_on_signals():
        assert not stopping.asked()
        _ctrl_c_while_freeing()  # no KeyboardInterrupt reaches this frame
        assert stopping.asked()
        with pytest.raises(KeyboardInterrupt):
            stopping.check()
    # handled within: outside, nothing is asked and check() lets the caller go on
    assert not stopping.asked()
    stopping.check()


def test_an_evolution_stops_after_the_generation_whose_ctrl_c_was_swallowed(tmp_path):
    settings = evo.build_settings(None, TINY)
    seen = []

    def observer(report) -> None:
        seen.append(report.record["generation"])
        if len(seen) == 2:
            _ctrl_c_while_freeing()  # as when a plot's figure is freed during generation 1

    with stop_on_signals(), pytest.raises(KeyboardInterrupt):
        evo.evolve(tmp_path, settings, progress=False, observer=observer)
    # it stopped at the end of generation 1, of 5: generations 0 and 1 are in its checkpoint
    assert seen == [0, 1]
    assert evo.load_checkpoint(tmp_path / "run-00" / evo.CHECKPOINT).generation == 2


def test_a_stop_asked_within_deferred_waits_for_the_block_and_is_raised_as_it_ends():
    finished = []
    with stop_on_signals():
        with pytest.raises(KeyboardInterrupt):
            with stopping.deferred():
                with stopping.deferred():  # nested: only the outermost end raises
                    signal.raise_signal(signal.SIGINT)
                    finished.append("inner")
                finished.append("outer")
        assert finished == ["inner", "outer"]
        # an error of the block's own goes on as it is, not turned into the stop
        with pytest.raises(ZeroDivisionError):
            with stopping.deferred():
                signal.raise_signal(signal.SIGINT)
                raise ZeroDivisionError
        # outside a deferred block the handler raises at once again
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
            finished.append("not reached")
    assert finished == ["inner", "outer"]


def test_a_ctrl_c_during_the_plot_lets_it_finish_then_stops_the_evolution(tmp_path, monkeypatch):
    """A KeyboardInterrupt inside matplotlib's first import broke it (ImportError: initialization
    failed) and crashed the worker as it exited; the plot now finishes and the stop follows."""
    from swarmjoco.evolution import run as run_module

    real = run_module.plot_fitness

    def plot_hit_by_ctrl_c(path, *args, **kwargs):
        signal.raise_signal(signal.SIGINT)  # as if it landed in the import or a finalizer
        real(path, *args, **kwargs)

    monkeypatch.setattr(run_module, "plot_fitness", plot_hit_by_ctrl_c)
    settings = evo.build_settings(None, TINY)
    with stop_on_signals(), pytest.raises(KeyboardInterrupt):
        evo.evolve(tmp_path, settings, progress=False)
    folder = tmp_path / "run-00"
    assert (folder / evo.PLOT).stat().st_size > 0  # the plot of generation 0 was made whole
    assert evo.load_checkpoint(folder / evo.CHECKPOINT).generation == 1  # stopped right after


def test_a_swallowed_ctrl_c_stops_a_run_of_trials_at_the_end_of_its_chunk():
    """Postevaluations, disruption tests and validations run their trials in chunks
    (parallel.run_jobs): a Ctrl-C lost in a finalizer stops them when the chunk ends, after it is
    handed on (a resumable postevaluation keeps it), not after all of them."""
    import numpy as np

    from swarmjoco import parallel as pl
    from swarmjoco import task as tk
    from swarmjoco.trials import Trial

    genes = np.random.default_rng(4).uniform(size=(1, 84))
    trials = tuple(Trial(0, "L", s) for s in range(3))
    ran, handed_on = [], []

    def chunk_with_a_freed_figure(*args):
        ran.append(len(ran))
        if len(ran) == 1:
            _ctrl_c_while_freeing()
        return pl.run_chunk(*args)

    def keeping_map(fn, *iterables, on_result=None):  # as a resumable postevaluation's map
        def keep(i, res):
            handed_on.append(i)
            on_result(i, res)

        return pl.SerialMap()(fn, *iterables, on_result=keep)

    with stop_on_signals(), pytest.raises(KeyboardInterrupt):
        pl.run_jobs(genes, [pl.TrialJob(trials)], tk.TaskConfig(cycles=20), keeping_map,
                    chunk_size=1, task=chunk_with_a_freed_figure)  # fmt: skip
    assert ran == [0] and handed_on == [0]  # 1 of the 3 chunks, and it was handed on

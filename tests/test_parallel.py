"""swarmjoco.parallel: a script that would start spawned workers from its top level is refused
in one line that says what to do; a guarded one, a package's __main__ and `-c` are not."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from swarmjoco import parallel as pl

UNGUARDED = """\
    import numpy as np
    from swarmjoco.api import Evaluator

    genes = np.full((2, 84), 0.5)
    with Evaluator(seed=1, config={"cycles": 5}, workers=2) as ev:
        print(ev.evaluate(genes).fitness)
    """


def _run(tmp_path, source: str, *args: str) -> subprocess.CompletedProcess:
    script = tmp_path / "mine.py"
    script.write_text(textwrap.dedent(source))
    return subprocess.run(
        [sys.executable, *args, str(script)], capture_output=True, text=True, timeout=120
    )


def test_an_unguarded_script_gets_one_line_naming_the_guard(tmp_path):
    done = _run(tmp_path, UNGUARDED)
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("swarmjoco.parallel.WorkerError: ")
    assert "mine.py, line 6" in last  # the first evaluation, where the pool opens
    assert 'if __name__ == "__main__":' in last and "docs/api.md" in last
    assert "rerun to resume" not in done.stderr  # not the dead-worker advice
    assert done.stderr.count("Traceback") == 1  # no worker tracebacks: no worker started


def test_a_function_called_from_the_top_level_is_refused_too(tmp_path):
    source = """\
        from swarmjoco.parallel import ProcessMap

        def main():
            ProcessMap(2).close()

        main()
        """
    done = _run(tmp_path, source)
    assert done.returncode != 0 and "mine.py, line 6" in done.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize(
    "source",
    [
        # the guard, with the call inside it directly or through a function
        """\
        from swarmjoco.parallel import check_main_guard

        if __name__ == "__main__":
            check_main_guard()
            print("ok")
        """,
        """\
        from swarmjoco.parallel import check_main_guard

        def main():
            check_main_guard()
            print("ok")

        if __name__ == '__main__':
            main()
        """,
    ],
)
def test_a_guarded_script_passes(tmp_path, source):
    done = _run(tmp_path, source)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_no_script_to_rerun_passes():
    code = "from swarmjoco.parallel import check_main_guard; check_main_guard(); print('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "ok"
    pl.check_main_guard()  # pytest's own __main__ (a package's, or a guarded console script)


def test_guarded_blocks_are_found_by_their_lines():
    source = (
        "x = 1\nif __name__ == '__main__':\n    a()\n    b()\nif __name__ != '__main__':\n    c()\n"
    )
    assert pl._guarded_lines(source) == [(2, 4)]


@pytest.mark.slow
def test_ctrl_c_stops_a_pool_at_once_and_says_what_is_kept(tmp_path):
    """SIGINT to the process group, as a terminal's Ctrl-C: the workers are stopped, not waited
    for (their chunks would take seconds more)."""
    import os
    import signal
    import time
    from pathlib import Path

    genotype = Path(__file__).parent / "data" / "long_seed1_gen89.json"
    argv = [sys.executable, "-m", "swarmjoco", "postevaluate", str(genotype), "--out",
            str(tmp_path / "pe"), "--repeats", "10", "--cycles", "10000", "--workers", "2",
            "--quiet"]  # fmt: skip
    p = subprocess.Popen(argv, start_new_session=True, stderr=subprocess.PIPE, text=True)
    time.sleep(10.0)  # the pool is up and both workers are inside their first chunk
    assert p.poll() is None, "the postevaluation ended before the interrupt"
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert time.monotonic() - t0 < 5.0
    assert p.returncode == 130
    assert err.strip().splitlines()[-1].startswith("swarmjoco postevaluate: interrupted; ")


# ----------------------------------------------------------------------------------------------
# The one path for trials: jobs in, per-job results and costs out
def test_run_jobs_gives_each_job_its_trials_results_whatever_the_chunks():
    import numpy as np

    from swarmjoco import engine as en
    from swarmjoco import task as tk
    from swarmjoco.trials import Results, Trial

    genes = np.random.default_rng(4).uniform(size=(3, 84))
    cfg = tk.TaskConfig(cycles=40)
    # a chunk naming genotypes 2 and 0 gets only those rows, renumbered: the same results
    first = (Trial(2, "L", 5), Trial(0, "R", 6), Trial(2, "R", 7))
    second = (Trial(1, "L", 8),)
    ref = en.Engine().run(genes, list(first + second), cfg)
    for size in (1, 2, 3):
        out = pl.run_jobs(genes, [pl.TrialJob(first), pl.TrialJob(second)], cfg, pl.SerialMap(),
                          chunk_size=size)  # fmt: skip
        got = Results.concatenate(out.results)
        for k in Results.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(got, k), getattr(ref, k))
        assert [len(r.end) for r in out.results] == [3, 1]
        assert len(out.task_wall) == -(-3 // size) + 1  # chunks never span two jobs
        assert out.cpu > 0 and out.wall > 0
        assert out.trial_cycles == int(ref.cycles.sum())
    # a plain map(func, *iterables), without on_result, serves as well
    plain = pl.run_jobs(genes, [pl.TrialJob(second)], cfg, map)
    np.testing.assert_array_equal(plain.results[0].fitness, ref.fitness[3:])

"""Progress of the long commands: evolve's bar of each evaluation's and validation's chunks,
and bars whose clock moves between two updates."""

from __future__ import annotations

import time

from tqdm import tqdm

from swarmjoco.parallel import SerialMap
from swarmjoco.progress import ProgressMap, ticking


def validate_chunk(x, y):  # named as evolution's task: the bar says "validating"
    return x * y


def test_the_progress_map_changes_nothing_but_the_display(capsys):
    seen = []
    pm = ProgressMap(SerialMap(), enabled=True)
    assert pm.parallelism == 1
    out = pm(validate_chunk, [1, 2, 3], [10, 20, 30], on_result=lambda i, r: seen.append((i, r)))
    assert out == [10, 40, 90]  # the results, in order
    assert seen == [(0, 10), (1, 40), (2, 90)]  # the caller's own callback, as each finishes
    err = capsys.readouterr().err
    assert "validating the candidates" in err and "0/3" in err  # a bar of the three chunks


def test_a_ticking_bar_redraws_while_nothing_finishes():
    bar = tqdm(total=1, disable=False, file=open("/dev/null", "w"))  # noqa: SIM115
    drawn = []
    real = bar.refresh
    bar.refresh = lambda *a, **k: (drawn.append(time.monotonic()), real(*a, **k))
    with ticking(bar, seconds=0.05):
        time.sleep(0.33)  # one long task, no update
    bar.close()
    assert len(drawn) >= 4  # about one redraw per 0.05 s: its elapsed time moves


def test_bench_shows_a_bar_of_its_legs(monkeypatch, capsys):
    from swarmjoco.benchmarks import engine as benchmark
    from swarmjoco.cli import main

    legs = []

    def fake_run(repeats, progress, **kw):  # the legs of benchmark.run, instantly
        legs.append("record")
        progress("record")
        for _ in range(repeats):
            for leg in ("pipeline", "mujoco_only", "replay"):
                legs.append(leg)
                progress(leg)
        legs.append("naive")
        progress("naive")
        return {"legs": len(legs)}

    monkeypatch.setattr(benchmark, "run", fake_run)
    assert main(["bench", "--repeats", "2"]) == 0
    captured = capsys.readouterr()
    # the recording, 2 x (pipeline, MuJoCo-only, replay), the naive loop
    assert '"legs": 8' in captured.out
    assert "bench legs" in captured.err and "8/8" in captured.err
    assert main(["bench", "--repeats", "1", "--quiet"]) == 0
    assert "bench legs" not in capsys.readouterr().err

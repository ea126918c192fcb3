"""`swarmjoco compare`: hours to a validated success and medians, on hand-made run logs."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from swarmjoco import cli
from swarmjoco import evolution as evo
from swarmjoco.evolution import compare as cp
from swarmjoco.evolution.checkpoint import OptimiserState


def _validation(success_l: float, success_r: float) -> dict:
    cand = {
        "label": "top1",
        "trials": 96,
        "success": {"L": success_l, "R": success_r},
        "worse_success": min(success_l, success_r),
        "mean_fitness": 10.0 * (success_l + success_r),
    }
    champ = {"generation": 0, "candidate": "top1", "success": cand["success"], "mean_fitness": 1.0}
    return {"candidates": [cand], "cpu_seconds": 1.0, "trial_cycles": 1, "champion": champ}


def fake_run(folder, algorithm: str, hours: list[float], validations: dict[int, tuple], **identity):
    """A run folder whose generation g ended at hours[g] CPU-hours, validated as given."""
    run = folder / "run-00"
    run.mkdir(parents=True)
    opt = OptimiserState(rng=np.random.default_rng(0).bit_generator.state)
    identity = {"algorithm": algorithm, **identity}
    st = evo.RunState(identity=identity, generation=len(hours), optimiser=opt)
    st.history_best = [float(g) for g in range(len(hours))]
    st.history_mean = st.history_best
    evo.save_checkpoint(run / evo.CHECKPOINT, st)
    with open(run / evo.LOG, "w") as fh:
        for g, h in enumerate(hours):
            rec = {"generation": g, "best": float(g), "mean": float(g), "cpu_seconds": 3600.0 * h}
            if g in validations:
                rec["validation"] = _validation(*validations[g])
            fh.write(json.dumps(rec) + "\n")
    return run


def test_hours_to_thresholds_and_table(tmp_path):
    # run a: champion 40/60 at 0.5 h, 85/95 at 1.0 h; run b never better than 50/10
    fake_run(tmp_path / "a", "cmaes", [0.25, 0.5, 0.75, 1.0], {1: (0.4, 0.6), 3: (0.85, 0.95)})
    fake_run(tmp_path / "b", "cmaes", [0.5, 1.0, 1.5], {2: (0.5, 0.1)})
    runs = [cp.load_run(d) for d in cp.run_folders([tmp_path / "a", tmp_path / "b"])]
    a, b = runs
    assert a.label == "a" and a.algorithm == "cmaes"
    assert a.hours_to(0.5) == 1.0 and a.hours_to(0.8) == 1.0 and a.hours_to(0.9) is None
    assert b.hours_to(0.5) is None  # 10% in Env. R: not both environments
    md = cp.compare_markdown(runs)
    assert "| cmaes | 2 | 1.00, 1.50 | 1.00, not reached; not reached |" in md
    assert "| a | cmaes | 4 | 1.00 | 3.0 | 85.0% / 95.0% | 0 |" in md  # run | setting | ...


def test_a_finished_runs_compressed_log_is_read_as_the_plain_one(tmp_path):
    # results/ keeps a finished run's log as evolution.jsonl.gz (docs/repository.md)
    run = fake_run(
        tmp_path / "a", "cmaes", [0.25, 0.5, 0.75, 1.0], {1: (0.4, 0.6), 3: (0.85, 0.95)}
    )
    log = run / evo.LOG
    log.with_name(log.name + ".gz").write_bytes(gzip.compress(log.read_bytes()))
    log.unlink()
    assert cp.run_folders([tmp_path / "a"]) == [run] == cp.run_folders([run])
    r = cp.load_run(run)
    assert r.label == "a" and r.setting == "cmaes"
    np.testing.assert_array_equal(r.cpu_hours, [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(r.best, [0.0, 1.0, 2.0, 3.0])
    assert (r.hours_to(0.4), r.hours_to(0.8), r.hours_to(0.9)) == (0.5, 1.0, None)


def test_a_comparison_of_no_run_is_refused_and_writes_nothing(tmp_path):
    with pytest.raises(evo.EvolutionError, match="no run to compare"):
        cp.compare([], tmp_path / "cmp")
    assert not (tmp_path / "cmp").exists()


def test_median_success_is_the_middle_run_at_every_time(tmp_path):
    # three runs' champions (worse env): 20% from 0.5 h / 60% from 0.5 h / 100% from 1.0 h
    fake_run(tmp_path / "a", "ga", [0.5, 2.0], {0: (0.2, 0.9)})
    fake_run(tmp_path / "b", "ga", [0.5, 2.0], {0: (0.6, 0.6)})
    fake_run(tmp_path / "c", "ga", [0.5, 1.0, 2.0], {1: (1.0, 1.0)})
    runs = [cp.load_run(tmp_path / n / "run-00") for n in "abc"]
    grid, med = cp.median_by_setting(runs, "success")["ga"]
    at = lambda h: med[np.argmin(np.abs(grid - h))]  # noqa: E731
    # no median before every run has a champion: a run not validated yet is not at 0%
    assert np.isnan(at(0.25))  # nobody validated yet
    assert np.isnan(at(0.75))  # a and b at 0.2 and 0.6, c not validated yet
    assert at(1.5) == pytest.approx(0.6)  # 0.2, 0.6, 1.0
    # a setting of one run has no median: its own line is drawn thick instead
    assert "ga" not in cp.median_by_setting(runs[:1], "success")
    assert "ga" not in cp.median_by_setting(runs[:1], "fitness")


def test_compare_command_writes_and_refuses_to_overwrite(tmp_path, capsys):
    fake_run(tmp_path / "a", "openai-es", [0.1, 0.2], {1: (0.5, 0.5)})
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(tmp_path / "a"), "--out", str(out)]) == 0
    assert (out / "compare.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "fig4.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out / "compare.json").read_text())
    assert summary["runs"][0]["hours_to"]["0.5"] == pytest.approx(0.2)
    before = (out / "compare.md").read_bytes()
    assert cli.main(["compare", str(tmp_path / "a"), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and (out / "compare.md").read_bytes() == before
    assert cli.main(["compare", str(tmp_path / "nothing"), "--out", str(out), "--force"]) == 2


def test_settings_keep_diagnostic_arms_out_of_the_default_median(tmp_path):
    default = evo.EvolutionParams(algorithm="cmaes").identity(seed=3)
    assert cp.setting_of(default) == "cmaes"  # seed and pycma's version are no setting
    noise_off = {**default, "task": {**default["task"], "noise": False}}
    assert cp.setting_of(noise_off) == "cmaes (noise=false)"
    big = {**default, "population": 68, "cmaes_sigma": 0.1}
    assert cp.setting_of(big) == "cmaes (population=68, cmaes_sigma=0.1)"
    short = evo.EvolutionParams(algorithm="ga").identity(seed=0)
    short["task"]["cycles"] = 1500
    assert cp.setting_of(short) == "ga (cycles=1500)"
    # two default seeds share a median; the noise-off arm has its own row
    fake_run(tmp_path / "a", "cmaes", [0.5, 1.0], {1: (0.6, 0.6)})
    fake_run(tmp_path / "b", "cmaes", [0.5, 1.0], {1: (0.8, 0.8)})
    fake_run(tmp_path / "c", "cmaes", [0.5, 1.0], {1: (0.0, 0.0)}, task={"noise": False})
    runs = [cp.load_run(tmp_path / n / "run-00") for n in "abc"]
    assert [r.setting for r in runs] == ["cmaes", "cmaes", "cmaes (noise=false)"]
    md = cp.compare_markdown(runs)
    assert "| cmaes | 2 | 1.00, 1.00 | 1.00, 1.00; 1.00 |" in md
    assert "| cmaes (noise=false) | 1 | 1.00 | not reached; not reached |" in md
    assert "| c | cmaes (noise=false) | 2 |" in md


# ----------------------------------------------------------------------------------------------
# Figure layouts: nothing overlaps, nothing is cut off, every run is named
def assert_readable(fig) -> None:
    """Tick labels apart, the legend clear of every panel, y labels clear of their plot areas,
    every text on the page."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    page = fig.bbox
    texts = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            ticks = zip(axis.get_majorticklocs(), axis.get_majorticklabels(), strict=True)
            # the ticks drawn: those inside the panel's limits
            labels = [t for x, t in ticks if lo <= x <= hi and t.get_visible() and t.get_text()]
            boxes = [t.get_window_extent(renderer) for t in labels]
            for a, b in zip(boxes, boxes[1:], strict=False):
                assert not a.overlaps(b), f"tick labels {a} and {b} overlap"
            texts += labels
        ylabel = ax.yaxis.label.get_window_extent(renderer)
        assert ylabel.x1 <= ax.bbox.x0 + 1, "a y label runs into its plot"
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            assert not box.overlaps(ax.get_tightbbox(renderer)), "the legend covers a panel"
        texts.append(legend)
    for t in texts:
        box = t.get_window_extent(renderer)
        if box.width == 0:
            continue
        assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1, f"{t} is cut off"
        assert page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1, f"{t} is cut off"


def many_runs(tmp_path) -> list:
    """Eleven runs with long settings: two of one folder, one validated once at 0%, two never."""
    hours = [0.5 * (g + 1) for g in range(30)]  # 15 CPU-hours: two-digit tick labels
    long = {"fitness_over_envs": "worse", "cmaes_sigma": 0.05, "cmaes_max_restarts": 4,
            "population": 15, "trials": 24, "symmetry": "mirror", "cmaes_restarts": "none",
            "cmaes_stagnation": 30}  # a legend entry longer than the page is wide  # fmt: skip
    runs_of = [("multi", "cmaes", {5: (0.2, 0.4)}, {}), ("zero", "cmaes", {3: (0.0, 0.0)}, long)]
    for i in range(7):
        arm = (f"arm-{i}-with-a-long-name", "ga", {10: (0.5, 0.1 * i)}, {"trials": 2 * i + 2})
        runs_of.append(arm)
    runs_of += [("never", "openai-es", {}, {}), ("never-either", "cmaes", {}, {"cmaes_sigma": 0.1})]
    for name, algo, val, ident in runs_of:
        fake_run(tmp_path / name, algo, hours, val, **ident)
    second = tmp_path / "multi" / "run-01"  # a second run in the same folder
    second.mkdir()
    for f in (evo.CHECKPOINT, evo.LOG):
        (second / f).write_bytes((tmp_path / "multi" / "run-00" / f).read_bytes())
    folders = cp.run_folders([tmp_path / n for n, *_ in runs_of])
    return [cp.load_run(d) for d in folders]


def test_compare_figure_reads_well_with_many_runs(tmp_path):
    runs = many_runs(tmp_path)
    assert len(runs) == 12
    labels = [r.label for r in runs]
    assert labels[:2] == ["multi/run-00", "multi/run-01"]  # alike, not "multi" and "multi/run-01"
    assert "zero" in labels and "never" in labels  # a single run-00 keeps its folder's name
    fig = cp.compare_figure(runs)
    assert_readable(fig)
    av, env_l, env_r, af = fig.axes
    validated = [r for r in runs if r.points]
    assert len(validated) == 10
    for ax in (env_l, env_r):
        # a step line and its validation markers per validated run; none for the two others
        assert len(ax.get_lines()) == 2 * len(validated) + 3  # + the three threshold lines
        # the champion validated once at 0% is a level line at 0 from its validation on
        lines = ax.get_lines()
        zero = [ln for ln in lines if len(ln.get_xdata()) == 2 and max(ln.get_ydata()) == 0]
        assert zero and zero[0].get_xdata()[0] == pytest.approx(2.0)  # validated at 4 x 0.5 h
    (legend,) = fig.legends
    names = [t.get_text() for t in legend.get_texts()]
    assert len(names) == len(cp.settings(runs))
    assert sum("never validated" in n for n in names) == 2


def test_fig4_names_every_run_below_the_plot(tmp_path):
    from swarmjoco.evolution.plots import runs_figure

    runs = many_runs(tmp_path)
    fig = runs_figure({f"{r.label} ({r.setting})": list(r.best) for r in runs})
    assert_readable(fig)
    (legend,) = fig.legends
    assert len(legend.get_texts()) == len(runs)  # every curve named, none cut off
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in fig.axes[0].get_lines()}
    assert len(styles) == len(runs)  # past ten runs the colours repeat with another style

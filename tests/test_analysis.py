"""Analyses (sec. 8.2-8.5): sound summary, spectra, rotation, disruption sweeps, trajectories."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from test_postevaluation import random_genes, spinner_genes

from swarmjoco import analysis as an
from swarmjoco import engine as en
from swarmjoco import figures
from swarmjoco import geometry as g
from swarmjoco import postevaluation as pe
from swarmjoco import postevaluation_figures as pf
from swarmjoco import task as tk
from swarmjoco.analysis import failures as fl
from swarmjoco.analysis import reassign as rs
from swarmjoco.cli import main
from swarmjoco.controllers import ctrnn
from swarmjoco.errors import ParameterError
from swarmjoco.runspec import RunSpec
from swarmjoco.trials import Results

SPIN_RATE = 2 * g.MAX_WHEEL_SPEED / g.WHEEL_SEPARATION  # 1.625 rad/s, counter-clockwise


def test_self_share_by_hand():
    s = np.zeros((4, 3, 2))
    n = np.zeros((4, 3, 2))
    s[:] = 0.9
    n[:, 0, 0] = [0.1, 0.1, 0.1, 0.1]  # robot0 S1: 0.9 / 1.0
    n[:, 1, 1] = [0.0, 0.2, 0.4, 0.2]  # robot1 S2: mean 0.2 -> 0.9 / 1.1
    share = an.self_share(s, n)
    assert share["per_robot"]["robot0"]["S1"] == pytest.approx(0.9)
    assert share["per_robot"]["robot1"]["S2"] == pytest.approx(0.9 / 1.1)
    assert share["per_robot"]["robot2"]["S1"] == pytest.approx(1.0)
    assert share["per_robot"]["robot2"]["kind"] == "AL"
    assert share["overall"] == pytest.approx(5.4 / (5.4 + 0.3))


def test_rotation_rate_unwraps_and_signs():
    t = np.arange(500) * g.CONTROL_DT

    def wrapped(x):
        return (x + np.pi) % (2 * np.pi) - np.pi

    heading = np.stack([wrapped(1.3 * t), wrapped(-0.4 * t + 2.0), np.full_like(t, 0.3)], axis=1)
    np.testing.assert_allclose(an.rotation_rate(heading), [1.3, -0.4, 0.0], atol=1e-12)


def test_speeds_tell_wagging_from_rotating():
    """Robot 0 moves 0.01 m per cycle along x (0.1 m/s) without turning; robot 1 wags on the
    spot, +0.1 then -0.1 rad per cycle (1 rad/s of turning, no net rotation); robot 2 rotates
    on the spot, +0.05 rad per cycle across the wrap at pi (0.5 rad/s both ways)."""
    n = 11
    pose = np.zeros((n, 3, 3))
    pose[:, 0, 0] = 0.01 * np.arange(n)
    pose[:, 1, 2] = 0.1 * (np.arange(n) % 2)
    pose[:, 2, 2] = (np.pi - 0.2 + 0.05 * np.arange(n) + np.pi) % (2 * np.pi) - np.pi
    linear, turning = an.speeds(pose)
    np.testing.assert_allclose(linear, [0.1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(turning, [0.0, 1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(an.rotation_rate(pose[:, :, 2]), [0.0, 0.0, 0.5], atol=1e-12)


def test_heading_spectrum_peak_is_the_signed_rotation_frequency():
    t = np.arange(1000) * g.CONTROL_DT
    heading = np.stack([2 * np.pi * 0.25 * t, -2 * np.pi * 0.5 * t], axis=1)
    f, p = an.heading_spectrum(heading)
    assert an._peak(f, p[:, 0], positive_only=False) == pytest.approx(0.25)
    assert an._peak(f, p[:, 1], positive_only=False) == pytest.approx(-0.5)
    f1, p1 = an.power_spectrum(np.sin(2 * np.pi * 0.7 * t))
    assert an._peak(f1, p1) == pytest.approx(0.7)


@pytest.fixture
def spin_file(tmp_path):
    path = tmp_path / "spin.json"
    ctrnn.save_genotype(path, spinner_genes())
    return path


def test_sound_analysis_of_the_spinner(tmp_path, spin_file, capsys):
    out = tmp_path / "a"
    argv = ["analyze", "sound", str(spin_file), "--env", "L", "--out", str(out),
            "--cycles", "200", "--allow-failure"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "sound_L.json").read_text())
    assert summary["trial"]["end"] == "timeout" and summary["trial"]["start"] == "P1"
    for name, r in summary["robots"].items():
        # counter-clockwise on the spot at ~ 1.625 rad/s (multiplicative noise averages out)
        assert r["rotation_rate_rad_s"] == pytest.approx(SPIN_RATE, rel=0.03), name
        assert r["heading_peak_hz"] == pytest.approx(SPIN_RATE / (2 * np.pi), abs=0.02)
        assert r["eta_emitted_mean"] == pytest.approx(0.5, abs=0.01)  # sigma(0): genes all 0.5
        for mic in ("S1", "S2"):
            m = r["mics"][mic]
            assert m["nonself_mean"] > 0
            # the non-self component oscillates with the rotation
            assert m["nonself_peak_hz"] == pytest.approx(SPIN_RATE / (2 * np.pi), abs=0.02)
    share = summary["self_share"]["overall"]
    assert 0.5 < share < 1.0
    with open(out / "sound_L_timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 200 and "robot2_S1_nonself" in rows[0]
    assert (out / "sound_L.png").stat().st_size > 0
    assert (out / "sound_L_spectra.png").stat().st_size > 0
    assert "rotation +1.6" in capsys.readouterr().out


def test_no_success_is_a_clear_error(tmp_path, spin_file, capsys):
    argv = ["analyze", "sound", str(spin_file), "--env", "R", "--out", str(tmp_path / "a"),
            "--cycles", "20", "--attempts", "3"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "no successful trial in Env. R within 3 attempts" in err
    assert not (tmp_path / "a").exists()  # no empty folder left behind


def test_find_trial_takes_the_first_success_in_order(monkeypatch):
    """Attempts run P1..P12 per repetition; the first success in that order is taken."""
    calls = []

    def fake_map(genotypes, jobs, config, workers=1, **kw):
        trials = jobs[0].trials
        calls.append(trials)
        end = np.full(len(trials), tk.TIMEOUT)
        if len(calls) == 2:  # second round (repetition 1): P4 and P9 succeed
            end[[3, 8]] = tk.SUCCESS
        z = np.zeros(len(trials))
        ones = np.ones(len(trials), dtype=int)
        eta = np.zeros((len(trials), 3))
        none = np.full(len(trials), tk.NO_LEG)  # no leg entered
        return [Results(z, z, z, z, z, z, z, end, ones, z, eta, none, z, z)]

    monkeypatch.setattr("swarmjoco.analysis.trials.run_trial_jobs", fake_map)
    cfg = tk.postevaluation_config(10)
    found = an.find_trial(spinner_genes(), "L", cfg, seed=3, attempts=30)
    assert (found.key.start, found.key.repeat, found.attempt) == (3, 1, 15)
    assert found.trial.seed == pe.trial_seed(3, 0, "L", 3, 1)
    assert [len(c) for c in calls] == [12, 12]
    with pytest.raises(ValueError, match="within 12 attempts"):
        an.find_trial(spinner_genes(), "L", cfg, seed=3, attempts=12)


def test_disrupt_test_a_json_and_figure(tmp_path, capsys):
    path = tmp_path / "rand.json"
    ctrnn.save_genotype(path, random_genes())
    out = tmp_path / "d"
    argv = ["analyze", "disrupt", str(path), "--test", "A", "--out", str(out), "--repeats", "1",
            "--cycles", "110", "--env", "L", "--levels", "18,180", "--quiet",
            "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    report = json.loads((out / "disrupt_A.json").read_text())
    assert [r["alpha_deg"] for r in report["conditions"]] == [18.0, 180.0]
    for r in report["conditions"]:
        assert r["trials"] == 12 and r["env"] == "L"
        pct = r["failure_pct"]
        parts = pct["timeout"] + pct["robot_robot"] + pct["robot_wall"]
        assert pct["total"] == pytest.approx(parts)
        assert r["successes"] + sum(r["failures"].values()) == 12
    assert (out / "disrupt_A.png").read_bytes()[:4] == b"\x89PNG"
    # the baseline is the undisrupted postevaluation of the same seeds: the same counts as
    # `swarmjoco postevaluate` of this genotype alone
    (base,) = report["baseline"]
    assert base["env"] == "L" and base["trials"] == 12
    pe_out = tmp_path / "pe"
    argv = ["postevaluate", str(path), "--out", str(pe_out), "--repeats", "1", "--cycles", "110",
            "--env", "L", "--workers", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    post = json.loads((pe_out / "postevaluation.json").read_text())["genotypes"][0]["envs"]["L"]
    assert base["successes"] == post["successes"] and base["failures"] == post["failures"]


def test_disrupt_defaults_are_the_papers_grid():
    a = an.disruption_conditions("B")
    assert len(a) == 20 and sorted({c.disruption.alpha_deg for c in a}) == list(an.ALPHAS_DEG)
    assert an.ALPHAS_DEG == tuple(18.0 * k for k in range(1, 11))
    iid = an.disruption_conditions("iid")
    assert len(iid) == 2 * 2 * 2 * 10
    assert {(c.disruption.robot_type, c.disruption.mic, c.env) for c in iid} == {
        (t, m, e) for t in ("AL", "IR") for m in (0, 1) for e in ("L", "R")
    }
    assert sorted({c.disruption.reduction for c in iid}) == pytest.approx(
        [p / 10 for p in range(1, 11)]
    )


@pytest.mark.parametrize(
    "analysis",
    [
        lambda genes, config: an.disruption_sweep(genes, "A", config),
        lambda genes, config: an.trajectory_analysis(genes, "L", config=config),
        lambda genes, config: an.sound_analysis(genes, "L", config=config),
        lambda genes, config: fl.failure_map(genes, config),
        lambda genes, config: rs.reassignment_test(genes, config=config),
    ],
    ids=["disrupt", "trajectory", "sound", "failures", "reassign"],
)
def test_the_analyses_run_only_under_the_postevaluations_rules(analysis):
    with pytest.raises(ParameterError) as refused:
        analysis(random_genes(), tk.preset("evolution", cycles=5))
    assert refused.value.names == ("config",)
    assert str(refused.value).startswith("config has mode 'evolution'")


def test_disrupt_iid_sweep_and_figure(tmp_path):
    config, spec = tk.postevaluation_config(105), RunSpec(repeats=1, envs=("R",))
    report = an.disruption_sweep(random_genes(), "iid", config, spec, levels=(1.0,))
    cells = {(r["robot_type"], r["mic"]) for r in report["conditions"]}
    assert cells == {("AL", "S1"), ("AL", "S2"), ("IR", "S1"), ("IR", "S2")}
    assert all(r["reduction_pct"] == 100.0 for r in report["conditions"])
    files = an.write_disruption(tmp_path, report)
    assert json.loads(open(files["json"]).read())["test"] == "iid"


def test_trajectory_outputs(tmp_path, spin_file):
    out = tmp_path / "t"
    argv = ["analyze", "trajectory", str(spin_file), "--env", "R", "--out", str(out),
            "--cycles", "50", "--allow-failure"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "trajectory_R.json").read_text())
    assert doc["light"] == list(g.LIGHT_POSITIONS["R"])
    assert [r["kind"] for r in doc["robots"]] == list(g.ROBOT_KINDS)
    assert all(len(r["x"]) == 50 for r in doc["robots"])
    lines = (out / "trajectory_R.csv").read_text().splitlines()
    assert lines[0] == "cycle,time_s,robot,kind,x,y,heading" and len(lines) == 1 + 50 * 3
    assert (out / "trajectory_R.png").read_bytes()[:4] == b"\x89PNG"
    # spinning in place: every path stays within a few mm of its start
    for r in doc["robots"]:
        assert np.hypot(np.ptp(r["x"]), np.ptp(r["y"])) < 0.01


def test_arena_outline_is_the_closed_inverted_u():
    w = figures.arena_outline()
    assert np.array_equal(w[0], w[-1])
    assert w[:, 0].max() == g.CORRIDOR_X and w[:, 1].min() == g.LEG_END_Y
    # shoelace area: corridor 1.8 x 0.5 plus two legs 0.5 x 0.55
    x, y = w[:-1, 0], w[:-1, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(1.8 * 0.5 + 2 * 0.5 * 0.55)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["sound", "{g}", "--env", "both", "--out", "{o}"], "--env must be L or R"),
        (["trajectory", "{g}", "--env", "Q", "--out", "{o}"], "--env must be L or R"),
        (["sound", "{g}", "--env", "L", "--out", "{o}", "--attempts", "0"], "--attempts"),
        (["disrupt", "{g}", "--test", "C", "--out", "{o}"], "--test must be A, B or iid"),
        (["disrupt", "{g}", "--test", "A", "--out", "{o}", "--levels", "x"], "--levels"),
        (["disrupt", "{g}", "--test", "iid", "--out", "{o}", "--levels", "150"], "(0, 100]"),
        (["disrupt", "{m}", "--test", "A", "--out", "{o}"], "no such file"),
    ],
)
def test_analyze_bad_inputs(tmp_path, spin_file, capsys, argv, needle):
    fill = {"{g}": str(spin_file), "{o}": str(tmp_path / "o"), "{m}": str(tmp_path / "nope.json")}
    assert main(["analyze", *[fill.get(a, a) for a in argv]]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


@pytest.mark.parametrize(
    "argv",
    [
        ["postevaluate"],
        ["analyze"],
        ["analyze", "sound"],
        ["analyze", "disrupt"],
        ["analyze", "trajectory"],
    ],
)
def test_help_pages_render(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    assert "usage: swarmjoco" in capsys.readouterr().out


@pytest.mark.parametrize(("test", "envs"), [("A", ("L",)), ("B", ("L", "R")), ("iid", ("R",))])
def test_disruption_figure_heading_and_legend_fit_above_the_panels(test, envs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    levels = (1.0,) if test == "iid" else (18.0,)
    report = an.disruption_sweep(
        random_genes(), test, tk.postevaluation_config(20), RunSpec(repeats=1, envs=envs), levels
    )
    fig = an.disruption_figure(report)
    renderer = FigureCanvasAgg(fig).get_renderer()
    page = fig.bbox
    (legend,) = fig.legends
    texts = [fig._suptitle, legend]
    boxes = [t.get_window_extent(renderer) for t in texts]
    panels_top = max(ax.get_tightbbox(renderer).y1 for ax in fig.axes)
    for box in boxes:  # inside the page: nothing cropped
        assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1
        assert page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1
    head, leg = boxes
    assert head.y0 >= leg.y1 - 1  # the heading above the legend
    assert leg.y0 >= panels_top - 1  # the legend above every panel and its title


# ----------------------------------------------------------------------------------------------
# Figure titles name a team or hardware other than the paper's; units agree
OTHER = {"team": "IR,IR,IR,AL", "mic_angles": (90.0, -90.0), "ir_range": 0.2}


def test_world_note_names_only_what_differs_from_the_paper():
    paper = tk.TaskConfig().layout.describe()
    assert figures.world_note(paper) == ""
    other = tk.TaskConfig(**OTHER).layout.describe()
    assert figures.world_note(other) == "team IR,IR,IR,AL, mics +90/-90 deg, IR range 0.2 m"
    light = tk.TaskConfig(light_angles=(60.0, -60.0)).layout.describe()
    assert figures.world_note(light) == "light sensors +60/-60 deg"


def _titles(fig) -> str:
    texts = [ax.get_title() for ax in fig.axes]
    if fig._suptitle is not None:
        texts.append(fig._suptitle.get_text())
    return "\n".join(texts)


def test_figures_of_another_team_say_so_and_the_paper_s_do_not():
    genes = random_genes()
    one = RunSpec(repeats=1, envs=("L",))
    for world, named in ((OTHER, True), ({}, False)):
        config = tk.postevaluation_config(40, **world)
        summary, rec, spectra = an.sound_analysis(genes, "L", config=config, require_success=False)
        fig, fig2 = an.sound_figures(rec, spectra, "L", summary["trial"])
        _, rec_t = an.trajectory_analysis(genes, "L", config=config, require_success=False)
        report, _ = pe.postevaluate(
            [pe.Genotype(genes, "g")], tk.postevaluation_config(5, **world), one
        )
        for f in (fig, fig2, an.trajectory_figure(rec_t, "L"), pf.success_figure(report)):
            assert ("team IR,IR,IR,AL, mics +90/-90 deg, IR range 0.2 m" in _titles(f)) is named
    disrupt = an.disruption_sweep(genes, "A", tk.postevaluation_config(5, **OTHER), one, (18.0,))
    assert "team IR,IR,IR,AL, mics +90/-90 deg" in _titles(an.disruption_figure(disrupt))


def test_spectra_axis_and_title_give_the_same_unit():
    summary, rec, spectra = an.sound_analysis(
        random_genes(), "L", config=tk.postevaluation_config(60), require_success=False
    )
    _, fig2 = an.sound_figures(rec, spectra, "L", summary["trial"])
    unit = "sound units$^2$/Hz"
    sound_axes = [ax for ax in fig2.axes if "non-self sound" in ax.get_title()]
    assert sound_axes and all(unit in ax.get_ylabel() for ax in sound_axes)
    assert unit in fig2._suptitle.get_text() and "1/Hz" not in fig2._suptitle.get_text()


def test_spectra_y_range_is_that_of_the_band_shown():
    """A spectrum at 1e-5 up to 0.25 Hz with a peak of 1e-3 at 0.05 Hz, and 1e-12 above: the
    plot shows 0-0.25 Hz (4 x the peak, at least 0.25 Hz) and its y range is the values there,
    times 1/3 and 3, not stretched down to the 1e-12 of the band it does not show."""
    summary, rec, spectra = an.sound_analysis(
        random_genes(), "L", config=tk.postevaluation_config(400), require_success=False
    )
    f = spectra["f"]
    p = np.where((f > 0) & (f <= 0.25 + 1e-9), 1e-5, 1e-12)
    p[np.argmin(np.abs(f - 0.05))] = 1e-3
    nonself = np.empty_like(spectra["nonself"])
    nonself[:] = p[:, None, None]
    _, fig2 = an.sound_figures(rec, {**spectra, "nonself": nonself}, "L", summary["trial"])
    sound_axes = [ax for ax in fig2.axes if "non-self sound" in ax.get_title()]
    for ax in sound_axes:
        assert ax.get_xlim() == pytest.approx((0.0, 0.25))
        assert ax.get_ylim() == pytest.approx((1e-5 / 3, 3e-3))


def test_reassign_writes_a_figure_of_its_success_rates(tmp_path, capsys):
    from swarmjoco.analysis.reassign import reassignment_figure

    path = tmp_path / "g.json"
    ctrnn.save_genotype(path, random_genes())
    out = tmp_path / "re"
    argv = ["analyze", "reassign", str(path), "--out", str(out), "--repeats", "1",
            "--cycles", "30", "--at", "10", "--workers", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == ["reassign.json", "reassign.png"]
    assert (out / "reassign.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((out / "reassign.json").read_text())
    fig = reassignment_figure(report)
    (ax,) = fig.axes
    heights = [round(b.get_height(), 9) for b in ax.patches]
    by_condition = {
        c: [r["success_pct"] for e in ("L", "R") for r in report["conditions"]
            if r["condition"] == c and r["env"] == e]
        for c in ("control", "reassigned")
    }  # fmt: skip
    assert heights == [round(v, 9) for v in by_condition["control"] + by_condition["reassigned"]]
    assert "IR,IR,AL -> AL,IR,IR from cycle 10" in ax.get_title()


# ----------------------------------------------------------------------------------------------
# Where trials fail (analyze failures)
def test_walls_and_regions_of_points_in_the_arena():
    # 5 cm below the corridor's top, 5 cm above the left leg's end, 5 cm right of the right
    # leg's inner wall, 3 cm above the block and 2 cm from the corridor's right end
    xy = np.array([[0.0, 0.20], [-0.65, -0.75], [0.45, -0.50], [0.10, -0.22], [0.88, 0.0]])
    dist, wall = fl.wall_distance(xy)
    assert dist == pytest.approx([0.05, 0.05, 0.05, 0.03, 0.02])
    assert [fl.SURFACES[w] for w in wall] == [
        "corridor top", "leg end", "leg inner", "block top", "outer"
    ]  # fmt: skip
    assert [fl.REGIONS[r] for r in fl.region(xy, "L")] == [
        "corridor", "light's leg", "other leg", "corridor", "corridor"
    ]  # fmt: skip
    assert [fl.REGIONS[r] for r in fl.region(xy, "R")][1:3] == ["other leg", "light's leg"]


def test_a_collision_is_located_at_the_robot_that_touches():
    R = g.ROBOT_RADIUS
    # R_AL (robot 2) 2 mm from the block's top in the corridor; the R_IRs far from every wall
    pose = np.array([[-0.2, 0.0, 0.0], [0.2, 0.05, 0.0], [0.1, -0.25 + R + 0.002, 0.0]])
    where = fl.locate(pose, "robot_wall", "L", g.ROBOT_KINDS)
    assert (where["kinds"], where["surface"], where["region"]) == ("AL", "block top", "corridor")
    assert where["robots"] == [2] and where["gap_m"] == pytest.approx(0.002)
    # robot 1 and R_AL 3 mm apart in the right leg (Env. R: the light's)
    pose = np.array([[-0.2, 0.0, 0.0], [0.65, -0.5, 0.0], [0.65, -0.5 - 2 * R - 0.003, 0.0]])
    where = fl.locate(pose, "robot_robot", "R", g.ROBOT_KINDS)
    assert (where["kinds"], where["region"], where["robots"]) == ("AL-IR", "light's leg", [1, 2])
    assert where["gap_m"] == pytest.approx(0.003)
    assert (where["x"], where["y"]) == pytest.approx((0.65, -0.5 - R - 0.0015))


@pytest.mark.parametrize("genes, cause", [(np.ones(84), "robot_robot"),
                                          (random_genes(9), "robot_wall")])  # fmt: skip
def test_failures_end_where_the_robots_touch(tmp_path, capsys, genes, cause):
    report = fl.failure_map(genes, tk.postevaluation_config(400), RunSpec(repeats=1, envs=("L",)))
    e = report["envs"]["L"]
    failures = report["failures"]
    assert e["trials"] == 12 and e["ends"][cause] == len(failures) > 0
    # a trial ends in the cycle its collision begins: at that cycle's start a robot is at most
    # one step from what it hits (0.065 m/s x 0.1 s = 6.5 mm, 10% motor and 10% displacement
    # noise: 7.9 mm), two robots at most two steps
    bound = {"robot_wall": 0.0079, "robot_robot": 2 * 0.0079}[cause]
    assert all(f["traced"] and f["end"] == cause and 0.0 <= f["gap_m"] <= bound for f in failures)
    assert sum(e["collisions_by_place"].values()) == len(failures)
    # the command writes the three files and refuses to overwrite them
    path = tmp_path / "g.json"
    ctrnn.save_genotype(path, genes)
    argv = ["analyze", "failures", str(path), "--out", str(tmp_path / "f"), "--env", "L",
            "--repeats", "1", "--cycles", "400", "--quiet", "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Env. L: 12 trials:" in out and "wrote" in out
    rows = list(csv.DictReader(open(tmp_path / "f" / "failures.csv")))
    assert len(rows) == len(failures) and {r["end"] for r in rows} == {cause}
    assert main(argv) == 2 and "--force" in capsys.readouterr().err


def test_formation_says_where_r_al_is_against_the_r_irs():
    """Env. L's light is at (-0.65, -0.60): on y = -0.60 the way to it is -x. R_AL at x = 0 with
    the R_IRs at x = -0.2 is 0.2 m behind them; swapped, 0.2 m ahead."""
    from types import SimpleNamespace

    from swarmjoco.analysis.trajectory import formation_summary

    behind = [[-0.2, -0.6, 0.0], [-0.2, -0.6, 0.0], [0.0, -0.6, 0.0]]
    ahead = [[0.0, -0.6, 0.0], [0.0, -0.6, 0.0], [-0.2, -0.6, 0.0]]
    rec = SimpleNamespace(kinds=("IR", "IR", "AL"), pose=np.array([behind, ahead, ahead]))
    f = formation_summary(rec, "L")
    assert f["al_lead_mean_m"] == pytest.approx((-0.2 + 0.2 + 0.2) / 3)
    assert f["al_behind_share"] == pytest.approx(1 / 3)
    assert formation_summary(SimpleNamespace(kinds=("IR", "IR"), pose=rec.pose[:, :2]), "L") is None


def test_an_interrupted_disruption_test_continues_where_it_stopped(tmp_path, monkeypatch):
    """Test A at 18 and 90 deg in Env. L (12 trials each, then the 12 undisturbed ones): a
    Ctrl-C in the second condition keeps the first; the same call runs the other two only and
    gives the uninterrupted report; other levels meet the kept chunks and are refused."""
    from test_postevaluation import _Interrupt

    genes = random_genes()
    kw = {"config": tk.postevaluation_config(40), "spec": RunSpec(repeats=1, envs=("L",)),
          "levels": (18.0, 90.0)}  # fmt: skip
    whole = an.disruption_sweep(genes, "A", **kw)
    out = tmp_path / "d"
    monkeypatch.setattr(en, "run_trials", _Interrupt(at=2))
    with pytest.raises(KeyboardInterrupt):
        an.disruption_sweep(genes, "A", resume=out, **kw)
    kept = an.disruption_partial_dir(out, "A")
    assert sorted(p.relative_to(kept).as_posix() for p in kept.glob("*/*.npz")) == ["000/0-12.npz"]
    again = _Interrupt(at=None)
    monkeypatch.setattr(en, "run_trials", again)
    assert an.disruption_sweep(genes, "A", resume=out, **kw) == whole
    assert again.calls == 2 and again.trials == 24
    # 90 -> 180 deg: condition 2 is another one now; refused, nothing destroyed
    other = {**kw, "levels": (18.0, 180.0)}
    with pytest.raises(ValueError, match="unfinished test A of other genotypes or settings"):
        an.disruption_sweep(genes, "A", resume=out, **other)
    assert len(list(kept.glob("*/*.npz"))) == 3
    fresh = _Interrupt(at=None)
    monkeypatch.setattr(en, "run_trials", fresh)
    restarted = an.disruption_sweep(genes, "A", resume=out, restart=True, **other)
    assert fresh.calls == 1  # 18 deg and the baseline were kept; only 180 deg is run
    assert restarted == an.disruption_sweep(genes, "A", **other)


def test_disrupt_command_removes_its_kept_chunks_once_written(tmp_path, capsys):
    path = tmp_path / "g.json"
    ctrnn.save_genotype(path, random_genes())
    out = tmp_path / "d"
    argv = ["analyze", "disrupt", str(path), "--test", "B", "--out", str(out), "--repeats",
            "1", "--cycles", "20", "--levels", "36", "--env", "R", "--quiet", "--workers",
            "1"]  # fmt: skip
    assert main(argv) == 0
    assert (out / "disrupt_B.json").exists()
    assert not an.disruption_partial_dir(out, "B").exists()

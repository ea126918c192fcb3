"""The reproduction pipeline (swarmjoco/reproduction.py, scripts/reproduce.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from swarmjoco import reproduction as rp

DATA = Path(__file__).parent / "data"
GENOTYPE = DATA / "long_seed1_gen89.json"
HEADER = "genotype,label,env,start,repeat,seed,end,cycles,collisions,final_distance\n"


def write_trials(path: Path, rows: list[tuple]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{g},x,{env},P{start},{rep},7,{end},100,0,0.5" for g, env, start, rep, end in rows]
    path.write_text(HEADER + "\n".join(lines) + "\n")
    return path


def test_first_success_is_analyzes_order(tmp_path):
    # analyze tries P1..P12 of repetition 0, then of repetition 1: attempt = 12 * rep + start
    csv = write_trials(
        tmp_path / "trials.csv",
        [
            (0, "L", 1, 1, "success"),  # attempt 13
            (0, "L", 5, 0, "success"),  # attempt 5: the first
            (0, "L", 2, 0, "robot_wall"),
            (1, "L", 1, 0, "success"),  # another genotype
            (0, "R", 12, 2, "success"),  # attempt 36
            (0, "R", 3, 0, "timeout"),
        ],
    )
    assert rp.first_success(csv, "L", 12) == 5
    assert rp.first_success(csv, "R", 12) == 36
    assert rp.first_success(csv, "R", 16) == 2 * 16 + 12  # a team of 4 meets P1..P16
    csv2 = write_trials(tmp_path / "none.csv", [(0, "L", 1, 0, "timeout")])
    assert rp.first_success(csv2, "L", 12) is None


def test_trial_flags_from_the_postevaluation(tmp_path):
    s = settings(tmp_path)
    write_trials(
        tmp_path / "postevaluation" / "trials.csv",
        [(0, "L", 5, 0, "robot_wall"), (0, "L", 7, 1, "success"), (0, "R", 1, 0, "timeout")],
    )
    assert rp.trial_flags(s, "L") == ["--attempts", "19"]
    assert rp.trial_flags(s, "R") == ["--allow-failure"]


def test_world_flags():
    assert rp.world_flags({"genes": []}) == ()
    paper = {"config": {"task": {"noise": True, "noise_mode": "multiplicative"}}}
    assert rp.world_flags(paper) == ()
    other = {
        "config": {"task": {"team": "IR,IR,AL,AL", "mic_angles": [90.0, -90.0], "ir_range": 0.2}}
    }
    assert rp.world_flags(other) == (
        "--team", "IR,IR,AL,AL", "--mics", "90,-90", "--ir-range", "0.2"
    )  # fmt: skip
    assert rp.world_task(other).layout.n_starts == 16
    for task in ({"noise": False}, {"noise_mode": "additive"}, {"start_radius": 0.2}):
        with pytest.raises(rp.ReproductionError):
            rp.world_flags({"config": {"task": task}})


def test_default_label(tmp_path):
    assert rp.default_label(tmp_path / "cmaes-s0" / "run-00" / "champion.json") == "cmaes-s0"
    assert rp.default_label(tmp_path / "ga" / "run-02" / "best.json") == "ga/run-02"
    assert rp.default_label(tmp_path / "groups" / "g9.json") == "groups"


def settings(out: Path, genotype: Path = GENOTYPE) -> rp.Settings:
    return rp.Settings(
        genotype=genotype,
        out=out,
        label="g",
        workers=1,
        repeats=1,
        cycles=30,
        alphas="180",
        iid_levels="100",
        world=(),
    )


def test_bad_input_is_one_line(tmp_path, capsys):
    assert rp.main([str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such genotype file" in err
    assert rp.main([str(GENOTYPE), "--out", str(tmp_path / "o"), "--steps", "sound,fig"]) == 2
    assert "--steps" in capsys.readouterr().err
    noisy = tmp_path / "off.json"
    noisy.write_text(json.dumps({"genes": [0.5] * 84, "config": {"task": {"noise": False}}}))
    assert rp.main([str(noisy), "--out", str(tmp_path / "o")]) == 2
    assert "noise = False" in capsys.readouterr().err
    # a step that needs an earlier one refuses to start without it
    assert rp.main([str(GENOTYPE), "--out", str(tmp_path / "o"), "--steps", "trajectory"]) == 2
    assert "needs step postevaluate" in capsys.readouterr().err
    assert not (tmp_path / "o" / "trajectory").exists()


def test_pipeline_runs_resumes_and_logs_its_commands(tmp_path):
    genotype = tmp_path / "g9" / "best.json"
    genotype.parent.mkdir()
    shutil.copy(GENOTYPE, genotype)
    out = tmp_path / "repro"
    argv = [str(genotype), "--out", str(out), "--workers", "1", "--repeats", "1"]
    argv += ["--cycles", "30", "--steps", "postevaluate,trajectory"]
    assert rp.main(argv) == 0
    post = json.loads((out / "postevaluation" / "postevaluation.json").read_text())
    assert post["genotypes"][0]["label"] == "g9"
    assert post["genotypes"][0]["envs"]["L"]["trials"] == 12  # P1..P12 x 1 repeat
    # 30 cycles cannot reach the light: the trajectory is P1's, marked as failed
    traj = json.loads((out / "trajectory" / "trajectory_L.json").read_text())
    assert traj["trial"]["start"] == "P1" and traj["trial"]["repeat"] == 0
    lines = (out / "commands.sh").read_text().splitlines()
    assert len(lines) == 3  # one postevaluation, a trajectory per environment
    assert lines[0].startswith("swarmjoco postevaluate ") and "--label g9" in lines[0]
    assert all("--allow-failure" in x for x in lines[1:])
    # run again: everything is there, nothing runs
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.json")}
    assert rp.main(argv) == 0
    assert (out / "commands.sh").read_text().splitlines() == lines
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.json")} == stamps
    # an interrupted step (one of two environments written) finishes the other only
    for p in (out / "trajectory").glob("trajectory_R.*"):
        p.unlink()
    assert rp.main(argv) == 0
    new = (out / "commands.sh").read_text().splitlines()[len(lines) :]
    assert len(new) == 1 and "--env R" in new[0]
    assert (out / "trajectory" / "trajectory_R.json").exists()


def test_a_rerun_with_other_settings_is_refused_then_forced(tmp_path, capsys):
    """--repeats 1, then --repeats 2 into the same folder: refused before any work, naming the
    difference; the first run's outputs are kept; --force remakes them with the new settings.
    --workers changes nothing in the outputs, so it is no difference."""
    out = tmp_path / "repro"
    base = [str(GENOTYPE), "--out", str(out), "--cycles", "30", "--steps", "postevaluate"]
    assert rp.main([*base, "--workers", "1", "--repeats", "1"]) == 0
    record = json.loads((out / rp.SETTINGS_FILE).read_text())
    made = record["postevaluation/postevaluation.json"]
    assert made[:2] == ["postevaluate", str(GENOTYPE)] and "--workers" not in made
    assert made[made.index("--repeats") + 1] == "1"
    capsys.readouterr()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert rp.main([*base, "--workers", "2", "--repeats", "1"]) == 0  # the same: skipped
    assert "postevaluate: done before, skipped" in capsys.readouterr().out
    assert rp.main([*base, "--workers", "1", "--repeats", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "made with other settings (--repeats 1 there, 2 here)" in err[0]
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    assert rp.main([*base, "--workers", "1", "--repeats", "2", "--force"]) == 0
    post = json.loads((out / "postevaluation" / "postevaluation.json").read_text())
    assert post["genotypes"][0]["envs"]["L"]["trials"] == 24  # P1..P12 x 2
    made = json.loads((out / rp.SETTINGS_FILE).read_text())["postevaluation/postevaluation.json"]
    assert made[made.index("--repeats") + 1] == "2"


def test_difference_names_the_first_changed_flag():
    a = ["postevaluate", "g.json", "--out", "o", "--repeats", "1", "--cycles", "30"]
    assert rp.difference(a, [*a[:5], "2", *a[6:]]) == "--repeats 1 there, 2 here"
    assert rp.difference(a, [*a, "--team", "IR,AL"]) == "--team (absent) there, IR,AL here"
    assert rp.made_with([*a, "--workers", "4", "--quiet", "--force"]) == a

"""The reproduction pipeline (swarmjoco/reproduction.py, `swarmjoco reproduce`,
scripts/reproduce.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from swarmjoco import jobs
from swarmjoco import reproduction as rp
from swarmjoco import task as tk
from swarmjoco.argv import error_line
from swarmjoco.cli import main as cli_main
from swarmjoco.runspec import RunSpec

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


def test_trial_attempts_from_the_postevaluation(tmp_path):
    s = settings(tmp_path)
    write_trials(
        tmp_path / "postevaluation" / "trials.csv",
        [(0, "L", 5, 0, "robot_wall"), (0, "L", 7, 1, "success"), (0, "R", 1, 0, "timeout")],
    )
    assert rp.trial_attempts(s, "L") == 19  # repetition 1's P7: 12 + 7
    assert rp.trial_attempts(s, "R") is None
    trajectory = {st.name: st for st in rp.steps(s)}["trajectory"].commands()
    assert trajectory[0].argv[-2:] == ["--attempts", "19"]
    assert trajectory[1].argv[-1] == "--allow-failure"


def test_world_values():
    assert rp.world_values({"genes": []}) == ()
    paper = {"config": {"task": {"noise": True, "noise_mode": "multiplicative"}}}
    assert rp.world_values(paper) == ()
    other = {
        "config": {"task": {"team": "IR,IR,AL,AL", "mic_angles": [90.0, -90.0], "ir_range": 0.2}}
    }
    assert rp.world_values(other) == (
        ("team", ("IR", "IR", "AL", "AL")), ("mic_angles", (90.0, -90.0)), ("ir_range", 0.2)
    )  # fmt: skip
    assert rp.world_task(other).layout.n_starts == 16
    for task in ({"noise": False}, {"noise_mode": "additive"}, {"start_radius": 0.2}):
        with pytest.raises(rp.ReproductionError):
            rp.world_values({"config": {"task": task}})


def test_default_label(tmp_path):
    assert rp.default_label(tmp_path / "cmaes-s0" / "run-00" / "champion.json") == "cmaes-s0"
    assert rp.default_label(tmp_path / "ga" / "run-02" / "best.json") == "ga/run-02"
    assert rp.default_label(tmp_path / "groups" / "g9.json") == "groups"


def main(argv: list[str]) -> int:
    return cli_main(["reproduce", *argv])


def test_the_levels_read_as_the_commands_read_them():
    assert jobs.parse_levels("18, 36", "A") == (18.0, 36.0)
    assert jobs.parse_levels("50,100", "iid") == (0.5, 1.0)
    assert jobs.parse_levels(None, "B") is None
    for text, test in (("0", "iid"), ("x", "A"), (",", "B")):
        with pytest.raises(ValueError):
            jobs.parse_levels(text, test)


def settings(out: Path, genotype: Path = GENOTYPE) -> rp.Reproduction:
    return rp.Reproduction(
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
    assert main([str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such genotype file" in err
    assert main([str(GENOTYPE), "--out", str(tmp_path / "o"), "--steps", "sound,fig"]) == 2
    assert "--steps" in capsys.readouterr().err
    noisy = tmp_path / "off.json"
    noisy.write_text(json.dumps({"genes": [0.5] * 84, "config": {"task": {"noise": False}}}))
    assert main([str(noisy), "--out", str(tmp_path / "o")]) == 2
    assert "noise = False" in capsys.readouterr().err
    # a step that needs an earlier one refuses to start without it
    assert main([str(GENOTYPE), "--out", str(tmp_path / "o"), "--steps", "trajectory"]) == 2
    assert "needs step postevaluate" in capsys.readouterr().err
    assert not (tmp_path / "o" / "trajectory").exists()
    # bad flags: one line naming the flag, and nothing written
    for flags, message in (
        (["--alphas", "18,x"], "--alphas: levels must be numbers"),
        (["--iid-levels", "0"], "--iid-levels: levels for iid are reductions"),
        (["--workers", "0"], "--workers must be >= 1, not 0"),
        (["--repeats", "many"], "--repeats must be an integer"),
        (["--label", " "], "--label must not be empty"),
    ):
        assert main([str(GENOTYPE), "--out", str(tmp_path / "p"), *flags]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("swarmjoco reproduce: error: ")
        assert message in err
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    assert main([str(GENOTYPE), "--out", str(not_a_folder)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert not (tmp_path / "p").exists() and not (tmp_path / "o").exists()


def test_pipeline_runs_resumes_and_logs_its_commands(tmp_path, capsys):
    genotype = tmp_path / "g9" / "best.json"
    genotype.parent.mkdir()
    shutil.copy(GENOTYPE, genotype)
    out = tmp_path / "repro"
    argv = [str(genotype), "--out", str(out), "--workers", "1", "--repeats", "1"]
    argv += ["--cycles", "30", "--steps", "postevaluate,trajectory"]
    assert main(argv) == 0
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
    assert main(argv) == 0
    assert (out / "commands.sh").read_text().splitlines() == lines
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.json")} == stamps
    # an interrupted step (one of two environments written) finishes the other only; its
    # command is in commands.sh once (run as a script, a second copy would find its outputs
    # there and refuse), and in the step's log each time it ran
    for p in (out / "trajectory").glob("trajectory_R.*"):
        p.unlink()
    assert main(argv) == 0
    assert (out / "trajectory" / "trajectory_R.json").exists()
    assert (out / "commands.sh").read_text().splitlines() == lines
    runs = [x for x in (out / "logs" / "trajectory.log").read_text().splitlines() if "--env R" in x]
    assert len(runs) == 2 and runs[0] == runs[1] == "$ " + lines[2]
    # a job that fails: its error in one line, naming the step and its log
    (out / "sound").write_text("not a folder")
    capsys.readouterr()
    assert main([*argv[:-1], "sound"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swarmjoco reproduce: error: step sound: ")
    assert f"see {out / 'logs' / 'sound.log'}" in err
    assert "error: " in (out / "logs" / "sound.log").read_text()


def test_a_rerun_with_other_settings_is_refused_then_forced(tmp_path, capsys):
    """--repeats 1, then --repeats 2 into the same folder: refused before any work, naming the
    difference; the first run's outputs are kept; --force remakes them with the new settings.
    --workers changes nothing in the outputs, so it is no difference."""
    out = tmp_path / "repro"
    base = [str(GENOTYPE), "--out", str(out), "--cycles", "30", "--steps", "postevaluate"]
    assert main([*base, "--workers", "1", "--repeats", "1"]) == 0
    record = json.loads((out / rp.SETTINGS_FILE).read_text())
    made = record["postevaluation/postevaluation.json"]["argv"]
    assert made[:2] == ["postevaluate", str(GENOTYPE)] and "--workers" not in made
    assert made[made.index("--repeats") + 1] == "1"
    capsys.readouterr()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert main([*base, "--workers", "2", "--repeats", "1"]) == 0  # the same: skipped
    assert "postevaluate: done before, skipped" in capsys.readouterr().out
    assert main([*base, "--workers", "1", "--repeats", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "made with other settings (--repeats 1 there, 2 here)" in err[0]
    assert err[0].endswith("; use another --out, the same settings, or --force to remake it")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    assert main([*base, "--workers", "1", "--repeats", "2", "--force"]) == 0
    post = json.loads((out / "postevaluation" / "postevaluation.json").read_text())
    assert post["genotypes"][0]["envs"]["L"]["trials"] == 24  # P1..P12 x 2
    made = json.loads((out / rp.SETTINGS_FILE).read_text())["postevaluation/postevaluation.json"]
    assert made["argv"][made["argv"].index("--repeats") + 1] == "2"


def test_difference_names_the_first_changed_flag():
    a = ["postevaluate", "g.json", "--out", "o", "--repeats", "1", "--cycles", "30"]
    assert rp.difference(a, [*a[:5], "2", *a[6:]]) == "--repeats 1 there, 2 here"
    assert rp.difference(a, [*a, "--team", "IR,AL"]) == "--team (absent) there, IR,AL here"
    assert rp.made_with([*a, "--workers", "4", "--quiet", "--force"]) == a


def test_every_job_has_the_command_line_and_record_key_of_the_command_it_stands_for(tmp_path):
    """commands.sh and settings.json of earlier reproductions stay valid: each job's command
    line and the output its settings are recorded under are those the steps always had."""
    s = settings(tmp_path)
    write_trials(tmp_path / "postevaluation" / "trials.csv", [(0, "L", 5, 0, "success")])
    for env, seed, start in (("L", 11, "P5"), ("R", 22, "P1")):
        path = tmp_path / "trajectory" / f"trajectory_{env}.json"
        path.parent.mkdir(exist_ok=True)
        path.write_text(json.dumps({"trial": {"seed": seed, "start": start}}))
    g, o = str(GENOTYPE), str(tmp_path)
    sizes = ["--workers", "1", "--repeats", "1", "--cycles", "30"]
    expected = {
        "postevaluation/postevaluation.json": ["postevaluate", g, "--out", f"{o}/postevaluation",
            "--label", "g", "--seed", "0", "--quiet", *sizes],
        "postevaluation-seed1/postevaluation.json": ["postevaluate", g, "--out",
            f"{o}/postevaluation-seed1", "--label", "g", "--seed", "1", "--quiet", *sizes],
        "trajectory/trajectory_L.csv": ["analyze", "trajectory", g, "--env", "L", "--out",
            f"{o}/trajectory", "--cycles", "30", "--attempts", "5"],
        "trajectory/trajectory_R.csv": ["analyze", "trajectory", g, "--env", "R", "--out",
            f"{o}/trajectory", "--cycles", "30", "--allow-failure"],
        "sound/sound_L_timeseries.csv": ["analyze", "sound", g, "--env", "L", "--out",
            f"{o}/sound", "--cycles", "30", "--attempts", "5"],
        "sound/sound_R_timeseries.csv": ["analyze", "sound", g, "--env", "R", "--out",
            f"{o}/sound", "--cycles", "30", "--allow-failure"],
        "disrupt/disrupt_A.json": ["analyze", "disrupt", g, "--test", "A", "--out",
            f"{o}/disrupt", "--quiet", *sizes, "--levels", "180"],
        "disrupt/disrupt_B.json": ["analyze", "disrupt", g, "--test", "B", "--out",
            f"{o}/disrupt", "--quiet", *sizes, "--levels", "180"],
        "disrupt/disrupt_iid.json": ["analyze", "disrupt", g, "--test", "iid", "--out",
            f"{o}/disrupt", "--quiet", *sizes, "--levels", "100"],
        "video/trial_L.mp4": ["render", g, "--env", "L", "--out", f"{o}/video/trial_L.mp4",
            "--mode", "postevaluation", "--cycles", "30", "--seed", "11", "--start", "P5",
            "--every", "2", "--fps", "20"],
        "video/trial_R.mp4": ["render", g, "--env", "R", "--out", f"{o}/video/trial_R.mp4",
            "--mode", "postevaluation", "--cycles", "30", "--seed", "22", "--start", "P1",
            "--every", "2", "--fps", "20"],
        "video/trial_L.mcap": ["record", g, "--env", "L", "--out", f"{o}/video/trial_L.mcap",
            "--mode", "postevaluation", "--cycles", "30", "--seed", "11", "--start", "P5"],
        "video/trial_R.mcap": ["record", g, "--env", "R", "--out", f"{o}/video/trial_R.mcap",
            "--mode", "postevaluation", "--cycles", "30", "--seed", "22", "--start", "P1"],
    }  # fmt: skip
    made = {rp._key(job, tmp_path): job.argv for st in rp.steps(s) for job in st.commands()}
    assert made == expected
    four = tk.postevaluation_config(team="IR,IR,IR,AL")
    job = jobs.Postevaluate(g, "o", "g", four)
    assert job.argv[-2:] == ["--team", "IR,IR,IR,AL"]


def test_the_script_is_the_command_under_its_own_name(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).parents[1] / "scripts" / "reproduce.py"
    out = tmp_path / "o"
    proc = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "none.json"), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"reproduce.py: error: {tmp_path / 'none.json'}: no such genotype file\n"
    assert not out.exists()


@pytest.mark.slow
def test_every_step_runs_in_process_and_commands_sh_remakes_its_outputs(tmp_path, capsys):
    """All seven steps at the smallest sizes; every job's log has its command line and report;
    a rerun does nothing; and a line of commands.sh, run as a command, writes the same bytes
    as the job did (the logged commands are the equivalent ones)."""
    from swarmjoco import rendering

    chosen = list(rp.STEPS)
    if rendering.gl_backend() is None:  # no OpenGL here: everything but the video
        chosen.remove("video")
    out = tmp_path / "repro"
    argv = [str(GENOTYPE), "--out", str(out), "--workers", "1", "--repeats", "1"]
    argv += ["--cycles", "30", "--alphas", "180", "--iid-levels", "100"]
    assert main([*argv, "--steps", ",".join(chosen)]) == 0
    said = capsys.readouterr().out.splitlines()
    assert [x.split(":")[0] for x in said] == chosen
    lines = (out / "commands.sh").read_text().splitlines()
    per_step = {"postevaluate": 1, "reseed": 1, "trajectory": 2, "sound": 2, "disrupt": 3}
    per_step |= {"video": 2, "mcap": 2}
    assert len(lines) == sum(per_step[s] for s in chosen)
    for step in chosen:
        log = (out / "logs" / f"{step}.log").read_text().splitlines()
        runs = [x for x in log if x.startswith("$ swarmjoco ")]
        assert len(runs) == per_step[step] and all(x[2:] in lines for x in runs)
        assert sum(x.startswith("wrote ") for x in log) == per_step[step]
    record = json.loads((out / rp.SETTINGS_FILE).read_text())
    assert len(record) == len(lines)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert main([*argv, "--steps", ",".join(chosen)]) == 0
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    # commands.sh's lines are commands that remake the same files
    import shlex

    for kind, name in (("analyze trajectory", "trajectory/trajectory_L.json"),
                       ("record", "video/trial_L.mcap")):  # fmt: skip
        (line,) = [x for x in lines if x.startswith(f"swarmjoco {kind} ") and "--env L" in x]
        before = (out / name).read_bytes()
        assert cli_main([*shlex.split(line)[1:], "--force"]) == 0
        assert (out / name).read_bytes() == before


def test_other_settings_are_refused_naming_the_parameters_in_the_library(tmp_path):
    """The library names `out` and `force`; `swarmjoco reproduce` says --out and --force."""
    out = tmp_path / "repro"
    cmd = jobs.Postevaluate("g.json", str(out / "postevaluation"), None, spec=RunSpec(repeats=2))
    old = jobs.Postevaluate("g.json", str(out / "postevaluation"), None, spec=RunSpec(repeats=1))
    made = {"argv": rp.made_with(old.argv), "inputs": None}
    record = {"postevaluation/postevaluation.json": made}
    with pytest.raises(rp.ReproductionError) as exc:
        rp.refuse_other_settings("postevaluate", [cmd], record, out)
    assert str(exc.value).endswith(
        "(--repeats 1 there, 2 here); use another out, the same settings, or force=True to "
        "remake it"
    )
    assert error_line(exc.value).endswith(
        "; use another --out, the same settings, or --force to remake it"
    )

"""Plans of evolution runs (`swarmjoco study`, scripts/study.py, the campaign): checks, resume in
worker processes, the deadline, the goal rule."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmjoco import evolution as evo
from swarmjoco import plan as pl
from swarmjoco import task as tk
from swarmjoco.cli import main as cli_main
from swarmjoco.controllers import ctrnn

TINY = """
[defaults]
workers = 1
population = 6
validation_interval = 0
[defaults.task]
cycles = 30
"""


@pytest.fixture(autouse=True)
def quick_polls(monkeypatch):
    monkeypatch.setattr(pl, "POLL", 0.2)


def write_plan(tmp_path, runs: str) -> str:
    path = tmp_path / "plan.toml"
    path.write_text(TINY + runs)
    return path


@pytest.mark.parametrize(
    "runs, message",
    [
        ("[[run]]\ncpu_hours = 1\n", "needs a name"),
        ("[[run]]\nname = 'a'\n", "cpu_hours > 0"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\ngoal = 1.5\n", "goal"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\npopulaton = 3\n", "unknown key 'populaton'"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\nalgorithm = 'pso'\n", "algorithm"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\n[[run]]\nname = 'a'\ncpu_hours = 1\n", "share"),
        ("", r"no \[\[run\]\]"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\npostevaluate_at = 0.8\n", r"\(0, goal\] with a"),
        ("[[run]]\nname = 'a'\ncpu_hours = 1\ngoal = 0.9\npostevaluate_at = 0.95\n", "goal]"),
    ],
)
def test_bad_plans_are_refused_before_any_work(tmp_path, runs, message):
    with pytest.raises(evo.EvolutionError, match=message) as err:
        pl.read_plan(write_plan(tmp_path, runs))
    assert "\n" not in str(err.value)
    assert not (tmp_path / "a").exists()


@pytest.mark.slow
def test_runs_stop_at_the_deadline_and_resume_until_their_budget(tmp_path):
    path = write_plan(
        tmp_path,
        "[[run]]\nname = 'a'\ncpu_hours = 0.0003\n"
        "[[run]]\nname = 'b'\ncpu_hours = 0.0003\nalgorithm = 'openai-es'\n",
    )
    said = []
    runs = pl.read_plan(path)
    for _ in range(10):  # ~5 s each: stopped part-way (a loaded machine may need a few)
        pl.run_plan(path, hours=0.0015, jobs=2, echo=said.append)
        if all(0 < r.spent() for r in runs):
            break
    assert all(0 < r.spent() for r in runs)
    assert (tmp_path / "a" / "config.toml").read_text() == pl.config_toml(runs[0].config)
    for _ in range(20):
        if all(r.complete() for r in pl.run_plan(path, hours=0.01, jobs=2, echo=said.append)):
            break
    assert all(r.spent() >= r.cpu_seconds for r in runs)
    # a complete plan starts nothing
    said.clear()
    pl.run_plan(path, hours=0.01, jobs=2, echo=said.append)
    assert said == []


@pytest.mark.slow
def test_champion_at_the_goal_is_postevaluated_and_evolution_resumes(tmp_path):
    path = write_plan(
        tmp_path,
        "[[run]]\nname = 'a'\ncpu_hours = 0.002\ngoal = 0.9\npostevaluation_repeats = 1\n"
        "postevaluation_cycles = 20\n",
    )
    run = pl.read_plan(path)[0]
    # 3.6 s of wall time cannot spend a budget of 7.2 CPU-s on one worker: stopped part-way
    # (on a loaded machine the first 3.6 s may not finish a generation: then again)
    for _ in range(10):
        pl.run_plan(path, hours=0.001, jobs=1, echo=lambda m: None)
        if run.spent() > 0:
            break
    assert run.spent() > 0 and not run.complete()
    # a champion that validated at 100% in both (as if): it is due for postevaluation
    champion = {"generation": 1, "cpu_seconds": 1.0, "validation": {"success": {"L": 1, "R": 1}}}
    ctrnn.save_genotype(run.run_dir / "champion.json", np.full(84, 0.5), **champion)
    assert run.champion_due()["generation"] == 1
    said = []
    pl.run_plan(path, hours=0.05, jobs=1, echo=said.append)  # returns once the budget is spent
    report = run.postevaluation_dir(champion) / "postevaluation.json"
    assert report.exists() and any("postevaluating" in m for m in said)
    # the champion's genotype is kept beside its postevaluation, which was made from the copy
    kept = run.postevaluation_dir(champion) / pl.KEPT_GENOTYPE
    genes, meta = ctrnn.load_genotype(kept)
    assert np.all(genes == 0.5) and meta["generation"] == 1
    assert json.loads(report.read_text())["genotypes"][0]["source"] == str(kept)
    # all-0.5 genes do not reach the light in 20 cycles: no goal, evolution went on to its budget
    assert not (tmp_path / "a" / pl.GOAL).exists() and run.spent() >= run.cpu_seconds
    assert run.champion_due() is None  # not postevaluated twice


def test_a_champion_is_kept_once_and_only_if_it_is_the_one_postevaluated(tmp_path):
    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\ngoal = 0.9\n")
    run = pl.read_plan(path)[0]
    ctrnn.save_genotype(run.run_dir / "champion.json", np.full(84, 0.25), generation=5)
    with pytest.raises(evo.EvolutionError, match="the champion of generation 5, not 4"):
        pl.keep_champion(run, {"generation": 4})
    assert not (tmp_path / "a" / "postevaluation").exists()
    kept = pl.keep_champion(run, {"generation": 5})
    assert kept == tmp_path / "a" / "postevaluation" / "gen-00005" / "genotype.json"
    first = kept.read_bytes()
    ctrnn.save_genotype(run.run_dir / "champion.json", np.full(84, 0.75), generation=9)
    assert pl.keep_champion(run, {"generation": 5}).read_bytes() == first  # kept, not replaced


@pytest.mark.parametrize("rates, reached", [((0.95, 0.92), True), ((0.95, 0.85), False)])
def test_goal_needs_the_goal_in_both_environments(tmp_path, rates, reached):
    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\ngoal = 0.9\n")
    run = pl.read_plan(path)[0]
    champion = {"generation": 7, "cpu_seconds": 3600.0}
    out = run.postevaluation_dir(champion)
    out.mkdir(parents=True)
    envs = {e: {"success_rate": r} for e, r in zip("LR", rates, strict=True)}
    (out / "postevaluation.json").write_text(json.dumps({"genotypes": [{"envs": envs}]}))
    assert pl.judge(run, champion) is reached
    assert run.complete() is reached
    if reached:
        goal = json.loads((tmp_path / "a" / pl.GOAL).read_text())
        assert goal["success_rate"] == {"L": 0.95, "R": 0.92} and goal["generation"] == 7


@pytest.mark.parametrize("at, validated, due", [(None, 0.85, False), (None, 0.9, True),
                                                (0.8, 0.85, True), (0.8, 0.79, False)])  # fmt: skip
def test_a_champion_is_due_at_postevaluate_at_in_both_environments(tmp_path, at, validated, due):
    """goal 0.9: by default a champion validated at 0.9 in both is postevaluated; with
    postevaluate_at = 0.8, one at 0.85 is too (its worse environment decides)."""
    extra = "" if at is None else f"postevaluate_at = {at}\n"
    path = write_plan(tmp_path, f"[[run]]\nname = 'a'\ncpu_hours = 1\ngoal = 0.9\n{extra}")
    run = pl.read_plan(path)[0]
    validation = {"success": {"L": 0.99, "R": validated}}
    (run.run_dir).mkdir(parents=True)
    ctrnn.save_genotype(run.run_dir / "champion.json", np.full(84, 0.5), generation=3,
                      cpu_seconds=1.0, validation=validation)  # fmt: skip
    assert (run.champion_due() is not None) is due


def files_in(folder) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--hours", "1", "--jobs", "0"], "--jobs must be >= 1, not 0"),
        (["--hours", "0"], "--hours must be > 0"),
        (["--hours", "soon"], "--hours must be a number"),
        ([], "--hours is required"),
        (["--hours", "1", "--job", "2"], "unrecognized arguments: --job 2"),
    ],
)
def test_study_refuses_a_bad_flag_with_one_line(tmp_path, capsys, flags, message):
    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n")
    before = files_in(tmp_path)
    try:
        code = cli_main(["study", "--plan", str(path), *flags])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err
    assert files_in(tmp_path) == before


def test_study_refuses_a_bad_plan_with_one_line_before_any_work(tmp_path, capsys):
    assert cli_main(["study", "--plan", str(tmp_path / "none.toml"), "--hours", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("swarmjoco study: error: ") and "no such plan file" in err
    assert "\n" not in err
    # the scripts are the same command under their own name, with their own default plan
    from swarmjoco.commands.study import script

    assert script(["--hours", "1"], str(tmp_path / "default.toml"), "d", "study.py") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("study.py: error: ") and "default.toml: no such plan file" in err
    # a run folder that holds a run with other parameters: refused before anything starts
    path = write_plan(
        tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n[[run]]\nname = 'b'\ncpu_hours = 1\n"
    )
    other = evo.build_settings(None, {"population": 4, "generations": 1, "workers": 1})
    evo.evolve(tmp_path / "b", other, progress=False)
    before = files_in(tmp_path)
    assert cli_main(["study", "--plan", str(path), "--hours", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "run 'b'" in err and "other parameters" in err and "population" in err
    assert "\n" not in err
    assert files_in(tmp_path) == before and not (tmp_path / "a").exists()


def test_dry_run_lists_the_runs_and_writes_nothing(tmp_path, capsys):
    path = write_plan(
        tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n[[run]]\nname = 'b'\ncpu_hours = 0.5\n"
    )
    before = files_in(tmp_path)
    assert cli_main(["study", "--plan", str(path), "--dry-run"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "a: 0.00 of 1.00 CPU-h",
        "b: 0.00 of 0.50 CPU-h",
    ]
    assert files_in(tmp_path) == before
    # a run with a champion: its validated success (12 and 9 of 48 trials) in the line
    champion = {"generation": 12, "validation": {"success": {"L": 12 / 48, "R": 9 / 48}}}
    ctrnn.save_genotype(tmp_path / "a" / "run-00" / "champion.json", np.full(84, 0.5), **champion)
    assert pl.status(pl.read_plan(path))[0] == (
        "a: 0.00 of 1.00 CPU-h, champion of generation 12 validated at 25.0% / 18.8%"
    )


def stripped(path) -> list[dict]:
    """A run's log without the fields that depend on when and where it ran."""
    return [
        {k: v for k, v in rec.items() if k not in evo.TIMING_KEYS} for rec in evo.read_log(path)
    ]


@pytest.mark.slow
def test_a_stopped_and_resumed_plan_evolves_as_an_uninterrupted_one(tmp_path):
    """The deadline stops a run part-way with its completed generations checkpointed; sittings
    after it give the same generations, number for number, as one long sitting."""
    runs = "[[run]]\nname = 'a'\ncpu_hours = {}\nalgorithm = 'cmaes'\nseed = 4\n"
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    for d in (whole, parts):
        d.mkdir()
    # the budget is no part of a run's identity: the stopped run's (10.8 CPU-s) is more than
    # its ~9 s first sitting can spend on one worker, and the whole run's twice that, so it has
    # generations beyond all of the other's, however fast this machine spends CPU time
    pl.run_plan(write_plan(whole, runs.format(0.006)), hours=0.05, jobs=1, echo=lambda m: None)
    path = write_plan(parts, runs.format(0.003))
    said = []
    pl.run_plan(path, hours=0.0025, jobs=1, echo=said.append)  # ~9 s, stopped part-way
    run = pl.read_plan(path)[0]
    state = evo.load_checkpoint(run.run_dir / evo.CHECKPOINT)
    assert 0 < state.generation and not run.complete()
    assert len(evo.read_log(run.run_dir / evo.LOG)) >= state.generation
    assert any("stopped at" in m and "resumes next time" in m for m in said)
    for _ in range(10):
        if pl.run_plan(path, hours=0.05, jobs=1, echo=lambda m: None)[0].complete():
            break
    a, b = stripped(whole / "a" / "run-00" / evo.LOG), stripped(run.run_dir / evo.LOG)
    n = min(len(a), len(b))
    assert n >= state.generation + 1 and a[:n] == b[:n]
    log = (parts / "a" / "evolve.log").read_text()
    assert "interrupted; every completed generation is saved" in log
    assert f"swarmjoco evolve --out {parts / 'a'} --config {parts / 'a' / 'config.toml'}" in log
    best = json.loads((run.run_dir / evo.BEST).read_text())
    assert best["command"] == pl.evolve_job(run).command


def test_a_background_runner_stops_its_runs_on_sigterm(tmp_path):
    """`nohup python scripts/study.py ... &` ignores SIGINT; the runner and its runs must still
    stop cleanly (SIGTERM to the runner; the runs get SIGINT at their default action)."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n")
    script = Path(__file__).parents[1] / "scripts" / "study.py"

    def ignore_sigint():  # what a shell does to a background job
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    runner = subprocess.Popen(
        [sys.executable, str(script), "--plan", str(path), "--hours", "1", "--jobs", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=ignore_sigint,
    )
    ckpt = tmp_path / "a" / "run-00" / evo.CHECKPOINT
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (ckpt.exists() and pl.read_plan(path)[0].spent()):
        time.sleep(0.2)
    assert ckpt.exists()
    t0 = time.monotonic()
    runner.send_signal(signal.SIGTERM)
    _, err = runner.communicate(timeout=60)
    assert runner.returncode == 130 and "resume" in err.decode()
    assert time.monotonic() - t0 < 30  # the run stopped on SIGINT, not after the grace period
    log = (tmp_path / "a" / "evolve.log").read_text()
    assert "interrupted" in log  # evolve saw its SIGINT (KeyboardInterrupt), not a kill
    assert pl.read_plan(path)[0].spent() > 0  # the checkpoint survived and resumes
    assert not holders(tmp_path / "a" / "evolve.log")  # no worker (nor its pool) is left


def holders(path) -> list[str]:
    """The processes that hold `path` open (a worker writes its output there)."""
    import os

    found = []
    for pid in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(f"/proc/{pid}/fd/{fd}") == str(path):
                    found.append(pid)
            except OSError:
                pass
    return found


def test_a_worker_reports_a_library_error_as_one_line(tmp_path):
    """A job that fails in its worker process: exit status 2, its error in the run's log and
    back in the runner, which names the run in one line."""
    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n")
    run = pl.read_plan(path)[0]
    run.directory.mkdir()
    log = run.directory / "evolve.log"
    missing = tmp_path / "none.json"
    worker = pl.Worker(pl.Postevaluate(str(missing), str(tmp_path / "pe"), "x"), log)
    worker.process.join(120)
    assert worker.poll() == 2
    err = pl._failed("postevaluation", run, worker)
    assert str(err) == (
        f"a: postevaluation failed ({missing}: no such file); see {run.directory}/evolve.log"
    )
    assert log.read_text() == f"swarmjoco postevaluate: error: {missing}: no such file\n"
    assert not (tmp_path / "pe").exists()


def test_a_worker_says_the_parameters_of_its_error_as_the_command_flags(tmp_path):
    """The library's error names `out` and `force`; the worker's log and the runner's line say
    them as `swarmjoco postevaluate` does (--out, --force)."""
    path = write_plan(tmp_path, "[[run]]\nname = 'a'\ncpu_hours = 1\n")
    run = pl.read_plan(path)[0]
    run.directory.mkdir()
    log = run.directory / "evolve.log"
    genotype = tmp_path / "g.json"
    genotype.write_text(json.dumps({"genes": [0.5] * 84}))
    out = tmp_path / "pe"
    out.mkdir()
    (out / "table1.md").write_text("kept")
    worker = pl.Worker(pl.Postevaluate(str(genotype), str(out), "g"), log)
    worker.process.join(120)
    assert worker.poll() == 2
    said = (
        f"--out {out} already holds table1.md: pass --force to replace it, or choose another --out"
    )
    assert str(pl._failed("postevaluation", run, worker)) == (
        f"a: postevaluation failed ({said}); see {run.directory}/evolve.log"
    )
    assert log.read_text() == f"swarmjoco postevaluate: error: {said}\n"
    assert (out / "table1.md").read_text() == "kept"


def test_a_champion_is_postevaluated_in_its_runs_team_and_hardware(tmp_path):
    path = write_plan(
        tmp_path,
        "[[run]]\nname = 'paper'\ncpu_hours = 1\n"
        "[[run]]\nname = 'four'\ncpu_hours = 1\n[run.task]\nteam = 'IR,IR,IR,AL'\n"
        "mic_angles = [90, -90]\n",
    )
    paper, four = pl.read_plan(path)
    champion = {"generation": 7}
    assert pl.champion_postevaluation(paper, champion, 1).task == tk.postevaluation_config()
    job = pl.champion_postevaluation(four, champion, 2)
    assert job.task == tk.postevaluation_config(team="IR,IR,IR,AL", mic_angles=(90, -90))
    assert (job.spec.repeats, job.task.cycles, job.spec.workers) == (100, 10_000, 2)
    assert job.out == str(tmp_path / "four" / "postevaluation" / "gen-00007")

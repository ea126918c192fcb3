"""Plans of evolution runs (scripts/study.py, the campaign): checks, resume, the goal rule."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmjoco import controller as ctl
from swarmjoco import evolution as evo
from swarmjoco.evolution import plan as pl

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
    ],
)
def test_bad_plans_are_refused_before_any_work(tmp_path, runs, message):
    with pytest.raises(evo.EvolutionError, match=message) as err:
        pl.read_plan(write_plan(tmp_path, runs))
    assert "\n" not in str(err.value)
    assert not (tmp_path / "a").exists()


def test_runs_stop_at_the_deadline_and_resume_until_their_budget(tmp_path):
    path = write_plan(
        tmp_path,
        "[[run]]\nname = 'a'\ncpu_hours = 0.0003\n"
        "[[run]]\nname = 'b'\ncpu_hours = 0.0003\nalgorithm = 'openai-es'\n",
    )
    said = []
    pl.run_plan(path, hours=0.0015, jobs=2, echo=said.append)  # ~5 s: stopped part-way
    runs = pl.read_plan(path)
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


def test_champion_at_the_goal_is_postevaluated_and_evolution_resumes(tmp_path):
    path = write_plan(
        tmp_path,
        "[[run]]\nname = 'a'\ncpu_hours = 0.0003\ngoal = 0.9\npostevaluation_repeats = 1\n"
        "postevaluation_cycles = 20\n",
    )
    run = pl.read_plan(path)[0]
    pl.run_plan(path, hours=0.001, jobs=1, echo=lambda m: None)
    assert run.spent() > 0 and not run.complete()
    # a champion that validated at 100% in both (as if): it is due for postevaluation
    champion = {"generation": 1, "cpu_seconds": 1.0, "validation": {"success": {"L": 1, "R": 1}}}
    ctl.save_genotype(run.run_dir / "champion.json", np.full(84, 0.5), **champion)
    assert run.champion_due()["generation"] == 1
    said = []
    pl.run_plan(path, hours=0.01, jobs=1, echo=said.append)
    report = run.postevaluation_dir(champion) / "postevaluation.json"
    assert report.exists() and any("postevaluating" in m for m in said)
    # all-0.5 genes do not reach the light in 20 cycles: no goal, evolution went on to its budget
    assert not (tmp_path / "a" / pl.GOAL).exists() and run.spent() >= run.cpu_seconds
    assert run.champion_due() is None  # not postevaluated twice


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


def test_plan_command_line_refuses_bad_input_with_one_line(tmp_path, capsys):
    assert pl.main(["--plan", str(tmp_path / "none.toml"), "--hours", "1"], "x", "d") == 2
    err = capsys.readouterr().err.strip()
    assert "no such plan file" in err and "\n" not in err
    with pytest.raises(SystemExit) as exc:
        pl.main(["--hours", "0"], "x", "d")
    assert exc.value.code == 2


def test_a_background_runner_stops_its_runs_on_sigterm(tmp_path):
    """`nohup python scripts/study.py ... &` ignores SIGINT; the runner and its runs must still
    stop cleanly (SIGTERM to the runner; the runs get SIGINT at their default action)."""
    import os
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
    assert not any(
        f"--out {tmp_path / 'a'}" in open(f"/proc/{p}/cmdline").read().replace("\0", " ")
        for p in os.listdir("/proc")
        if p.isdigit() and os.path.exists(f"/proc/{p}/cmdline")
    )

"""The reproduction of a plan's groups (swarmjoco/plan_reproduction.py, `swarmjoco reproduce
PLAN.toml`): every run's champion, Fig. 4 and Fig. 6 of all, the full set for the best."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_compare import fake_run
from test_postevaluation import random_genes, spinner_genes

from swarmjoco import plan_reproduction as pr
from swarmjoco import reproduction as rp
from swarmjoco.cli import main as cli_main
from swarmjoco.controllers import ctrnn

PLAN = """
[defaults]
workers = 1
population = 6
cpu_hours = 1
[defaults.task]
cycles = 30
[[run]]
name = "a"
[[run]]
name = "b"
seed = 1
[[run]]
name = "never-started"
seed = 2
"""


def champion(run_dir: Path, genes: np.ndarray, generation: int) -> None:
    validation = {"success": {"L": 0.5, "R": 0.5}}
    ctrnn.save_genotype(
        run_dir / "champion.json", genes, generation=generation, validation=validation
    )


@pytest.fixture
def plan(tmp_path) -> Path:
    path = tmp_path / "plan.toml"
    path.write_text(PLAN)
    for name, genes in (("a", spinner_genes()), ("b", random_genes())):
        run = fake_run(tmp_path / name, "ga", [0.1, 0.2, 0.3], {2: (0.5, 0.5)})
        champion(run, genes, 2)
    return path


def main(argv: list[str]) -> int:
    return cli_main(["reproduce", *argv])


def files_in(folder: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def write_report(folder: Path, rates: dict[str, float]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    envs = {e: {"success_rate": r} for e, r in rates.items()}
    (folder / "postevaluation.json").write_text(json.dumps({"genotypes": [{"envs": envs}]}))


def test_the_best_group_is_the_best_in_its_worse_environment(tmp_path):
    rates = {"x": (0.95, 0.70), "y": (0.80, 0.90), "z": (0.85, 0.80), "w": (0.10, 0.0)}
    groups = []
    for name, (left, right) in rates.items():
        g = pr.Group(name, 1, tmp_path / name, b"")
        write_report(g.postevaluation, {"L": left, "R": right})
        groups.append(g)
    # worse environments 0.70, 0.80, 0.80, 0.0: y and z tie there; y's better one is better
    assert pr.best_group(groups).run == "y"
    assert pr.best_group([groups[2], groups[1]]).run == "y"
    assert pr.best_group(groups[2:]).run == "z"
    assert pr.best_group([groups[3]]).run == "w"
    twin = pr.Group("twin", 1, tmp_path / "twin", b"")
    write_report(twin.postevaluation, {"L": 0.85, "R": 0.80})
    assert pr.best_group([groups[2], twin]).run == "z"  # a full tie: the plan's first


def test_a_runs_group_is_the_best_it_has_had_the_latest_on_a_tie(tmp_path):
    def group(generation: int, left: float, right: float) -> pr.Group:
        g = pr.Group("run", generation, tmp_path / f"gen-{generation:05d}", b"")
        write_report(g.postevaluation, {"L": left, "R": right})
        return g

    # the campaign's arm: generation 65 validated above 44 but postevaluated below it
    g44, g65 = group(44, 0.715, 0.701), group(65, 0.662, 0.672)
    assert pr.run_group([g44, g65]) == g44
    g80 = group(80, 0.701, 0.715)  # the same worse and better environments as 44
    assert pr.run_group([g44, g65, g80]) == g80
    assert pr.run_group([g65]) == g65


def test_a_plans_groups_are_reproduced_and_a_new_champion_gets_its_own_folder(
    tmp_path, plan, capsys
):
    out = tmp_path / "repro"
    argv = [str(plan), "--out", str(out), "--workers", "1", "--repeats", "1", "--cycles", "30"]
    argv += ["--steps", "postevaluate,trajectory"]
    assert main(argv) == 0
    said = capsys.readouterr().out.splitlines()
    assert said[0] == "never-started: no champion yet, left out"
    a, b = out / "a" / "gen-00002", out / "b" / "gen-00002"
    # each group's genotype is its run's champion, copied byte for byte
    assert (a / "genotype.json").read_bytes() == (tmp_path / "a/run-00/champion.json").read_bytes()
    for g in (a, b):
        report = json.loads((g / "postevaluation" / "postevaluation.json").read_text())
        assert report["genotypes"][0]["envs"]["L"]["trials"] == 12  # P1..P12 x 1
    fig6 = json.loads((out / "fig6" / "postevaluation.json").read_text())
    assert [x["label"] for x in fig6["genotypes"]] == ["a gen 2", "b gen 2"]
    assert {p.name for p in (out / "curves").iterdir()} >= {"fig4.png", "compare.md"}
    best = json.loads((out / pr.BEST_FILE).read_text())
    # neither reaches the light in 30 cycles: a tie at 0%, the plan's first run is the best
    assert best["best"] == "a gen 2" and (a / "trajectory" / "trajectory_L.json").exists()
    assert not (b / "trajectory").exists()  # the others get their postevaluation only
    lines = (out / "commands.sh").read_text().splitlines()
    assert lines[0].startswith("swarmjoco compare ") and lines[1].startswith(
        "swarmjoco postevaluate --combine "
    )
    # the same again: every step done before, skipped, nothing written but best.json
    stamps = {p: t for p, t in files_in(out).items() if p.name != pr.BEST_FILE}
    assert main(argv) == 0
    said = capsys.readouterr().out.splitlines()
    assert sum("done before, skipped" in x for x in said) == 5, said
    assert {p: t for p, t in files_in(out).items() if p.name != pr.BEST_FILE} == stamps
    # other settings: refused before any work, naming the group and the difference
    assert main([*argv[:-2], "--repeats", "2", "--steps", "postevaluate,trajectory"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{a}: step postevaluate:" in err
    assert "(--repeats 1 there, 2 here)" in err
    assert {p: t for p, t in files_in(out).items() if p.name != pr.BEST_FILE} == stamps
    # --force with trajectory only: the best group's trajectory is remade, no postevaluation
    assert main([*argv[:-2], "--steps", "trajectory", "--force"]) == 0
    said = capsys.readouterr().out
    assert "a gen 2 (best): trajectory: 2 command(s)" in said
    assert "a gen 2: postevaluate: done before, skipped" in said
    # run b goes on and finds a new champion: its own folder; the summaries are redone
    champion(tmp_path / "b" / "run-00", spinner_genes(), 7)
    with open(tmp_path / "b" / "run-00" / "evolution.jsonl", "a") as f:
        f.write(json.dumps({"generation": 3, "best": 3.0, "mean": 1.0, "cpu_seconds": 1.0}))
        f.write("\n")
    # a refused call makes no folder for it either
    assert main([*argv[:-2], "--repeats", "2", "--steps", "postevaluate,trajectory"]) == 2
    assert "(--repeats 1 there, 2 here)" in capsys.readouterr().err
    assert not (out / "b" / "gen-00007").exists()
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "b gen 7: postevaluate: 1 command(s)" in said
    assert "curves: 1 command(s)" in said and "redone: its outputs were made from another " in said
    assert "fig6: 1 command(s)" in said
    fig6 = json.loads((out / "fig6" / "postevaluation.json").read_text())
    # both b's groups at 0% in 30 cycles: the tie goes to the latest, the run's champion now
    assert [x["label"] for x in fig6["genotypes"]] == ["a gen 2", "b gen 7"]
    assert (b / "postevaluation" / "postevaluation.json").exists()  # the old group is kept
    best = json.loads((out / pr.BEST_FILE).read_text())
    assert best["runs"]["b"] == {"group": "b gen 7", "champion": "b gen 7"}
    assert [(x["label"], x["runs_group"]) for x in best["groups"]] == [
        ("a gen 2", True),
        ("b gen 2", False),
        ("b gen 7", True),
    ]
    # had b's old group done better (its report says 1 of 12 in Env. L), it stays b's group:
    # in Fig. 6, and as the best group of all (a is at 0%)
    report_file = b / "postevaluation" / "postevaluation.json"
    report = json.loads(report_file.read_text())
    report["genotypes"][0]["envs"]["L"]["success_rate"] = 1 / 12
    report["genotypes"][0]["envs"]["R"]["success_rate"] = 1 / 12
    report_file.write_text(json.dumps(report))
    assert main([*argv[:-2], "--steps", "postevaluate"]) == 0
    said = capsys.readouterr().out
    assert "b: its group is b gen 2, postevaluated above b gen 7" in said
    assert "best group: b gen 2 (Env. L 8.3%, Env. R 8.3%)" in said
    fig6 = json.loads((out / "fig6" / "postevaluation.json").read_text())
    assert [x["label"] for x in fig6["genotypes"]] == ["a gen 2", "b gen 2"]
    assert json.loads((out / pr.BEST_FILE).read_text())["runs"]["b"]["group"] == "b gen 2"


def test_a_champion_the_campaign_kept_becomes_a_group(tmp_path, plan, capsys):
    """Run a's champion of generation 1 came and went between two reproductions; the campaign
    kept it beside its postevaluation (which says 50% in both), so it is a's group."""
    kept = tmp_path / "a" / "postevaluation" / "gen-00001"
    ctrnn.save_genotype(kept / "genotype.json", random_genes(), generation=1)
    write_report(kept, {"L": 0.5, "R": 0.5})
    worse = tmp_path / "a" / "postevaluation" / "gen-00000"
    ctrnn.save_genotype(worse / "genotype.json", random_genes(), generation=0)
    write_report(worse, {"L": 0.4, "R": 0.9})
    out = tmp_path / "repro"
    argv = [str(plan), "--out", str(out), "--workers", "1", "--repeats", "1", "--cycles", "30"]
    assert main([*argv, "--steps", "postevaluate"]) == 0
    group = out / "a" / "gen-00001"
    assert (group / "genotype.json").read_bytes() == (kept / "genotype.json").read_bytes()
    assert not (out / "a" / "gen-00000").exists()  # the campaign's best only
    best = json.loads((out / pr.BEST_FILE).read_text())
    # its postevaluation here (12 trials of 30 cycles) is 0% like a's champion's: a tie,
    # so the latest, generation 2, stays a's group
    assert [x["label"] for x in best["groups"]] == ["a gen 1", "a gen 2", "b gen 2"]
    assert best["runs"]["a"] == {"group": "a gen 2", "champion": "a gen 2"}


def test_a_folder_from_another_run_is_refused(tmp_path, plan, capsys):
    out = tmp_path / "repro"
    argv = [str(plan), "--out", str(out), "--workers", "1", "--repeats", "1", "--cycles", "30"]
    stray = out / "a" / "gen-00001" / "genotype.json"
    stray.parent.mkdir(parents=True)
    stray.write_text(json.dumps({"genes": [0.5] * 84, "fingerprint": "0123456789abcdef"}))
    assert main([*argv, "--steps", "postevaluate"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{stray.parent}: a group of another run" in err
    assert "(fingerprint 0123456789abcdef, the run's champion None)" in err
    assert sorted(p.name for p in out.rglob("*")) == ["a", "gen-00001", "genotype.json"]


def test_a_plan_with_no_champion_is_one_line(tmp_path, capsys):
    path = tmp_path / "plan.toml"
    path.write_text(PLAN)
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no run has a champion yet" in err
    assert main([str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "none.toml: no such plan file" in capsys.readouterr().err
    assert main([str(path), "--out", str(tmp_path / "o"), "--label", "x"]) == 2
    assert "--label names one group" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_changed_genotype_file_is_refused_not_skipped(tmp_path, capsys):
    """A champion.json replaced since a reproduction was made from it: its outputs are not
    taken for those of the new genotype."""
    genotype = tmp_path / "champion.json"
    ctrnn.save_genotype(genotype, spinner_genes())
    out = tmp_path / "repro"
    argv = [str(genotype), "--out", str(out), "--workers", "1", "--repeats", "1"]
    argv += ["--cycles", "30", "--steps", "postevaluate"]
    assert main(argv) == 0
    record = json.loads((out / rp.SETTINGS_FILE).read_text())["postevaluation/postevaluation.json"]
    assert record["inputs"] == {str(genotype): rp.file_digest(genotype)}
    assert main(argv) == 0  # unchanged: skipped
    ctrnn.save_genotype(genotype, random_genes())
    stamps = files_in(out)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"made from another version of {genotype}" in err
    assert files_in(out) == stamps
    assert main([*argv, "--force"]) == 0


def test_a_record_from_before_inputs_were_kept_still_reads(tmp_path):
    out = tmp_path
    (out / rp.SETTINGS_FILE).write_text(json.dumps({"x/y.json": ["postevaluate", "g.json"]}))
    assert rp.read_settings(out) == {
        "x/y.json": {"argv": ["postevaluate", "g.json"], "inputs": None}
    }
    (out / rp.SETTINGS_FILE).write_text(json.dumps({"x/y.json": {"argv": "no"}}))
    with pytest.raises(rp.ReproductionError, match="not a settings record"):
        rp.read_settings(out)

"""The lean repository (docs/repository.md): the tracked results/ stay under 40 MB, the readers
take a finished run's gzip-compressed files as the plain ones, and scripts/lean_results.py
chooses what to drop and compress as the policy says."""

from __future__ import annotations

import gzip
import io
import json
import random
import runpy
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import evolution as evo
from swarmjoco import postevaluation as pe
from swarmjoco.evolution.checkpoint import GAState
from swarmjoco.io import open_stored_text, read_stored, stored

ROOT = Path(__file__).resolve().parents[1]
LEAN = runpy.run_path(str(ROOT / "scripts" / "lean_results.py"))  # its functions, not its main
LIMIT = 40_000_000  # bytes: docs/repository.md


def gzip_in_place(path: Path) -> Path:
    """Replace `path` by `path.gz`, as scripts/lean_results.py does."""
    gz = path.with_name(path.name + ".gz")
    gz.write_bytes(gzip.compress(path.read_bytes()))
    path.unlink()
    return gz


def test_the_tracked_results_are_under_40_mb():
    if shutil.which("git") is None:
        pytest.skip("no git here")
    done = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "-z", "--", "results"], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"{ROOT} is not a git checkout")
    paths = [ROOT / p for p in done.stdout.decode().split("\0") if p]
    present = [p for p in paths if p.is_file()]
    if not present:
        pytest.skip("no results/ checked out here")
    total = sum(p.stat().st_size for p in present)
    assert total < LIMIT, (
        f"results/ tracks {total / 1e6:.1f} MB, over {LIMIT / 1e6:.0f} MB: run "
        "`python scripts/lean_results.py --apply` (docs/repository.md)"
    )
    assert LEAN["TARGET"] == LIMIT


def test_a_gz_file_reads_as_the_plain_one_and_the_plain_one_comes_first(tmp_path):
    text = "genotype,env\n0,L\n1,R\n"
    plain = tmp_path / "plain" / "trials.csv"
    plain.parent.mkdir()
    plain.write_text(text)
    packed = tmp_path / "packed" / "trials.csv"
    packed.parent.mkdir()
    packed.with_name("trials.csv.gz").write_bytes(gzip.compress(text.encode()))
    assert stored(plain) == plain and stored(packed) == packed.with_name("trials.csv.gz")
    for path in (plain, packed):
        assert read_stored(path) == text.encode()
        with open_stored_text(path) as f:
            assert f.read() == text
    # beside each other, the plain file is the newer (a step redone): it is the one read
    plain.with_name("trials.csv.gz").write_bytes(gzip.compress(b"stale\n"))
    assert read_stored(plain) == text.encode()
    missing = tmp_path / "none" / "trials.csv"
    assert stored(missing) is None
    with pytest.raises(FileNotFoundError, match="none/trials.csv"):
        read_stored(missing)
    with pytest.raises(FileNotFoundError, match="none/trials.csv"):
        open_stored_text(missing)


def test_read_log_takes_evolution_jsonl_gz(tmp_path):
    lines = [{"generation": 0, "best": 1.5}, {"generation": 1, "best": 2.25}]
    data = "".join(json.dumps(d) + "\n" for d in lines) + '{"generation": 2, "be'  # torn
    for name in ("plain", "packed"):
        (tmp_path / name).mkdir()
        (tmp_path / name / evo.LOG).write_text(data)
    gzip_in_place(tmp_path / "packed" / evo.LOG)
    for name in ("plain", "packed"):
        assert evo.read_log(tmp_path / name / evo.LOG) == lines


def write_postevaluation(folder: Path, label: str, ends: list[str]) -> None:
    """A postevaluation of one group by hand: a report and one trial per entry of `ends`."""
    folder.mkdir(parents=True)
    report = {
        "kind": pe.REPORT_KIND,
        "settings": {"repeats": 1, "cycles": 10},
        "genotypes": [{"index": 0, "label": label, "envs": {}}],
    }
    (folder / pe.OUTPUT_FILES["json"]).write_text(json.dumps(report))
    rows = [
        {"genotype": 0, "label": label, "env": "L", "start": f"P{i + 1}", "repeat": 0,
         "seed": 11 + i, "end": end, "cycles": 10, "collisions": 0, "final_distance": 0.5}
        for i, end in enumerate(ends)
    ]  # fmt: skip
    (folder / pe.OUTPUT_FILES["trials"]).write_text(pe.trials_csv(rows))


def test_postevaluate_combine_reads_trials_csv_gz(tmp_path):
    write_postevaluation(tmp_path / "a", "first", ["success", "time"])
    write_postevaluation(tmp_path / "b", "second", ["robot_wall"])
    plain = pe.read_postevaluation(tmp_path / "b")
    gzip_in_place(tmp_path / "b" / pe.OUTPUT_FILES["trials"])
    assert pe.read_postevaluation(tmp_path / "b") == plain
    report, rows = pe.combine([tmp_path / "a", tmp_path / "b"])
    # group n. 2 is the second folder's group 0; its one trial comes last
    assert [g["label"] for g in report["genotypes"]] == ["first", "second"]
    assert [(r["genotype"], r["start"], r["end"]) for r in rows] == [
        (0, "P1", "success"), (0, "P2", "time"), (1, "P1", "robot_wall")
    ]  # fmt: skip


# ----------------------------------------------------------------------------------------------
# scripts/lean_results.py: what the policy changes
def stored_checkpoint(path: Path) -> None:
    """A checkpoint as a run writes it (members stored, not compressed)."""
    opt = GAState(
        rng=np.random.default_rng(0).bit_generator.state, py_random=random.Random(0).getstate()
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    evo.save_checkpoint(path, evo.RunState(identity={"algorithm": "ga"}, optimiser=opt))


def test_the_policy_drops_media_compresses_logs_and_large_tables_and_spares_live_runs(tmp_path):
    cap = LEAN["CAP"]
    big = b"x,y\n" + b"1,2\n" * (cap // 4 + 1)  # just above the cap
    files = {
        "results/recipe/goal-s1/stages/a/run-00/evolution.jsonl": b"{}\n",  # live
        "results/control/ga-s2/run-00/video.mp4": b"film",  # live
        "results/search/a/run-00/evolution.jsonl": b'{"generation": 0}\n',  # small: still
        "results/search/a/analysis/video/trial_L.mp4": b"film",
        "results/search/a/analysis/video/trial_L.mcap": b"log",
        "results/search/a/analysis/trajectory/trajectory_L.csv": big,
        "results/search/a/analysis/trajectory/trajectory_R.csv": b"x,y\n1,2\n",  # small
        "results/search/a/postevaluation/gen-00001/postevaluation.json": big,  # a report
        "results/search/a/postevaluation/gen-00001/trials.csv": big,  # a plan's
        "results/reproduction/n/gen-00001/commands.sh": b"swarmjoco ...\n",
        "results/reproduction/n/gen-00001/postevaluation/trials.csv": big,  # reproduce's own
        "results/reproduction/fig6/trials.csv": big,  # a summary: redone if missing
        "results/search/b/sound/sound_L_timeseries.csv": big,  # a redone step: plain and .gz
        "results/search/b/sound/sound_L_timeseries.csv.gz": b"old",
        "results/search/b/trajectory/trajectory_L.json": b"{}",  # small now, its .gz stale
        "results/search/b/trajectory/trajectory_L.json.gz": b"old",
        "results/search/a/run-00/fitness.png": b"png",  # a finished run's curve: redrawn
        "results/search/c/run-00/evolution.jsonl.gz": b"gz",
        "results/search/c/run-00/fitness.png": b"png",  # docs/results.md shows it: kept
        "results/search/c/analysis/fig.png": b"png",  # not a run's curve: kept
        "results/recipe/goal-s1/stages/a/run-00/fitness.png": b"png",  # live
    }
    (tmp_path / "docs").mkdir()
    shown = "![curve](../results/search/c/run-00/fitness.png)"
    (tmp_path / "docs" / "results.md").write_text(shown)
    for name, data in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    stored_checkpoint(tmp_path / "results/search/a/run-00/checkpoint.npz")
    stored_checkpoint(tmp_path / "results/control/ga-s2/run-00/checkpoint.npz")  # live
    names = [*files, "results/search/a/run-00/checkpoint.npz",
             "results/control/ga-s2/run-00/checkpoint.npz"]  # fmt: skip
    tracked = {n: (tmp_path / n).stat().st_size for n in names}
    changes = LEAN["plan"](tracked, tmp_path)
    got = {c.path: (c.action, c.into) for c in changes}
    gz = ".gz"
    assert got == {
        "results/search/a/run-00/evolution.jsonl": (
            "compress", "results/search/a/run-00/evolution.jsonl" + gz),
        "results/search/a/run-00/checkpoint.npz": (
            "deflate", "results/search/a/run-00/checkpoint.npz"),
        "results/search/a/analysis/video/trial_L.mp4": ("drop", None),
        "results/search/a/run-00/fitness.png": ("drop", None),
        "results/search/a/analysis/video/trial_L.mcap": ("drop", None),
        "results/search/a/analysis/trajectory/trajectory_L.csv": (
            "compress", "results/search/a/analysis/trajectory/trajectory_L.csv" + gz),
        "results/search/a/postevaluation/gen-00001/trials.csv": (
            "compress", "results/search/a/postevaluation/gen-00001/trials.csv" + gz),
        "results/reproduction/fig6/trials.csv": (
            "compress", "results/reproduction/fig6/trials.csv" + gz),
        "results/search/b/sound/sound_L_timeseries.csv": (
            "compress", "results/search/b/sound/sound_L_timeseries.csv" + gz),
        "results/search/b/trajectory/trajectory_L.json.gz": ("drop", None),
    }  # fmt: skip
    by_path = {c.path: c for c in changes}
    packed = by_path["results/search/a/analysis/trajectory/trajectory_L.csv"]
    assert gzip.decompress(packed.data) == big and packed.after == len(packed.data)
    # the same bytes on every run: no file name (flags 0) and no time (0) in the gzip header
    assert packed.data[3] == 0 and packed.data[4:8] == bytes(4)
    assert LEAN["gzipped"](big) == packed.data
    # the deflated checkpoint holds the same members, now deflated, and reads the same
    ckpt = by_path["results/search/a/run-00/checkpoint.npz"]
    original = tmp_path / "results/search/a/run-00/checkpoint.npz"
    with zipfile.ZipFile(io.BytesIO(ckpt.data)) as z, zipfile.ZipFile(original) as o:
        assert {m.compress_type for m in z.infolist()} == {zipfile.ZIP_DEFLATED}
        assert {m.filename: z.read(m) for m in z.infolist()} == {
            m.filename: o.read(m) for m in o.infolist()
        }
    copy = tmp_path / "deflated.npz"
    copy.write_bytes(ckpt.data)
    assert evo.read_meta(copy) == evo.read_meta(original)
    # what is tracked afterwards; a tree that follows the policy is left as it is
    after = LEAN["after"](tracked, changes)
    gone = {n for n, c in by_path.items() if c.action in ("drop", "compress")}
    came = {c.into for c in changes if c.action == "compress"}
    assert set(after) == (set(tracked) - gone) | came
    assert not any(n.endswith((".mp4", ".mcap")) for n in after if not LEAN["is_live"](n))
    for c in changes:
        if c.data is not None:
            (tmp_path / c.into).write_bytes(c.data)
    assert LEAN["plan"](after, tmp_path) == []

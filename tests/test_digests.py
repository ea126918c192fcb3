"""The paper's setting, pinned: digests of short runs recorded before a refactor or generalisation.

Each digest was taken from the code as it stood before the changes it guards (new optimisers,
module splits, team generalisation). A digest covers every number a run produces except wall and
CPU times and file paths, so a change to any simulated value, random draw or operator fails here.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from swarmjoco import cli

DATA = Path(__file__).parent / "data"
GENOTYPE = DATA / "long_seed1_gen89.json"  # results/long-seed1 at generation 89, frozen here

DIGESTS = {
    "ga": "a8ce7d8de79fe7be5571a958eb61290a0f5bc15f784bcea9835f4426a99712fa",
    "evaluate": "7f721074939aa1eeb45536cc2235365cf7f94ef9181e3653c51436aebc76c7af",
    "postevaluate-trials": "08cc2138675837680ffe9da3edeee34e21f93965244b2905e0d65d70a14dd49f",
    "postevaluate-report": "873708b15d17563204ee2f8e57c20bd8a9cac990ba7e2876a0e1667d29d84bb2",
    # The /state field "eta" was renamed "eta_heard" (issue 11), which changes the bytes but no
    # number: test_record_numbers_unchanged_by_the_eta_rename renames it back and finds the
    # digest taken before (RECORD_BEFORE_RENAME).
    "record": "97b3f3472ccaa9f2a9375a8163bb2fbb60448bc7f54d7237aa5ffc6ef8cd1306",
}
RECORD_BEFORE_RENAME = "55fdde11c4974ca815ce47f068ede1836261ab34a4049417193b5616a8a18d44"
# fields of an evolution.jsonl line that depend on the machine or on what was added later
_VARYING = {"elapsed_seconds", "cpu_seconds"}


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def log_digest(path: Path, keys: set[str] | None = None) -> str:
    """Digest of an evolution.jsonl; `keys`: only these fields (the ones the digest predates)."""
    lines = []
    for line in path.read_text().splitlines():
        obj = json.loads(line)
        obj = {k: v for k, v in obj.items() if k not in _VARYING and (keys is None or k in keys)}
        lines.append(obj)
    return _sha(json.dumps(lines, sort_keys=True).encode())


# the fields every evolution.jsonl line had when the GA digest was taken
GA_KEYS = {"generation", "best", "mean", "std", "min", "seeds", "genes"}


def _main(argv: list[str], capsys) -> str:
    capsys.readouterr()
    assert cli.main(argv) == 0
    return capsys.readouterr().out


def test_ga_digest(tmp_path, capsys):
    out = tmp_path / "ga"
    _main(
        f"evolve --out {out} --population 10 --generations 3 --cycles 300 --seed 5 --workers 1 "
        "--quiet".split(),
        capsys,
    )
    assert log_digest(out / "run-00" / "evolution.jsonl", GA_KEYS) == DIGESTS["ga"]


def test_evaluate_digest(capsys):
    argv = f"evaluate {GENOTYPE} --trials 6 --seed 3 --cycles 1500".split()
    report = json.loads(_main(argv, capsys))
    report.pop("genotype")
    assert _sha(json.dumps(report, sort_keys=True).encode()) == DIGESTS["evaluate"]


def test_postevaluate_digest(tmp_path, capsys):
    genotype = tmp_path / "best.json"  # the label is the file's stem, as when recorded
    shutil.copy(GENOTYPE, genotype)
    out = tmp_path / "pe"
    _main(
        f"postevaluate {genotype} --out {out} --repeats 2 --cycles 1500 --seed 2 --workers 1 "
        "--quiet".split(),
        capsys,
    )
    assert _sha((out / "trials.csv").read_bytes()) == DIGESTS["postevaluate-trials"]
    report = json.loads((out / "postevaluation.json").read_text())
    report.pop("elapsed_s")
    for g in report["genotypes"]:
        g.pop("source")
    assert _sha(json.dumps(report, sort_keys=True).encode()) == DIGESTS["postevaluate-report"]


def _record_digest(path: Path, rename_back: bool = False) -> str:
    """Digest of a recording's messages; `rename_back`: each /state robot's "eta_heard" written
    as "eta" again (same place, same JSON encoding), i.e. the bytes before the rename."""
    from mcap.reader import make_reader

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for _schema, channel, msg in make_reader(fh).iter_messages():
            data = msg.data
            if rename_back and channel.topic == "/state":
                obj = json.loads(data)
                obj["robots"] = [
                    {("eta" if k == "eta_heard" else k): v for k, v in r.items()}
                    for r in obj["robots"]
                ]
                data = json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
            h.update(channel.topic.encode())
            h.update(str(msg.log_time).encode())
            h.update(data)
    return h.hexdigest()


def _record(tmp_path: Path, capsys) -> Path:
    path = tmp_path / "rec.mcap"
    _main(f"record {GENOTYPE} --env L --out {path} --seed 4 --cycles 400".split(), capsys)
    return path


def test_record_digest(tmp_path, capsys):
    assert _record_digest(_record(tmp_path, capsys)) == DIGESTS["record"]


def test_record_numbers_unchanged_by_the_eta_rename(tmp_path, capsys):
    assert _record_digest(_record(tmp_path, capsys), rename_back=True) == RECORD_BEFORE_RENAME

"""The paper's setting, pinned: the numbers of short runs, compared with a tolerance.

tests/data/goldens.json holds every number four short runs produce (an evolution, an
evaluation, a postevaluation and a recording). On the machine that wrote them, the evaluation,
postevaluation and recording bytes had the SHA-256 digests this file pinned before the
optimiser and module refactors, and the evolution gave the numbers that the code from before
those refactors gives there too (the note in goldens.json). Integers, strings and seeds must
match exactly; floating-point numbers to within RTOL relative (plus ATOL absolute, for values
near zero; tests/golden.py, the tolerance of every test of a recorded float). Another CPU's
SIMD paths round the last bits of a float differently, so bytes cannot tell rounding from a
real change; RTOL can. Measured: numpy's AVX2 paths instead of AVX-512
(NPY_DISABLE_CPU_FEATURES, as on a CPU without AVX-512) move these numbers by at most 1.6e-10
relative (an AMD EPYC was seen at about 1e-12; MuJoCo 4.0.1 instead of 4.1.0: 2e-16); a change
of the IR range from 0.13 to 0.130001 m moves each of the four runs by 1.7e-5 relative or more
(README, "Reproducibility").

Same-machine determinism (1 vs 2 workers, batch size, a resume after SIGKILL) stays
bit-identical and is tested where it lives (tests/test_evolution.py, tests/test_engine.py).

To rewrite the goldens after a deliberate change of the model: `python tests/test_digests.py
--write "NOTE"`, the note saying what changed and why.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import shutil
import sys
from contextlib import redirect_stdout
from pathlib import Path

import pytest
from golden import ATOL, RTOL, within

from swarmjoco import cli

DATA = Path(__file__).parent / "data"
GENOTYPE = DATA / "long_seed1_gen89.json"  # results/long-seed1 at generation 89, frozen here
GOLDENS = DATA / "goldens.json"  # written with RTOL and ATOL, tests/golden.py's tolerance
# the fields of an evolution.jsonl line the golden covers (later fields are not pinned here)
GA_KEYS = ("generation", "best", "mean", "std", "min", "seeds", "genes")
RECORD_TOPICS = ["/state", "/trial"]
RECORD_EVERY = 10  # the golden keeps every 10th message of a topic, and all their numbers


# ----------------------------------------------------------------------------------------------
# Comparison
def mismatches(actual, golden, path: str = "") -> list[str]:
    """Where `actual` differs from `golden`: floats beyond RTOL/ATOL, anything else at all."""
    if isinstance(golden, float):
        if isinstance(actual, bool) or not isinstance(actual, int | float):
            return [f"{path}: {actual!r}, golden {golden!r}"]
        if within(actual, golden):
            return []
        rel = abs(actual - golden) / max(abs(golden), ATOL)
        return [f"{path}: {actual!r}, golden {golden!r} (relative {rel:.1e})"]
    if isinstance(golden, dict):
        if not isinstance(actual, dict) or set(actual) != set(golden):
            keys = sorted(actual) if isinstance(actual, dict) else actual
            return [f"{path}: keys {keys!r}, golden {sorted(golden)!r}"]
        found = []
        for k in golden:
            found += mismatches(actual[k], golden[k], f"{path}.{k}" if path else k)
        return found
    if isinstance(golden, list):
        if not isinstance(actual, list) or len(actual) != len(golden):
            n = len(actual) if isinstance(actual, list) else actual
            return [f"{path}: length {n!r}, golden {len(golden)}"]
        pairs = enumerate(zip(actual, golden, strict=True))
        return [m for i, (a, b) in pairs for m in mismatches(a, b, f"{path}[{i}]")]
    if type(actual) is not type(golden) or actual != golden:
        return [f"{path}: {actual!r}, golden {golden!r}"]
    return []


def largest_deviation(actual, golden) -> float:
    """The largest relative difference over the floats of two structures of the same shape."""
    if isinstance(golden, float) and isinstance(actual, int | float):
        return abs(actual - golden) / max(abs(golden), ATOL) if actual != golden else 0.0
    if isinstance(golden, dict) and isinstance(actual, dict):
        return max((largest_deviation(actual.get(k), v) for k, v in golden.items()), default=0.0)
    if isinstance(golden, list) and isinstance(actual, list):
        pairs = zip(actual, golden, strict=False)
        return max((largest_deviation(a, b) for a, b in pairs), default=0.0)
    return 0.0


def assert_matches(actual, golden) -> None:
    found = mismatches(actual, golden)
    shown = "; ".join(found[:5]) + (f"; and {len(found) - 5} more" if len(found) > 5 else "")
    assert not found, f"{len(found)} numbers differ from the golden beyond rtol {RTOL}: {shown}"


# ----------------------------------------------------------------------------------------------
# The four runs, as numbers
def _run(argv: list[str]) -> str:
    out = io.StringIO()
    with redirect_stdout(out):
        assert cli.main(argv) == 0, argv
    return out.getvalue()


def ga_numbers(tmp: Path) -> list[dict]:
    out = tmp / "ga"
    _run(
        f"evolve --out {out} --population 10 --generations 3 --cycles 300 --seed 5 --workers 1 "
        "--quiet".split()
    )
    lines = (out / "run-00" / "evolution.jsonl").read_text().splitlines()
    return [{k: json.loads(line)[k] for k in GA_KEYS} for line in lines]


def evaluate_numbers() -> dict:
    report = json.loads(_run(f"evaluate {GENOTYPE} --trials 6 --seed 3 --cycles 1500".split()))
    report.pop("genotype")  # a path
    return report


def _cell(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def postevaluate_numbers(tmp: Path) -> dict:
    genotype = tmp / "best.json"  # the label is the file's stem, as when recorded
    shutil.copy(GENOTYPE, genotype)
    out = tmp / "pe"
    _run(
        f"postevaluate {genotype} --out {out} --repeats 2 --cycles 1500 --seed 2 --workers 1 "
        "--quiet".split()
    )
    rows = list(csv.reader(io.StringIO((out / "trials.csv").read_text())))
    report = json.loads((out / "postevaluation.json").read_text())
    report.pop("elapsed_s")
    for g in report["genotypes"]:
        g.pop("source")  # a path
    return {"trials_csv": [rows[0], *([_cell(c) for c in row] for row in rows[1:])],
            "report": report}  # fmt: skip


def record_numbers(tmp: Path) -> dict:
    """Per topic of the model's numbers (/state, /trial; the scene's drawing is not pinned): the
    message count, a digest of the log times (integers: exact) and every RECORD_EVERY-th
    message decoded."""
    from mcap.reader import make_reader

    path = tmp / "rec.mcap"
    _run(f"record {GENOTYPE} --env L --out {path} --seed 4 --cycles 400".split())
    topics: dict[str, dict] = {}
    with open(path, "rb") as fh:
        for _schema, channel, msg in make_reader(fh).iter_messages(topics=RECORD_TOPICS):
            t = topics.setdefault(channel.topic, {"count": 0, "log_times": [], "messages": []})
            if t["count"] % RECORD_EVERY == 0:
                t["messages"].append(json.loads(msg.data))
            t["count"] += 1
            t["log_times"].append(msg.log_time)
    for t in topics.values():
        times = json.dumps(t["log_times"]).encode()
        t["log_times"] = hashlib.sha256(times).hexdigest()
    return topics


# ----------------------------------------------------------------------------------------------
# Tests
@pytest.fixture(scope="module")
def goldens() -> dict:
    return json.loads(GOLDENS.read_text())


def test_ga_numbers(tmp_path, goldens):
    assert_matches(ga_numbers(tmp_path), goldens["ga"])


def test_evaluate_numbers(goldens):
    assert_matches(evaluate_numbers(), goldens["evaluate"])


def test_postevaluate_numbers(tmp_path, goldens):
    assert_matches(postevaluate_numbers(tmp_path), goldens["postevaluate"])


def test_record_numbers(tmp_path, goldens):
    assert_matches(record_numbers(tmp_path), goldens["record"])


def test_the_comparison_tells_rounding_from_a_change():
    # by hand: 1 + 1e-12 is rounding, 1 + 1e-6 is not; integers, strings and keys are exact
    golden = {"f": [1.0, 0.0], "n": 3, "s": "time"}
    assert mismatches({"f": [1.0 + 1e-12, 1e-13], "n": 3, "s": "time"}, golden) == []
    assert len(mismatches({"f": [1.0 + 1e-6, 0.0], "n": 3, "s": "time"}, golden)) == 1
    assert len(mismatches({"f": [1.0, 1e-9], "n": 3, "s": "time"}, golden)) == 1
    assert len(mismatches({"f": [1.0, 0.0], "n": 4, "s": "time"}, golden)) == 1
    assert len(mismatches({"f": [1.0, 0.0], "n": 3.0, "s": "time"}, golden)) == 1
    assert len(mismatches({"f": [1.0], "n": 3, "s": "time"}, golden)) == 1
    assert len(mismatches({"f": [1.0, 0.0], "n": 3, "s": "time", "x": 1}, golden)) == 1
    assert largest_deviation({"f": [1.0 + 1e-12, 0.0]}, {"f": [1.0, 0.0]}) == pytest.approx(
        1e-12, rel=1e-3
    )


# ----------------------------------------------------------------------------------------------
def write_goldens(note: str) -> None:
    """Run the four runs and write their numbers to tests/data/goldens.json."""
    import platform
    import tempfile

    from swarmjoco.machine import machine

    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        data = {
            "note": note,
            "machine": machine() | {"python": platform.python_version()},
            "rtol": RTOL,
            "atol": ATOL,
            "ga": ga_numbers(t),
            "evaluate": evaluate_numbers(),
            "postevaluate": postevaluate_numbers(t),
            "record": record_numbers(t),
        }
    GOLDENS.write_text(json.dumps(data, indent=None, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    if sys.argv[1:2] != ["--write"] or len(sys.argv) != 3:
        sys.exit("usage: python tests/test_digests.py --write 'NOTE: what changed and why'")
    write_goldens(sys.argv[2])

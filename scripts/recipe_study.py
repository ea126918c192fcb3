"""Run one search recipe from several seeds, a sitting at a time (docs/search.md, Search recipes).

    python scripts/recipe_study.py --recipe goal --seeds 11,12,13,14,15 --out results/recipe \
        --cpu-hours 12 --hours 2.5 --jobs 2

Each seed is `swarmjoco evolve --recipe RECIPE --seed S --cpu-hours H --workers 1 --out
OUT/RECIPE-sS` in a process of its own (its output appended to OUT/RECIPE-sS.log), --jobs at a
time, in the order given, skipping the seeds whose run is complete. At the deadline (--hours of
wall time), on Ctrl-C or on SIGTERM every run gets SIGINT, saves its last generation and
postevaluation chunks, and the next call resumes it where it stopped. --dry-run lists each
seed's state. Commit OUT's small files after each sitting.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

POLL = 5.0  # s between two looks at the runs
GRACE = 180.0  # s a run has after SIGINT to save before it is killed


def state(folder: Path) -> str:
    """'complete', 'started' or 'new', from the run's events."""
    events = folder / "recipe.jsonl"
    if not events.exists():
        return "new"
    lines = [ln for ln in events.read_text().splitlines() if ln.strip()]
    try:
        last = json.loads(lines[-1]) if lines else {}
    except ValueError:
        return "started"
    return "complete" if last.get("event") == "done" else "started"


def summary(folder: Path) -> str:
    report = folder / "report.json"
    if report.exists():
        r = json.loads(report.read_text())
        rates = r["reported"]["success"]
        return (
            f"held-apart {100 * rates['L']:.1f}% / {100 * rates['R']:.1f}%, "
            f"{r['cpu_hours']['to_goal']:.2f} CPU-h to the end ({r['why']})"
        )
    ends = []
    events = folder / "recipe.jsonl"
    if events.exists():
        for line in events.read_text().splitlines():
            try:
                e = json.loads(line)
            except ValueError:
                continue
            if e.get("event") == "end":
                ends.append(e)
    if not ends:
        return state(folder)
    e = ends[-1]
    return f"{len(ends)} stages ended, the last {e['folder']} at {e['cpu_after']:.2f} CPU-h"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="recipe_study.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--recipe", default="goal", help="recipe name or file (default: goal)")
    p.add_argument("--seeds", required=True, help="seeds, comma-separated (required)")
    p.add_argument("--out", default="results/recipe", help="folder (default: results/recipe)")
    p.add_argument("--cpu-hours", type=float, default=12.0, help="each run's budget (default 12)")
    p.add_argument(
        "--hours", type=float, help="wall hours this sitting (required unless --dry-run)"
    )
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    p.add_argument("--dry-run", action="store_true", help="list each seed's state (default: off)")
    args = p.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        p.error(f"--seeds must be integers separated by commas, not {args.seeds!r}")
    name = Path(args.recipe).stem
    out = Path(args.out)
    folders = {s: out / f"{name}-s{s}" for s in seeds}
    if args.dry_run:
        for s, f in folders.items():
            print(f"seed {s}: {f}: {summary(f)}")
        return 0
    if args.hours is None or args.hours <= 0 or args.jobs < 1:
        p.error("--hours > 0 and --jobs >= 1 are required")
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    deadline = time.monotonic() + args.hours * 3600.0
    todo = [s for s in seeds if state(folders[s]) != "complete"]
    active: dict[int, subprocess.Popen] = {}
    out.mkdir(parents=True, exist_ok=True)
    try:
        while (todo or active) and time.monotonic() < deadline:
            while todo and len(active) < args.jobs:
                s = todo.pop(0)
                cmd = [
                    sys.executable, "-m", "swarmjoco", "evolve", "--recipe", args.recipe,
                    "--seed", str(s), "--cpu-hours", f"{args.cpu_hours:g}", "--workers", "1",
                    "--quiet", "--out", str(folders[s]),
                ]  # fmt: skip
                log = open(out / f"{name}-s{s}.log", "ab")
                log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd)}\n".encode())
                log.flush()
                active[s] = subprocess.Popen(cmd, stdout=log, stderr=log, start_new_session=True)
                print(f"seed {s}: started ({summary(folders[s])})", flush=True)
            time.sleep(POLL)
            for s, proc in list(active.items()):
                if proc.poll() is not None:
                    del active[s]
                    print(f"seed {s}: exit {proc.returncode}: {summary(folders[s])}", flush=True)
    except KeyboardInterrupt:
        print("stopping the runs (they resume next time)", file=sys.stderr)
    finally:
        for proc in active.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for s, proc in active.items():
            try:
                proc.wait(GRACE)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            print(f"seed {s}: stopped: {summary(folders[s])}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

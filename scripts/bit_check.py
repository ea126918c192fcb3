"""The bit-check set: short runs of every command that computes, and the SHA-256 of each output.

A refactor must leave the paper's numbers bit-identical on the same machine and stack. This
script runs a fixed set of small jobs (an evolution of every algorithm and symmetry, a recipe
run, an evaluation, a postevaluation, every analysis, a recording, the PettingZoo env, a
reproduction's command lines) in a temporary folder and prints one digest per output file; run
it on the commit before a change and on the change, and compare:

    python scripts/bit_check.py --out before.json        # on the commit before
    python scripts/bit_check.py --out after.json --compare before.json

Measured times (the logs' timing fields, which depend on the machine's load) are left out of the
digests, and so is compare.md (it prints the runs' measured CPU-hours; compare.json holds its
other figures); the temporary folder's path is said as TMP. Every other byte of a JSON, JSONL,
CSV, Markdown, shell or MCAP output counts. Figures (PNG) and videos are not digested: their
bytes depend on the plotting and codec libraries, and the data they draw is digested in its
own file. It takes about five CPU-minutes on a quiet core.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import shutil
import sys
import tempfile
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GENOTYPE = ROOT / "tests" / "data" / "long_seed1_gen89.json"
DIGESTED = (".json", ".jsonl", ".csv", ".md", ".sh", ".mcap", ".toml")
# measured (machine- and load-dependent) fields, at any depth of a JSON document
TIMING = {
    "elapsed_seconds", "cpu_seconds", "evaluation_cpu_seconds", "validation_cpu_seconds",
    "session", "measured", "wall_seconds", "seconds", "elapsed_s", "cpu_hours", "started",
}  # fmt: skip
INPUTS = ("best.json", "bitcheck.toml")  # written by this script, not outputs
# outputs that print measured times among their numbers (compare.md: the runs' CPU-hours, whose
# other figures compare.json holds and is digested)
MEASURED_FILES = ("compare.md",)
# a recipe run of seconds: three stages of a few generations on 60-cycle trials (its bytes are
# digested into the run: a comment added to the file changes every recipe output)
RECIPE = Path(__file__).with_name("bit_check_recipe.toml")


def _jobs(tmp: Path) -> list[list[str]]:
    """The command lines of the set (without "swarmjoco"), writing into `tmp`."""
    small = "--repeats 1 --cycles 300 --workers 1 --quiet"
    evolve = (
        "--generations 2 --population 6 --cycles 150 --workers 1 --validation-interval 1 "
        "--validation-repeats 1 --validation-cycles 200 --quiet"
    )
    lines = [f"evolve --out {{t}}/evolve-{a} --algorithm {a} --seed 3 {evolve}"
             for a in ("ga", "cmaes", "openai-es")]  # fmt: skip
    lines += [f"evolve --out {{t}}/evolve-{a} --algorithm {a} --seed 3 "
              f"{evolve.replace('--population 6', f'--population {n}')}"
              for a, n in (("cma-mae", 10), ("nsga2", 8))]  # fmt: skip
    lines += [
        f"evolve --out {{t}}/evolve-ga-mirror --algorithm ga --symmetry mirror --seed 4 {evolve}",
        f"evolve --out {{t}}/evolve-cmaes-mirror --algorithm cmaes --symmetry mirror --seed 4 "
        f"{evolve}",
        f"evolve --out {{t}}/evolve-team --team IR,AL --mics 60,-60 --seed 5 {evolve}",
        "evolve --recipe {t}/bitcheck.toml --seed 6 --out {t}/recipe --workers 1 --quiet",
        "evaluate {t}/best.json --trials 4 --cycles 300 --seed 2",
        f"postevaluate {{t}}/best.json --out {{t}}/post --seed 2 {small}",
        f"postevaluate --controller heuristic --out {{t}}/post-heuristic {small}",
        "analyze trajectory {t}/best.json --env L --out {t}/trajectory --cycles 300 "
        "--allow-failure",
        "analyze sound {t}/best.json --env R --out {t}/sound --cycles 300 --allow-failure",
        f"analyze disrupt {{t}}/best.json --test A --levels 30 --out {{t}}/disrupt-A {small}",
        f"analyze disrupt {{t}}/best.json --test iid --levels 50 --env L --out "
        f"{{t}}/disrupt-iid {small}",
        f"analyze failures {{t}}/best.json --out {{t}}/failures {small}",
        f"analyze reassign {{t}}/best.json --at 100 --out {{t}}/reassign {small}",
        "record {t}/best.json --env L --seed 1 --start P3 --cycles 200 --out {t}/trial.mcap",
        "record --controller heuristic --env R --team IR,IR,AL,AL --cycles 200 --out {t}/team.mcap",
        "compare {t}/evolve-ga {t}/recipe --out {t}/compare",
        "reproduce {t}/best.json --out {t}/reproduce --steps postevaluate,reseed,trajectory,"
        "sound,disrupt,mcap --workers 1 --repeats 1 --cycles 200 --alphas 90 --iid-levels 50",
    ]
    return [shlex.split(line.format(t=tmp)) for line in lines]


def _normalised(path: Path, tmp: Path) -> bytes:
    """The bytes of an output with its measured fields left out (JSON, JSONL) and the
    temporary folder's path said as TMP."""

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in TIMING}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    text = path.read_bytes().replace(str(tmp).encode(), b"TMP")  # hashed, never parsed again
    if path.suffix == ".json":
        return json.dumps(strip(json.loads(text)), sort_keys=True).encode()
    if path.suffix == ".jsonl":
        lines = [json.loads(line) for line in text.decode().splitlines() if line.strip()]
        return "\n".join(json.dumps(strip(d), sort_keys=True) for d in lines).encode()
    return text


def _env_rollout() -> str:
    """The digest of the heuristic's rewards and observations through the PettingZoo env."""
    import numpy as np

    from swarmjoco.envs import parallel_env

    env = parallel_env(cycles=300)
    h = hashlib.sha256()
    obs, _ = env.reset(seed=3)
    for i, a in enumerate(env.agents):
        env.action_space(a).seed(100 + i)
    while env.agents:
        for a in sorted(obs):
            h.update(np.asarray(obs[a], dtype=np.float64).tobytes())
        actions = {a: env.action_space(a).sample() for a in env.agents}  # seeded below
        obs, rewards, _, _, _ = env.step(actions)
        for a in sorted(rewards):
            h.update(np.float64(rewards[a]).tobytes())
    return h.hexdigest()


def run(tmp: Path) -> dict[str, str]:
    from swarmjoco import cli

    shutil.copy(GENOTYPE, tmp / "best.json")
    shutil.copy(RECIPE, tmp / "bitcheck.toml")
    digests = {}
    for argv in _jobs(tmp):
        with redirect_stdout(StringIO()) as said:
            status = cli.main(argv)
        if argv[0] == "evaluate":  # its report is its stdout
            text = said.getvalue().replace(str(tmp), "TMP")
            digests["stdout:evaluate"] = hashlib.sha256(text.encode()).hexdigest()
        if status != 0:
            raise SystemExit(f"bit_check: {' '.join(argv[:2])} exited {status}")
        print(f"ran {' '.join(argv[:2])}", file=sys.stderr)
    for path in sorted(tmp.rglob("*")):
        if path.is_file() and path.suffix in DIGESTED and path.name not in INPUTS + MEASURED_FILES:
            rel = str(path.relative_to(tmp))
            digests[rel] = hashlib.sha256(_normalised(path, tmp)).hexdigest()
    digests["env:parallel_env"] = _env_rollout()
    return digests


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="digests file to write (JSON)")
    p.add_argument("--compare", help="digests file of the commit before: list the differences")
    p.add_argument("--keep", help="keep the outputs in this folder (default: a temporary one)")
    args = p.parse_args(argv)
    out = Path(args.out)
    if out.exists():
        print(f"bit_check: {out} exists", file=sys.stderr)
        return 2
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.keep:
        tmp = Path(args.keep)
        tmp.mkdir(parents=True, exist_ok=False)
        digests = run(tmp)
    else:
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "bitcheck").mkdir()  # a fixed name: a group's default label is its folder's
            digests = run(Path(d) / "bitcheck")
    out.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
    print(f"{len(digests)} digests written to {out}")
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        differ = sorted(k for k in set(before) | set(digests) if before.get(k) != digests.get(k))
        for k in differ:
            print(f"differs: {k}")
        print(f"{len(before)} before, {len(digests)} after, {len(differ)} differ")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

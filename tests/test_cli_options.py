"""The command layer: one job per command, one table of the flags that set task fields, and
commands that share their options through swarmjoco.commands.options only.

A command checks its flags, builds its job (swarmjoco.jobs) and runs it; the orchestration
(`reproduce`, `study`) builds the same jobs and records their `argv`. So the command line a job
records, read back by its command, must give that very job.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
from pathlib import Path

import pytest

from swarmjoco import cli, jobs
from swarmjoco.commands import options as op
from swarmjoco.task import TaskConfig

COMMANDS_DIR = Path(__file__).resolve().parents[1] / "swarmjoco" / "commands"


def _job_of(argv: list[str]):
    """The job the command of `argv` builds from it (nothing is run)."""
    args = cli.parse_args(cli.build_parser(), argv)
    return importlib.import_module(f"swarmjoco.commands.{argv[0]}").job(args)


FOUR = ("--team", "IR,IR,IR,AL")
JOBS = [
    # as swarmjoco reproduce and swarmjoco study make them
    jobs.Postevaluate("g.json", "o", "g", 1, repeats=2, cycles=50, workers=2, world=FOUR),
    jobs.Analyze("sound", "g.json", "L", "o/sound", 300, FOUR, None),
    jobs.Analyze("trajectory", "g.json", "R", "o/trajectory", 300, (), 14),
    jobs.Disrupt("g.json", "iid", "o/disrupt", repeats=1, cycles=30, workers=1, levels="100"),
    jobs.Film("render", "g.json", "L", "o/v.mp4", 7, "P3", 500, FOUR, every=2, fps=20),
    jobs.Film("record", "g.json", "R", "o/v.mcap", 7, "P3", 500),
    # with the options only the commands set
    jobs.Postevaluate(("a.json", "b.json"), "o", ("A", "B"), seed=3, repeats=2, cycles=50,
                      workers=2, world=("--mics", "90,-90"), envs=("R",), collisions_allowed=2,
                      scheduler="tcp://h:8786", progress=True),
    jobs.Postevaluate((), "o", ("H",), controller="heuristic"),
    jobs.Analyze("sound", "g.json", "L", "o", 300, (), None, seed=2, skip_cycles=10),
    jobs.Analyze("trajectory", None, "R", "o", 300, ("--ir-range", "0.2"), 5,
                 controller="heuristic"),
    jobs.Disrupt("g.json", "A", "o", repeats=1, cycles=300, workers=1, levels="18,90",
                 envs=("L",), seed=1, progress=True),
    jobs.Reassign("g.json", "o", 50, "AL,IR,IR", repeats=1, cycles=200, workers=1, envs=("R",)),
    jobs.Reassign(None, "o", 100, None, repeats=3, cycles=300, workers=2, world=FOUR, seed=4,
                  controller="heuristic", progress=True),
    jobs.Film("record", "g.json", "L", "o.mcap", 3, "random", 300, mode="evolution",
              noise=False),
    jobs.Film("render", None, "R", "o.mp4", 0, "P2", 100, ("--light-angles", "60,-60"),
              every=3, fps=12.5, width=320, height=240, camera="follow", samples=4,
              controller="heuristic", progress=True),
    jobs.Failures("g.json", "o", repeats=1, cycles=300, workers=2, envs=("L",)),
    jobs.Failures(None, "o", world=FOUR, seed=3, controller="heuristic", scheduler="tcp://h:1",
                  progress=True),
    jobs.Combine(("p/a", "p/b"), "o"),
    jobs.Combine(("p/a",), "o", ("A",)),
    jobs.Compare(("runs/a", "runs/b/run-00"), "o"),
    jobs.Evolve("runs/e", "runs/e/config.toml", progress=True),
    jobs.Evolve("runs/e", None, (("generations", 2), ("seed", 5), ("cycles", 600),
                                 ("initial_genotype", Path("x.json"))), FOUR, progress=True),
]  # fmt: skip


@pytest.mark.parametrize("job", JOBS, ids=lambda j: " ".join(j.argv[:2]))
def test_the_command_line_a_job_records_gives_back_that_job(job):
    built = _job_of(job.argv)
    if isinstance(job, jobs.Film | jobs.Evolve):
        # their bars are not in their command lines: render draws its own on a terminal, and
        # evolve's command (recorded in best.json) has never held --quiet
        job = dataclasses.replace(job, progress=built.progress)
    assert built == job


def test_a_job_at_its_defaults_has_the_command_line_it_always_had():
    # the lines earlier reproductions recorded in commands.sh and settings.json
    assert jobs.Postevaluate("g.json", "o", "g").argv == [
        "postevaluate", "g.json", "--out", "o", "--label", "g", "--seed", "0", "--quiet",
        "--workers", "1", "--repeats", "100", "--cycles", "10000",
    ]  # fmt: skip
    assert jobs.Film("render", "g.json", "L", "v.mp4", 7, "P3", 500, every=2, fps=20).argv == [
        "render", "g.json", "--env", "L", "--out", "v.mp4", "--mode", "postevaluation",
        "--cycles", "500", "--seed", "7", "--start", "P3", "--every", "2", "--fps", "20",
    ]  # fmt: skip
    assert jobs.Analyze("sound", "g.json", "R", "s", 300).argv == [
        "analyze", "sound", "g.json", "--env", "R", "--out", "s", "--cycles", "300",
        "--allow-failure",
    ]  # fmt: skip
    assert jobs.Evolve("r", "r/config.toml").argv == ["evolve", "--out", "r", "--config",
                                                     "r/config.toml"]  # fmt: skip
    # what is not at its default is said
    assert jobs.Disrupt("g.json", "A", "o", envs=("R",), seed=2).argv[-4:] == [
        "--env", "R", "--seed", "2",
    ]  # fmt: skip


def test_evolve_records_the_command_it_was_given():
    # best.json records the command without --quiet, which changes nothing in the outputs
    argv = "evolve --out r --generations 3 --quiet --mics 90,-90 --ir-range 0.20".split()
    evolution = _job_of(argv)
    assert (
        evolution.command == "swarmjoco evolve --out r --generations 3 --mics 90,-90 "
        "--ir-range 0.20"
    )
    assert _job_of(evolution.argv) == dataclasses.replace(evolution, progress=True)


def test_the_task_flags_state_the_task_configs_defaults():
    # the paper's team, microphones at +-45 deg, light sensors at +-67.5 deg, IR range 13 cm
    parser = cli.build_parser()
    post = parser._subparsers._group_actions[0].choices["postevaluate"]
    helps = {a.option_strings[0]: a.help for a in post._actions if a.option_strings}
    assert "(default IR,IR,AL)" in helps["--team"]
    assert "(default 45,-45)" in helps["--mics"]
    assert "(default 67.5,-67.5)" in helps["--light-angles"]
    assert "(default 0.13)" in helps["--ir-range"]
    # each flag's field is a TaskConfig field, and its key in an evolution config's [task]
    names = {f.name for f in dataclasses.fields(TaskConfig)}
    assert set(op.TASK_KEYS) <= names
    assert op.TASK_KEYS == ("team", "mic_angles", "light_angles", "ir_range")


def test_task_flags_and_task_fields_translate_both_ways():
    task = {"team": "IR,IR,IR,AL", "mic_angles": [90.0, -90.0], "ir_range": 0.2}  # to_dict's
    flags = op.world_flags(task)
    assert flags == ("--team", "IR,IR,IR,AL", "--mics", "90,-90", "--ir-range", "0.2")
    changes = op.task_changes(flags)
    assert changes == {"team": "IR,IR,IR,AL", "mic_angles": "90,-90", "ir_range": 0.2}
    config = TaskConfig(**changes)
    assert (config.mic_angles, config.ir_range, len(config.team)) == ((90.0, -90.0), 0.2, 4)
    assert op.world_flags({}) == () and op.task_changes(()) == {}


@pytest.mark.parametrize(
    ("world", "message"),
    [
        (("--ir-range", "2"), r"^--ir-range: ir_range must be in \(0, 1\] m, not 2\.0$"),
        (("--ir-range", "far"), r"^--ir-range must be a number, not 'far'$"),
        (("--mics", "1"), r"^--mics: mic_angles must be two angles"),
        (("--noise", "off"), r"^not a team or hardware flag: --noise$"),
    ],
)
def test_a_bad_task_flag_is_one_line_naming_it(world, message):
    with pytest.raises(op.CliError, match=message):
        op.task_changes(world)


def test_a_library_error_about_a_field_is_said_with_its_flag():
    with pytest.raises(op.CliError, match=r"^--test must be A, B or iid, not 'C'$"):
        op.make(jobs.Disrupt, genotype="g.json", test="C", out="o")
    with pytest.raises(op.CliError, match=r"^--levels for iid are reductions in % in \(0, 100\]$"):
        op.make(jobs.Disrupt, genotype="g.json", test="iid", out="o", levels="150")
    with pytest.raises(op.CliError, match=r"^--to: unknown robot type 'XX'"):
        op.make(jobs.Reassign, genotype="g.json", out="o", at=10, to="XX")
    assert issubclass(op.CliError, ValueError)  # the orchestration catches it with the rest
    assert cli.CliError is op.CliError  # scripts that import it from the command line


def _imports(path: Path) -> set[str]:
    """Every swarmjoco module a file imports, at module level or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in found if m.startswith("swarmjoco")}


def test_no_command_imports_another_command_or_the_command_line():
    commands = {f"swarmjoco.commands.{name}" for name in cli.COMMANDS}
    assert len(commands) == 13 and all((COMMANDS_DIR / f"{n}.py").exists() for n in cli.COMMANDS)
    for path in sorted(COMMANDS_DIR.glob("*.py")):
        here = f"swarmjoco.commands.{path.stem}"
        imported = _imports(path)
        assert "swarmjoco.cli" not in imported and not any(
            m.startswith("swarmjoco.cli.") for m in imported
        ), path.name
        assert not (imported & commands) - {here}, f"{path.name}: {(imported & commands) - {here}}"

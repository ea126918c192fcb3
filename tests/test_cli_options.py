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

from swarmjoco import argv, cli, jobs
from swarmjoco import task as tk
from swarmjoco.commands import options as op
from swarmjoco.rendering import VideoOptions
from swarmjoco.runspec import RunSpec
from swarmjoco.task import TaskConfig

COMMANDS_DIR = Path(__file__).resolve().parents[1] / "swarmjoco" / "commands"


def _job_of(argv: list[str]):
    """The job the command of `argv` builds from it (nothing is run)."""
    args = cli.parse_args(cli.build_parser(), argv)
    return importlib.import_module(f"swarmjoco.commands.{argv[0]}").job(args)


FOUR = {"team": ("IR", "IR", "IR", "AL")}  # a team of four, as TaskConfig holds it


def post(cycles: int = 10_000, **changes) -> TaskConfig:
    """The postevaluation's rules of `cycles` with `changes` (team, hardware, controller)."""
    return tk.postevaluation_config(cycles, **changes)


JOBS = [
    # as swarmjoco reproduce and swarmjoco study make them
    jobs.Postevaluate("g.json", "o", "g", post(50, **FOUR), RunSpec(2, 1, workers=2)),
    jobs.Analyze("sound", "g.json", "L", "o/sound", post(300, **FOUR), None),
    jobs.Analyze("trajectory", "g.json", "R", "o/trajectory", post(300), 14),
    jobs.Disrupt("g.json", "iid", "o/disrupt", post(30), RunSpec(1), levels="100"),
    jobs.Film("render", "g.json", "L", "o/v.mp4", 7, "P3", post(500, **FOUR),
              VideoOptions(every=2, fps=20)),
    jobs.Film("record", "g.json", "R", "o/v.mcap", 7, "P3", post(500)),
    # with the options only the commands set
    jobs.Postevaluate(("a.json", "b.json"), "o", ("A", "B"),
                      post(50, collisions_allowed=2, mic_angles=(90.0, -90.0)),
                      RunSpec(2, 3, ("R",), 2, "tcp://h:8786", progress=True)),
    jobs.Postevaluate((), "o", ("H",), post(controller="heuristic")),
    jobs.Analyze("sound", "g.json", "L", "o", post(300), None, seed=2, skip_cycles=10),
    jobs.Analyze("trajectory", None, "R", "o", post(300, ir_range=0.2, controller="heuristic"),
                 5),
    jobs.Disrupt("g.json", "A", "o", post(300), RunSpec(1, 1, ("L",), progress=True),
                 levels="18,90"),
    jobs.Reassign("g.json", "o", 50, "AL,IR,IR", post(200), RunSpec(1, envs=("R",))),
    jobs.Reassign(None, "o", 100, None, post(300, controller="heuristic", **FOUR),
                  RunSpec(3, 4, workers=2, progress=True)),
    jobs.Film("record", "g.json", "L", "o.mcap", 3, "random",
              tk.preset("evolution", cycles=300, noise=False)),
    jobs.Film("render", None, "R", "o.mp4", 0, "P2",
              post(100, light_angles=(60.0, -60.0), controller="heuristic"),
              VideoOptions(every=3, fps=12.5, width=320, height=240, camera="follow", samples=4),
              progress=True),
    jobs.Failures("g.json", "o", post(300), RunSpec(1, workers=2, envs=("L",))),
    jobs.Failures(None, "o", post(controller="heuristic", **FOUR),
                  RunSpec(4, 3, scheduler="tcp://h:1", progress=True)),
    jobs.Combine(("p/a", "p/b"), "o"),
    jobs.Combine(("p/a",), "o", ("A",)),
    jobs.Compare(("runs/a", "runs/b/run-00"), "o"),
    jobs.Evolve("runs/e", "runs/e/config.toml", progress=True),
    jobs.Evolve("runs/e", None, (("generations", 2), ("seed", 5), ("cycles", 600),
                                 ("initial_genotype", Path("x.json"))),
                tuple(FOUR.items()), progress=True),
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
    film = jobs.Film(
        "render", "g.json", "L", "v.mp4", 7, "P3", post(500), VideoOptions(every=2, fps=20)
    )
    assert film.argv == [
        "render", "g.json", "--env", "L", "--out", "v.mp4", "--mode", "postevaluation",
        "--cycles", "500", "--seed", "7", "--start", "P3", "--every", "2", "--fps", "20",
    ]  # fmt: skip
    assert jobs.Analyze("sound", "g.json", "R", "s", post(300)).argv == [
        "analyze", "sound", "g.json", "--env", "R", "--out", "s", "--cycles", "300",
        "--allow-failure",
    ]  # fmt: skip
    assert jobs.Evolve("r", "r/config.toml").argv == ["evolve", "--out", "r", "--config",
                                                     "r/config.toml"]  # fmt: skip
    # what is not at its default is said
    assert jobs.Disrupt("g.json", "A", "o", spec=RunSpec(envs=("R",), seed=2)).argv[-4:] == [
        "--env", "R", "--seed", "2",
    ]  # fmt: skip


def test_evolve_records_the_command_it_was_given():
    # best.json records the command without --quiet, which changes nothing in the outputs
    # rendered from its values: the IR range as the number it is
    argv = "evolve --out r --generations 3 --quiet --mics 90,-90 --ir-range 0.20".split()
    evolution = _job_of(argv)
    assert (
        evolution.command == "swarmjoco evolve --out r --generations 3 --mics 90,-90 --ir-range 0.2"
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
    # the flags read as TaskConfig holds the values, and a task's world renders as those flags
    args = cli.parse_args(
        cli.build_parser(),
        "postevaluate g.json --out o --team IR,IR,IR,AL --mics 90,-90 --ir-range 0.2".split(),
    )
    changes = op.world_values(args)
    assert changes == {"team": ("IR", "IR", "IR", "AL"), "mic_angles": (90.0, -90.0),
                       "ir_range": 0.2}  # fmt: skip
    config = TaskConfig(**changes)
    assert argv.world_of(config) == changes
    assert argv.world_words(config) == [
        "--team", "IR,IR,IR,AL", "--mics", "90,-90", "--ir-range", "0.2"
    ]  # fmt: skip
    assert argv.world_of(TaskConfig()) == {} and argv.world_words(TaskConfig()) == []


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        ("--ir-range 2", r"^--ir-range: ir_range must be in \(0, 1\] m, not 2\.0$"),
        ("--ir-range far", r"^--ir-range must be a number, not 'far'$"),
        ("--mics 1", r"^--mics: mic_angles must be two angles"),
    ],
)
def test_a_bad_task_flag_is_one_line_naming_it(flags, message):
    args = cli.parse_args(cli.build_parser(), f"postevaluate g.json --out o {flags}".split())
    with pytest.raises(op.CliError, match=message):
        op.world_values(args)


def test_a_job_refuses_a_task_its_command_line_cannot_say():
    # the postevaluation has no flag for the evolution's rules or the noise model
    with pytest.raises(ValueError, match="postevaluation's rules"):
        jobs.Postevaluate("g.json", "o", "g", tk.preset("evolution"))
    with pytest.raises(ValueError, match="no flag for noise_mode"):
        jobs.Postevaluate("g.json", "o", "g", post(noise_mode="additive"))
    with pytest.raises(ValueError, match="repeats must be an integer >= 1"):
        RunSpec(repeats=0)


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

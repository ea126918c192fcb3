"""The command line as a researcher meets it: help on every option, refusals that destroy nothing,
errors that name the subcommand, and `evaluate --seeds-from` reproducing evolution's fitness."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import pytest

from swarmjoco import cli
from swarmjoco import io as sio
from swarmjoco.cli import main

DATA = Path(__file__).parent / "data"
GENOTYPE = DATA / "long_seed1_gen89.json"
# commands whose options must also state their default in the help text
DEFAULTS_SHOWN = set(cli.COMMANDS)  # every command


def _parsers(parser: argparse.ArgumentParser, path=()):
    """(command path, parser) of every (sub)command, depth first."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from _parsers(sub, (*path, name))


COMMANDS = list(_parsers(cli.build_parser()))


def _one_line_error(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"swarmjoco {prog}: error: "), err
    return err.strip()


@pytest.mark.parametrize("path, parser", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_every_option_has_help_and_shows_its_default(path, parser):
    assert path[0] in cli.COMMANDS
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help and action.help.strip(), f"{' '.join(path)} {name}: no help"
        if path[0] in DEFAULTS_SHOWN and action.option_strings and not action.required:
            assert "default" in action.help, f"{' '.join(path)} {name}: default not shown"
    parser.format_help()  # every help text formats (no stray % signs)


def test_every_command_is_listed():
    # analyze has five: sound, disrupt, trajectory, reassign, failures
    assert sorted(p[0] for p, _ in COMMANDS) == sorted(
        [c for c in cli.COMMANDS if c != "analyze"] + ["analyze"] * 5
    )


def test_writing_commands_have_force():
    for path, parser in COMMANDS:
        flags = {s for a in parser._actions for s in a.option_strings}
        if path[0] in ("postevaluate", "analyze", "render", "record", "replay"):
            assert "--force" in flags, path


@pytest.mark.parametrize(
    "argv, prog, words",
    [
        (["evolve", "--generation", "5"], "evolve", "unrecognized arguments: --generation 5"),
        (["evaluate", str(GENOTYPE), "--trial", "2"], "evaluate", "--trial 2"),
        (["postevaluate", str(GENOTYPE), "--ou", "x"], "postevaluate", "--ou"),
        (
            ["analyze", "sound", str(GENOTYPE), "--env", "L", "--out", "o", "--attempt", "2"],
            "analyze sound",
            "--attempt 2",
        ),  # fmt: skip
        (
            ["record", str(GENOTYPE), "--env", "L", "--out", "a.mcap", "--cycle", "3"],
            "record",
            "--cycle 3",
        ),  # fmt: skip
    ],
)
def test_abbreviations_are_refused_and_errors_name_the_subcommand(
    argv, prog, words, capsys, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert words in _one_line_error(capsys, prog)
    assert list(tmp_path.iterdir()) == []


def test_on_off_error_does_not_leak_a_function_name(capsys):
    assert main(["evaluate", str(GENOTYPE), "--noise", "maybe", "--cycles", "2"]) == 2
    err = _one_line_error(capsys, "evaluate")
    assert "--noise must be on or off, not 'maybe'" in err and "on_off" not in err


def test_os_errors_are_one_line_with_path_and_cause(tmp_path, capsys, monkeypatch):
    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system", str(tmp_path / "out" / "x.mcap"))

    monkeypatch.setattr("swarmjoco.recording.write_mcap", read_only)
    argv = ["record", str(GENOTYPE), "--env", "L", "--out", str(tmp_path / "x.mcap")]
    assert main([*argv, "--cycles", "2"]) == 2
    err = _one_line_error(capsys, "record")
    assert err.endswith(f"{tmp_path / 'out' / 'x.mcap'}: read-only file system"), err
    assert "Errno" not in err
    # and an output folder that cannot be written is refused before any work
    monkeypatch.setattr(sio.tempfile, "mkdtemp", read_only)
    with pytest.raises(sio.OutputError, match="cannot write.*read-only file system"):
        sio.check_output_folder(tmp_path / "new", ["a.png"])
    assert not (tmp_path / "new").exists()


# ----------------------------------------------------------------------------------------------
# Nothing written is destroyed
@pytest.mark.parametrize(
    "command, out_name, extra",
    [
        ("record", "old.mcap", ["--env", "L", "--cycles", "3"]),
        ("render", "old.mp4", ["--env", "L", "--cycles", "3"]),
    ],
)
def test_existing_output_file_is_refused_without_force(tmp_path, capsys, command, out_name, extra):
    out = tmp_path / out_name
    out.write_bytes(b"precious")
    assert main([command, str(GENOTYPE), "--out", str(out), *extra]) == 2
    err = _one_line_error(capsys, command)
    assert f"--out {out} exists: pass --force to replace it" in err
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out_name]


def test_record_force_replaces_atomically(tmp_path, capsys):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"precious")
    argv = ["record", str(GENOTYPE), "--env", "L", "--out", str(out), "--cycles", "3"]
    assert main([*argv, "--force"]) == 0
    assert out.read_bytes()[:5] == b"\x89MCAP"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap"]  # no temporary left


@pytest.mark.parametrize(
    "command, out_name, suffix, extra",
    [
        ("record", "victim.json", ".mcap", ["--env", "L"]),  # a genotype file, say
        ("record", "trial.mp4", ".mcap", ["--env", "L"]),
        ("render", "v.avi", ".mp4", ["--env", "L"]),
        ("render", "v", ".mp4", ["--env", "L"]),
    ],
)
def test_wrong_extension_is_refused(tmp_path, capsys, command, out_name, suffix, extra):
    out = tmp_path / out_name
    if out_name == "victim.json":
        shutil.copy(GENOTYPE, out)
    before = out.read_bytes() if out.exists() else None
    # --force does not make a wrong extension right
    argv = [command, str(GENOTYPE), "--out", str(out), "--cycles", "3", "--force", *extra]
    assert main(argv) == 2
    err = _one_line_error(capsys, command)
    assert f"the file name must end in {suffix}" in err
    assert (out.read_bytes() if out.exists() else None) == before


def _postevaluate(out: Path, *flags: str) -> int:
    argv = ["postevaluate", str(GENOTYPE), "--out", str(out), "--repeats", "1", "--cycles", "3",
            "--env", "L", "--workers", "1", "--quiet", *flags]  # fmt: skip
    return main(argv)


def test_postevaluate_refuses_to_overwrite_its_outputs(tmp_path, capsys):
    out = tmp_path / "pe"
    assert _postevaluate(out) == 0
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(first) == ["postevaluation.json", "success.png", "table1.md", "trials.csv"]
    capsys.readouterr()
    (out / "table1.md").write_text("my notes")
    assert _postevaluate(out, "--seed", "9") == 2
    err = _one_line_error(capsys, "postevaluate")
    assert "already holds postevaluation.json, table1.md, success.png, trials.csv" in err
    assert "--force" in err
    assert (out / "table1.md").read_text() == "my notes"
    assert (out / "trials.csv").read_bytes() == first["trials.csv"]
    assert _postevaluate(out, "--seed", "9", "--force") == 0
    assert (out / "table1.md").read_text() != "my notes"
    assert sorted(p.name for p in out.iterdir()) == sorted(first)


def test_a_folder_with_other_files_is_fine(tmp_path):
    out = tmp_path / "pe"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    assert _postevaluate(out) == 0
    assert (out / "notes.txt").read_text() == "keep"


def test_analyze_refuses_existing_outputs_and_replay_too(tmp_path, capsys):
    out = tmp_path / "a"
    out.mkdir()
    (out / "trajectory_L.png").write_bytes(b"old")
    argv = ["analyze", "trajectory", str(GENOTYPE), "--env", "L", "--out", str(out),
            "--cycles", "3", "--allow-failure"]  # fmt: skip
    assert main(argv) == 2
    assert "already holds trajectory_L.png: pass --force" in _one_line_error(
        capsys, "analyze trajectory"
    )
    assert (out / "trajectory_L.png").read_bytes() == b"old"
    assert main([*argv, "--force"]) == 0
    assert (out / "trajectory_L.png").read_bytes()[:4] == b"\x89PNG"
    # replay: a folder already holding its plots
    rec = tmp_path / "r.mcap"
    assert main(["record", str(GENOTYPE), "--env", "L", "--out", str(rec), "--cycles", "3"]) == 0
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "eta.png").write_bytes(b"old")
    capsys.readouterr()
    assert main(["replay", str(rec), "--out", str(plots)]) == 2
    assert "already holds eta.png" in _one_line_error(capsys, "replay")
    assert [p.name for p in plots.iterdir()] == ["eta.png"]


def test_output_checks_create_nothing(tmp_path):
    sio.check_output_folder(tmp_path / "a" / "b", ["x.json"])
    sio.check_output_file(tmp_path / "c" / "v.mp4", ".mp4")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "f").write_text("a file")
    with pytest.raises(sio.OutputError, match="exists and is not a folder"):
        sio.check_output_folder(tmp_path / "f", [])
    with pytest.raises(sio.OutputError, match="is a file, not a folder"):
        sio.check_output_folder(tmp_path / "f" / "sub", [])
    with pytest.raises(sio.OutputError, match="is a folder"):
        sio.check_output_file(tmp_path, ".mp4")


# ----------------------------------------------------------------------------------------------
# evaluate reproduces what evolution reported
@pytest.fixture(scope="module")
def evolved(tmp_path_factory) -> Path:
    """A short real evolution run; returns its run-00/best.json."""
    out = tmp_path_factory.mktemp("evo") / "tmp"
    argv = f"evolve --out {out} --population 6 --generations 2 --cycles 200 --workers 1 --quiet"
    assert main(argv.split()) == 0
    return out / "run-00" / "best.json"


def test_seeds_from_reproduces_the_generation_best_exactly(evolved, capsys):
    best = json.loads(evolved.read_text())
    assert len(best["trial_seeds"]) == 12 and best["config"]["task"]["cycles"] == 200
    capsys.readouterr()
    for flags in ([], ["--cycles", "200"]):  # the cycles read from the file, or given
        assert main(["evaluate", str(evolved), "--seeds-from", str(evolved), *flags]) == 0
        cap = capsys.readouterr()
        report = json.loads(cap.out)
        assert report["mean_fitness"] == best["fitness"]  # exactly, not approximately
        assert report["recorded_fitness"] == best["fitness"]
        assert report["config"]["cycles"] == 200
        trials = report["trials"]
        assert [t["seed"] for t in trials] == best["trial_seeds"]
        assert [t["env"] for t in trials] == ["L"] * 6 + ["R"] * 6
        assert "reproduces the recorded fitness" in cap.err and "exactly" in cap.err
    # 4,000 cycles instead of the run's 200 is another evaluation: said so, not hidden
    assert main(["evaluate", str(evolved), "--seeds-from", str(evolved), "--cycles", "201"]) == 0
    assert "differs from the recorded fitness" in capsys.readouterr().err


def test_seeds_from_refusals(tmp_path, capsys):
    assert main(["evaluate", str(GENOTYPE), "--seeds-from", str(GENOTYPE), "--seed", "3"]) == 2
    assert "--seeds-from fixes the trials: drop --seed" in _one_line_error(capsys, "evaluate")
    bad = tmp_path / "bad.json"
    for content, words in [
        ({"genes": [0.5] * 84}, 'no "trial_seeds" list'),
        ({"trial_seeds": [1, "2"]}, "trial seed '2' is not an integer"),
        ({"trial_seeds": [1, True]}, "trial seed True is not an integer"),
        ({"trial_seeds": [-1]}, "trial seed -1"),
    ]:
        bad.write_text(json.dumps(content))
        assert main(["evaluate", str(GENOTYPE), "--seeds-from", str(bad)]) == 2
        assert words in _one_line_error(capsys, "evaluate")


def test_evaluate_prints_a_human_summary_on_stderr(capsys):
    assert main(["evaluate", str(GENOTYPE), "--trials", "4", "--cycles", "30"]) == 0
    cap = capsys.readouterr()
    report = json.loads(cap.out)  # stdout stays pure JSON
    lines = cap.err.splitlines()
    fits = [t["fitness"] for t in report["trials"]]
    assert f"mean fitness {sum(fits) / 4:.2f} cm over 4 trials" in lines[0]
    left = sum(fits[:2]) / 2
    assert f"Env. L: 2 trials, mean {left:.2f} cm" in lines[1]
    ends = {t["end"] for t in report["trials"]}
    assert lines[2].startswith("  ends: ") and all(e in lines[2] for e in ends)
    assert "--seeds-from" in lines[3]  # the file records a generation's seeds: say how to rerun


def test_readme_commands_parse():
    """Every `swarmjoco ...` line of the README's command table parses as written."""
    table = (Path(__file__).parents[1] / "README.md").read_text()
    rows = [r for r in table.splitlines() if r.startswith("| `swarmjoco ")]
    assert len(rows) >= 7
    parser = cli.build_parser()
    for row in rows:
        cmd = row.split("`")[1].split()[1:]
        args, extra = parser.parse_known_args(cmd)
        assert not extra and callable(args.func), row


# ----------------------------------------------------------------------------------------------
# Errors in the user's words; the small points of a second hour (issue "Watching a group live")
def test_version(capsys):
    from swarmjoco import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"swarmjoco {__version__}"


@pytest.mark.parametrize(
    "flags, said",
    [
        (["--workers", "0"], "--workers must be >= 1, not 0"),
        (["--cpu-seconds", "0"], "--cpu-seconds must be > 0.0"),
        (["--population", "1"], "--population must be >= 2, not 1"),
        (["--generations", "0"], "--generations must be >= 1, not 0"),
        (["--validation-cycles", "0"], "--validation-cycles must be >= 1, not 0"),
        (["--cycles", "0"], "--cycles must be a positive integer, not 0"),
        (["--algorithm", "openai-es", "--population", "3"], "--population must be even"),
    ],
)
def test_evolve_errors_name_the_flag_typed(tmp_path, capsys, flags, said):
    assert main(["evolve", "--out", str(tmp_path / "ev"), *flags]) == 2
    assert f"evolve: error: {said}" in _one_line_error(capsys, "evolve")
    assert not (tmp_path / "ev").exists()


def test_evolve_config_errors_name_the_file(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text('population = "ten"\n')
    assert main(["evolve", "--out", str(tmp_path / "ev"), "--config", str(config)]) == 2
    err = _one_line_error(capsys, "evolve")
    assert f"error: {config}: population must be an integer, not 'ten'" in err


def test_a_small_population_gets_an_elitism_that_fits():
    from swarmjoco import evolution as evo
    from swarmjoco.commands.evolve import build_settings

    # the paper's elitism 3 needs at least 4 genotypes; below, the default keeps population - 1
    assert build_settings(None, {"population": 2}).params.elitism == 1
    assert build_settings(None, {"population": 4}).params.elitism == 3
    assert build_settings(None, {}).params.elitism == 3
    with pytest.raises(evo.EvolutionError, match=r"elitism must be in \[0, 3\], not 4"):
        evo.EvolutionParams(population=4, elitism=4)  # one set by hand is still checked


def test_the_api_names_an_unknown_config_field():
    from swarmjoco.api import Evaluator

    with pytest.raises(ValueError, match="config: unknown field 'cycle'; TaskConfig's: mode, "):
        Evaluator(config={"cycle": 4000})


def test_evolve_lists_champion_json_only_when_validation_made_one(tmp_path, capsys):
    base = ["evolve", "--population", "2", "--generations", "1", "--cycles", "5",
            "--workers", "1", "--quiet"]  # fmt: skip
    assert main([*base, "--out", str(tmp_path / "a"), "--validation-interval", "0"]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("outputs:")][0]
    assert "best.json" in line and "champion.json" not in line
    assert not (tmp_path / "a" / "run-00" / "champion.json").exists()
    assert main([*base, "--out", str(tmp_path / "b"), "--validation-cycles", "5",
                 "--validation-repeats", "1"]) == 0  # fmt: skip
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("outputs:")][0]
    assert "champion.json" in line and (tmp_path / "b" / "run-00" / "champion.json").exists()


def test_compare_and_genotype_errors_say_what_is_wrong(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "nothere"), "--out", str(tmp_path / "c")]) == 2
    assert _one_line_error(capsys, "compare").endswith("nothere: no such folder")
    empty = tmp_path / "empty.json"
    empty.write_text("\n")
    assert main(["evaluate", str(empty)]) == 2
    assert "empty.json: empty file" in _one_line_error(capsys, "evaluate")


def test_readme_outputs_go_under_runs_and_analyses_run_on_the_demo():
    table = (Path(__file__).parents[1] / "README.md").read_text()
    rows = [r.split("`")[1] for r in table.splitlines() if r.startswith("| `swarmjoco ")]
    for cmd in rows:
        words = cmd.split()
        if "--out" in words:  # nothing lands in the repository's root
            assert words[words.index("--out") + 1].startswith("runs/"), cmd
        if words[1] == "replay":
            assert words[2].startswith("runs/"), cmd
        if words[1:3] in (["analyze", "sound"], ["analyze", "trajectory"]):
            # the demo evolution's best.json has no successful trial to analyse
            assert "--allow-failure" in words, cmd
    ignored = (Path(__file__).parents[1] / ".gitignore").read_text().split()
    assert "runs/" in ignored

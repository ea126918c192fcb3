"""Library errors name the parameters a caller passed; the commands say them as their flags.

The same bad input through a library function reads `out`, `force=True`, `seeds_from`...; through
the command it reads `--out`, `--force`, `--seeds-from`, as it always has. The errors keep their
parameters across pickling (worker processes, Dask) and when another error wraps them.
"""

from __future__ import annotations

import json
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from swarmjoco import evolution as evo
from swarmjoco import io as sio
from swarmjoco import task as tk
from swarmjoco.analysis import disruption, trajectory
from swarmjoco.argv import error_line
from swarmjoco.cli import main
from swarmjoco.errors import Param, ParameterError, parts
from swarmjoco.evaluation import SeedsFileError, evaluation_trials, read_recorded_seeds
from swarmjoco.reproduction import ReproductionError

GENOTYPE = Path(__file__).parent / "data" / "long_seed1_gen89.json"


def _error(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


# ----------------------------------------------------------------------------------------------
# The error type
def test_a_parameter_is_said_by_its_name_or_by_the_caller_words():
    exc = ParameterError(Param("out"), " a.mp4 exists: pass ", Param("force", True), " to go")
    assert str(exc) == "out a.mp4 exists: pass force=True to go"
    assert exc.names == ("out", "force")
    assert exc.say({"out": "--out", "force": "--force"}) == "--out a.mp4 exists: pass --force to go"
    assert exc.say({"out": "-o"}) == "-o a.mp4 exists: pass force=True to go"  # force: its name
    assert isinstance(exc, ValueError)  # caught where the library's input errors are


def test_a_plain_message_is_unchanged_and_braces_in_values_are_kept():
    assert str(ParameterError("cycles must be >= 1, not 0")) == "cycles must be >= 1, not 0"
    assert ParameterError("x").names == ()
    exc = ParameterError(Param("out"), " {run}/x.json: exists")  # user text, not a template
    assert str(exc) == "out {run}/x.json: exists"
    assert error_line(exc) == "--out {run}/x.json: exists"


def test_the_command_flags_of_parameters_whose_names_differ():
    exc = ParameterError(
        "try ", Param("n_trials"), ", ", Param("labels"), ", ", Param("restart", True), ", ",
        Param("require_success", False), ", ", Param("cpu_seconds"),
    )  # fmt: skip
    assert str(exc) == "try n_trials, labels, restart=True, require_success=False, cpu_seconds"
    assert error_line(exc) == "try --trials, --label, --force, --allow-failure, --cpu-seconds"


@pytest.mark.parametrize(
    "exc",
    [
        ParameterError(Param("out"), " x: exists: pass ", Param("force", True)),
        sio.OutputError(Param("out"), " x.mp4 is a folder"),
        evo.EvolutionError("run 'a': ", Param("out"), " r exists and is not a folder"),
        SeedsFileError(Param("seeds_from"), " b.json: no such file"),
        ReproductionError("step films: ", Param("out"), " v exists"),
        evo.EvolutionError("population must be >= 2, not 1"),
    ],
    ids=lambda e: type(e).__name__,
)
def test_errors_pickle_with_their_parameters(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and back.args == exc.args
    assert str(back) == str(exc) and error_line(back) == error_line(exc)
    reader, writer = multiprocessing.Pipe(duplex=False)  # what a worker's pipe does to it
    writer.send(exc)
    got = reader.recv()
    assert type(got) is type(exc) and error_line(got) == error_line(exc)


def test_an_error_raised_in_a_worker_process_comes_back_with_its_parameters(tmp_path):
    out = tmp_path / "old.mp4"
    out.write_bytes(b"precious")
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        exc = pool.submit(sio.check_output_file, out, ".mp4").exception(timeout=120)
    assert type(exc) is sio.OutputError
    assert str(exc) == f"out {out} exists: pass force=True to replace it"
    assert error_line(exc) == f"--out {out} exists: pass --force to replace it"


def test_a_wrapping_error_keeps_the_parameters_of_the_one_it_wraps():
    inner = sio.OutputError(Param("out"), " o already holds a.csv: pass ", Param("force", True))
    outer = evo.EvolutionError("run 'a': ", *parts(inner))
    assert str(outer) == "run 'a': out o already holds a.csv: pass force=True"
    assert error_line(outer) == "run 'a': --out o already holds a.csv: pass --force"
    assert parts(ValueError("plain")) == ("plain",)


# ----------------------------------------------------------------------------------------------
# The same bad input through the library and through the command
def test_output_file_exists_library_and_command(tmp_path, capsys):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"precious")
    with pytest.raises(sio.OutputError) as exc:
        sio.check_output_file(out, ".mcap")
    assert str(exc.value) == f"out {out} exists: pass force=True to replace it"
    assert main(["record", str(GENOTYPE), "--env", "L", "--out", str(out), "--cycles", "3"]) == 2
    assert _error(capsys, "record") == (
        f"swarmjoco record: error: --out {out} exists: pass --force to replace it"
    )
    assert out.read_bytes() == b"precious"


def test_output_folder_holds_files_library(tmp_path):
    (tmp_path / "a.csv").write_text("kept")
    with pytest.raises(sio.OutputError) as exc:
        sio.check_output_folder(tmp_path, ["a.csv", "b.png"])
    assert str(exc.value) == (
        f"out {tmp_path} already holds a.csv: pass force=True to replace it, or choose another out"
    )
    assert error_line(exc.value) == (
        f"--out {tmp_path} already holds a.csv: pass --force to replace it, or choose another --out"
    )
    with pytest.raises(sio.OutputError, match=r"^video .* exists and is not a folder$"):
        sio.check_writable_folder(tmp_path / "a.csv", param="video")


def test_seeds_file_missing_library_and_command(tmp_path, capsys):
    missing = tmp_path / "best.json"
    with pytest.raises(SeedsFileError) as exc:
        read_recorded_seeds(missing)
    assert str(exc.value) == f"seeds_from {missing}: no such file"
    assert main(["evaluate", str(GENOTYPE), "--seeds-from", str(missing)]) == 2
    said = _error(capsys, "evaluate")
    assert said == f"swarmjoco evaluate: error: --seeds-from {missing}: no such file"


def test_evaluation_trials_name_their_parameters():
    with pytest.raises(ParameterError) as exc:
        evaluation_trials(0, seed=0)
    assert str(exc.value) == "n_trials must be at least 1, not 0"
    assert error_line(exc.value) == "--trials must be at least 1, not 0"
    with pytest.raises(ParameterError, match=r"^env must be L, R or both, not 'X'$"):
        evaluation_trials(2, seed=0, env="X")


def test_disruption_test_name_library():
    with pytest.raises(ParameterError) as exc:
        disruption.disruption_conditions("C")
    assert str(exc.value) == "test must be A, B or iid, not 'C'"
    assert error_line(exc.value) == "--test must be A, B or iid, not 'C'"


def test_no_successful_trial_library_and_command(tmp_path, capsys):
    genes = np.asarray(json.loads(GENOTYPE.read_text())["genes"])
    with pytest.raises(ParameterError) as exc:
        trajectory.trajectory_analysis(genes, "L", attempts=1, config=tk.postevaluation_config(5))
    assert str(exc.value).endswith(
        "; try more attempts, another seed, or require_success=False to analyse the first trial"
    )
    out = tmp_path / "t"
    argv = ["analyze", "trajectory", str(GENOTYPE), "--env", "L", "--out", str(out),
            "--cycles", "5", "--attempts", "1"]  # fmt: skip
    assert main(argv) == 2
    assert _error(capsys, "analyze trajectory").endswith(
        "; try more --attempts, another --seed, or --allow-failure to analyse the first trial"
    )
    assert not out.exists()


def test_evolution_out_that_is_a_file_library_and_command(tmp_path, capsys):
    f = tmp_path / "runs"
    f.write_text("not a folder")
    with pytest.raises(evo.EvolutionError) as exc:
        evo.prepare(f, evo.build_settings(None, {"generations": 1}))
    assert str(exc.value) == f"out {f} exists and is not a folder"
    assert main(["evolve", "--out", str(f), "--generations", "1", "--quiet"]) == 2
    said = _error(capsys, "evolve")
    assert said == f"swarmjoco evolve: error: --out {f} exists and is not a folder"
    assert f.read_text() == "not a folder"


def test_reassignment_cycle_names_cycles():
    from swarmjoco.analysis.reassign import reassignment_test

    with pytest.raises(ParameterError) as exc:
        reassignment_test(np.full(84, 0.5), None, cycle=50, config=tk.postevaluation_config(10))
    assert str(exc.value) == "the change cycle must be in 1..10 (config.cycles), not 50"
    assert error_line(exc.value) == "the change cycle must be in 1..10 (--cycles), not 50"

"""The machine and stack a run records; a resume elsewhere is allowed, said, same identity."""

from __future__ import annotations

import platform
from importlib import metadata

import mujoco
import numpy as np

from swarmjoco import evolution as evo
from swarmjoco import machine as mc
from swarmjoco.evolution import run as run_module

TINY = dict(population=6, cycles=30, seed=7, validation_interval=0.0)


def tiny(**kw) -> evo.Settings:
    return evo.build_settings(None, {**TINY, **kw})


def test_machine_names_the_cpu_python_and_installed_versions():
    here = mc.machine()
    assert isinstance(here["cpu"], str) and here["cpu"]
    assert here["python"] == platform.python_version()
    assert here["arch"] == platform.machine()
    assert here["packages"]["mujoco"] == mujoco.__version__
    assert here["packages"]["numpy"] == np.__version__
    assert here["packages"]["deap"] == metadata.version("deap")
    assert "pip" not in here["packages"]


def test_differences_name_each_change():
    a = {"cpu": "Intel Xeon", "arch": "x86_64", "python": "3.11.7",
         "packages": {"numpy": "2.3.5", "mujoco": "4.0.1", "old": "1"}}  # fmt: skip
    b = {"cpu": "AMD EPYC", "arch": "x86_64", "python": "3.11.7",
         "packages": {"numpy": "2.4.6", "mujoco": "4.0.1", "new": "2"}}  # fmt: skip
    assert mc.differences(a, a) == []
    assert mc.differences(a, b) == [
        "cpu 'Intel Xeon' there, 'AMD EPYC' here",
        "new absent there, 2 here",
        "numpy 2.3.5 there, 2.4.6 here",
        "old 1 there, absent here",
    ]


def test_a_run_records_its_machine_in_the_checkpoint_and_log(tmp_path):
    evo.evolve(tmp_path, tiny(generations=2), progress=False)
    st = evo.load_checkpoint(tmp_path / "run-00" / evo.CHECKPOINT)
    assert st.machines == [{"generation": 0, "machine": mc.machine()}]
    lines = evo.read_log(tmp_path / "run-00" / evo.LOG)
    assert lines[0]["session"] == {"machine": mc.machine()}
    assert "session" not in lines[1]
    # a resume on the same machine records nothing new but the session's first line
    evo.evolve(tmp_path, tiny(generations=3), progress=False)
    st = evo.load_checkpoint(tmp_path / "run-00" / evo.CHECKPOINT)
    assert len(st.machines) == 1
    assert evo.read_log(tmp_path / "run-00" / evo.LOG)[2]["session"] == {"machine": mc.machine()}


def test_resume_on_another_machine_goes_on_and_says_so(tmp_path, monkeypatch, capsys):
    evo.evolve(tmp_path / "ref", tiny(generations=3), progress=False)
    evo.evolve(tmp_path / "cut", tiny(generations=2), progress=False)
    run = tmp_path / "cut" / "run-00"
    identity = evo.load_checkpoint(run / evo.CHECKPOINT).identity
    here = mc.machine()
    elsewhere = {**here, "cpu": "Another CPU",
                 "packages": {**here["packages"], "numpy": "0.0.1"}}  # fmt: skip
    monkeypatch.setattr(run_module, "machine", lambda: elsewhere)
    capsys.readouterr()
    res = evo.evolve(tmp_path / "cut", tiny(generations=3), progress=False)
    assert res[0].generations == 3
    err = capsys.readouterr().err
    assert f"note: {run} ran on another machine or stack until generation 2" in err
    assert f"cpu {here['cpu']!r} there, 'Another CPU' here" in err
    assert f"numpy {np.__version__} there, 0.0.1 here" in err
    st = evo.load_checkpoint(run / evo.CHECKPOINT)
    assert st.identity == identity  # the run stays the same run
    assert st.machines == [
        {"generation": 0, "machine": here},
        {"generation": 2, "machine": elsewhere},
    ]
    session = evo.read_log(run / evo.LOG)[2]["session"]
    assert session["machine"] == elsewhere and len(session["changed"]) == 2
    # (really the same machine here, so the numbers are still the uninterrupted run's)
    ref = evo.read_log(tmp_path / "ref" / "run-00" / evo.LOG)
    assert [d["best"] for d in evo.read_log(run / evo.LOG)] == [d["best"] for d in ref]


def test_a_run_from_before_machines_were_recorded_resumes(tmp_path, capsys):
    evo.evolve(tmp_path, tiny(generations=1), progress=False)
    path = tmp_path / "run-00" / evo.CHECKPOINT
    st = evo.load_checkpoint(path)
    st.machines = []  # as the checkpoints written before this field
    evo.save_checkpoint(path, st)
    capsys.readouterr()
    evo.evolve(tmp_path, tiny(generations=2), progress=False)
    assert "note:" not in capsys.readouterr().err
    session = evo.read_log(tmp_path / "run-00" / evo.LOG)[1]["session"]
    assert session["earlier"].startswith("not recorded")
    assert evo.load_checkpoint(path).machines == [{"generation": 1, "machine": mc.machine()}]

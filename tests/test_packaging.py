"""The wheel is the whole package: every module and the MJCF, found from any folder.

The suite runs on an editable install, which reads the checkout; a user's `pip install` reads
only the wheel. So the wheel is built here as .ci/wheel-smoke builds it (`pip wheel --no-deps
--no-build-isolation`, the environment's own setuptools), from a clean copy of what the build
reads (nothing stale under build/ can slip in, nothing is written to the checkout), and its
files are listed against the source tree. .ci/wheel-smoke then installs it in a fresh
environment and runs the commands outside the checkout.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import swarmjoco
from swarmjoco import scene as sc

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "swarmjoco"
BUILD_INPUTS = ("pyproject.toml", "README.md")


def source_files() -> set[str]:
    """What the wheel must hold, as paths from the repository root: every file of the package
    (its modules, the MJCF under swarmjoco/models/ and any other data), bytecode and hidden
    files aside."""
    out = set()
    for path in PACKAGE.rglob("*"):
        rel = path.relative_to(ROOT)
        if not path.is_file() or "__pycache__" in rel.parts or path.suffix == ".pyc":
            continue
        if any(part.startswith(".") for part in rel.parts):
            continue
        out.add(rel.as_posix())
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(PACKAGE, src / "swarmjoco", ignore=shutil.ignore_patterns("__pycache__"))
    for name in BUILD_INPUTS:
        shutil.copy(ROOT / name, src / name)
    cmd = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation"]
    proc = subprocess.run([*cmd, "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    (found,) = (tmp / "dist").glob("swarmjoco-*.whl")
    return found


def test_the_wheel_holds_every_module_and_model_file(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = {n for n in z.namelist() if not n.endswith("/")}
    shipped = {n for n in names if n.startswith("swarmjoco/")}
    expected = source_files()
    missing, extra = sorted(expected - shipped), sorted(shipped - expected)
    assert not missing, f"in the source tree but not in the wheel (pyproject.toml): {missing}"
    assert not extra, f"in the wheel but not in the source tree: {extra}"
    # what the package cannot run without, named, in case the source tree itself lost it
    assert {"swarmjoco/cli.py", "swarmjoco/benchmarks/__init__.py"} <= shipped
    assert {f"swarmjoco/models/{f}" for f in ("robot.xml", "arena.xml", "scene.xml")} <= shipped
    # and nothing else at the top level but its metadata
    assert {n.split("/")[0] for n in names - shipped} == {
        f"swarmjoco-{swarmjoco.__version__}.dist-info"
    }


def test_the_wheel_installs_the_command(wheel):
    dist_info = f"swarmjoco-{swarmjoco.__version__}.dist-info"
    with zipfile.ZipFile(wheel) as z:
        entry_points = z.read(f"{dist_info}/entry_points.txt").decode()
        metadata = z.read(f"{dist_info}/METADATA").decode()
    assert "swarmjoco = swarmjoco.cli:main" in entry_points
    assert f"Version: {swarmjoco.__version__}" in metadata.splitlines()


def test_the_models_are_the_packages_own_data(monkeypatch, tmp_path):
    monkeypatch.delenv("SWARMJOCO_MODELS", raising=False)
    here = Path(swarmjoco.__file__).resolve().parent  # the checkout's, in an editable install
    assert sc.models_dir().resolve() == here / "models"
    files = {p.name for p in sc.models_dir().glob("*.xml")}
    assert files == {"arena.xml", "robot.xml", "scene.xml"}
    # another folder on request, and a message that says how to fix a wrong one
    monkeypatch.setenv("SWARMJOCO_MODELS", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="set SWARMJOCO_MODELS to a folder holding"):
        sc.models_dir()

"""No reaching into another package's privates from swarmjoco/ or scripts/ (issue 36).

Read from the source with `ast` (nothing is imported). A private access is `X._name` (a leading
underscore, not a dunder), `getattr(X, "_name")` (and hasattr, setattr, delattr) or an import of
a private module or name of another package (`from numpy._core import ...`), where `_name` is
not a name the project itself defines: a function, class, argument, keyword, import alias, or an
assignment target (`self._x = ...`, a module's `_X = ...`). `self._x` and `cls._x` are always
the project's own. So `model._address` (MuJoCo's) is flagged, `engine._light` (swarmjoco's
Engine) is not.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("swarmjoco", "scripts")
PROJECT_PACKAGE = "swarmjoco"

# documented public API whose name happens to start with an underscore
PUBLIC_UNDERSCORE = {("os", "_exit")}  # os._exit: Python docs, os, Process Management

# Known and not yet replaced, each with why: (file, name) -> reason. The test fails when one goes
# away, so that the entry is dropped with it.
KNOWN: dict[tuple[str, str], str] = {
    ("swarmjoco/evolution/checkpoint.py", "_Unpickler"): (
        "the restricted unpickler of pycma's state overrides the pure-Python unpickler's "
        "opcode table (REDUCE, NEWOBJ), which pickle.Unpickler does not expose; replacing it "
        "needs another checkpoint format for CMA-ES that still reads the committed runs"
    ),
}


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def own_names(trees: list[ast.AST]) -> set[str]:
    """Every underscore name an object of the project's may have as an attribute: its classes'
    methods and class attributes, the targets of attribute assignments (`self._x = ...`) and
    keywords (`set_defaults(_parser=...)`). A module's own functions and globals are not among
    them: `envs._actions` is the project's when `envs` is one of its modules (`_bound_modules`),
    but `parser._actions` is argparse's."""
    out: set[str] = set()
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                        out.add(item.name)
                    targets = item.targets if isinstance(item, ast.Assign) else []
                    if isinstance(item, ast.AnnAssign):
                        targets = [item.target]
                    out.update(t.id for t in targets if isinstance(t, ast.Name))
            elif isinstance(node, ast.keyword) and node.arg is not None:
                out.add(node.arg)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                out.add(node.attr)
    return {name for name in out if _is_private(name)}


def _foreign_module(module: str | None, level: int) -> bool:
    return level == 0 and module is not None and module.split(".")[0] != PROJECT_PACKAGE


def _bound_modules(tree: ast.AST) -> dict[str, bool]:
    """Names a module's imports bind -> whether they are the project's (True) or another
    package's (False)."""
    out: dict[str, bool] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.asname or alias.name.split(".")[0]
                out[name] = not _foreign_module(alias.name, 0)
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:
                out[alias.asname or alias.name] = not _foreign_module(node.module, node.level)
    return out


def private_accesses(tree: ast.AST, own: set[str]) -> list[tuple[int, str]]:
    """(line, what) of every access in `tree` to a private name the project does not define."""
    bound = _bound_modules(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            base = node.value
            name = base.id if isinstance(base, ast.Name) else None
            if name in ("self", "cls") or (name, node.attr) in PUBLIC_UNDERSCORE:
                continue
            if name in bound:  # a module's (or a class's) imported by this file
                if not bound[name]:
                    found.append((node.lineno, node.attr))
            elif node.attr not in own:
                found.append((node.lineno, node.attr))
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("getattr", "hasattr", "setattr", "delattr")
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
            and _is_private(node.args[1].value)
            and node.args[1].value not in own
        ):
            found.append((node.lineno, node.args[1].value))
        elif isinstance(node, ast.ImportFrom) and _foreign_module(node.module, node.level):
            parts = [*(node.module or "").split("."), *(a.name for a in node.names)]
            found += [(node.lineno, p) for p in parts if _is_private(p)]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if _foreign_module(alias.name, 0):
                    found += [(node.lineno, p) for p in alias.name.split(".") if _is_private(p)]
    return sorted(found)


def _sources() -> dict[str, ast.AST]:
    out = {}
    for folder in SCANNED:
        for path in sorted((ROOT / folder).rglob("*.py")):
            out[path.relative_to(ROOT).as_posix()] = ast.parse(path.read_text(encoding="utf-8"))
    return out


def test_no_module_reaches_into_another_packages_privates() -> None:
    sources = _sources()
    own = own_names(list(sources.values()))
    hits = [
        (f, line, name) for f, tree in sources.items() for line, name in private_accesses(tree, own)
    ]
    bad = [f"{f}:{line}: {name}" for f, line, name in hits if (f, name) not in KNOWN]
    assert not bad, "private names of other packages (use the owner's public API):\n" + "\n".join(
        bad
    )
    gone = [key for key in KNOWN if key not in {(f, name) for f, _, name in hits}]
    assert not gone, f"no longer found, drop from KNOWN: {gone}"


SAMPLE = """
import os
import mujoco
import numpy as np
from numpy._core import multiarray
from swarmjoco import engine as en


def _helper():
    pass


class Mine:
    def __init__(self):
        self._cache = {}

    def read(self, other):
        return other._cache, self._missing


def key(model: mujoco.MjModel, pool):
    getattr(pool, "_processes", None)
    getattr(pool, "_cache")
    os._exit(1)
    np._core, en._light, pool._helper
    return model._address, model.__class__
"""


def test_the_scanner_flags_foreign_privates_and_passes_the_projects_own() -> None:
    tree = ast.parse(SAMPLE)
    found = private_accesses(tree, own_names([tree]))
    # the private module of numpy (imported and as an attribute), the pool's _processes, a
    # module-level function's name on an object, MuJoCo's _address; not self._missing,
    # other._cache (Mine's), en._light (a module of the project's), os._exit, __class__
    assert found == [
        (5, "_core"),
        (22, "_processes"),
        (25, "_core"),
        (25, "_helper"),
        (26, "_address"),
    ]

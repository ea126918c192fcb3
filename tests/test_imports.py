"""The package's import structure: no import cycles, no module reaching into another's privates.

Read from the source with `ast` (nothing is imported). An edge A -> B is a module-level import in
A of module B: `import swarmjoco.B`, `from swarmjoco import B` (B a module or a package) and
`from swarmjoco.B import name` (name not itself a module). Imports inside functions are not
edges: they run when the function is called, after every module has loaded, which is how the
package defers MuJoCo and matplotlib and lets a lower layer call up (parallel -> engine); those
under `if TYPE_CHECKING:` never run. A package's `__init__` is not added as an edge of importing
one of its submodules (Python has the parent in sys.modules, half-initialised, before the
child runs), so only cycles that would fail or see half-made modules count.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "swarmjoco"


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its own name)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _type_checking(node: ast.stmt) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level(body: list[ast.stmt]):
    """The import statements that run when the module is imported (not in functions or
    classes' methods, not under `if TYPE_CHECKING:`)."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        elif isinstance(node, ast.If) and not _type_checking(node):
            yield from _module_level(node.body + node.orelse)
        elif isinstance(node, ast.Try):
            handlers = [s for h in node.handlers for s in h.body]
            yield from _module_level(node.body + handlers + node.orelse + node.finalbody)
        elif isinstance(node, ast.With):
            yield from _module_level(node.body)


def _imported(node: ast.Import | ast.ImportFrom, here: str, modules: dict) -> list[str]:
    """The package's modules an import statement in module `here` names."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in modules]
    base = node.module or ""
    if node.level:  # relative: from the package of `here`
        pkg = here if modules[here].name == "__init__.py" else here.rpartition(".")[0]
        for _ in range(node.level - 1):
            pkg = pkg.rpartition(".")[0]
        base = f"{pkg}.{base}" if base else pkg
    out = []
    for a in node.names:
        sub = f"{base}.{a.name}"
        if sub in modules:
            out.append(sub)
        elif base in modules:
            out.append(base)
    return out


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in _module_level(tree.body):
            graph[name].update(m for m in _imported(node, name, modules) if m != name)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph as a list of nodes (first == last), or None."""
    colour = dict.fromkeys(graph, 0)  # 0 unseen, 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        colour[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if colour.get(nxt, 2) == 1:
                return path[path.index(nxt) :] + [nxt]
            if colour.get(nxt) == 0 and (found := visit(nxt)):
                return found
        path.pop()
        colour[node] = 2
        return None

    for node in sorted(graph):
        if colour[node] == 0 and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle_and_only_a_cycle():
    # hand-made graphs: a -> b -> c -> a is a cycle; a diamond a -> b, a -> c, b -> d, c -> d is not
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"d"}, "c": {"d"}, "d": set()}) is None


def test_the_graph_sees_module_level_imports_and_not_function_level_ones():
    graph = import_graph()
    # module level: the engine imports the task; the evaluation imports the trial path
    assert "swarmjoco.task" in graph["swarmjoco.engine"]
    assert "swarmjoco.parallel" in graph["swarmjoco.evolution.generation"]
    # parallel imports the engine only inside its functions (and under TYPE_CHECKING)
    assert "swarmjoco.engine" not in graph["swarmjoco.parallel"]
    assert len(graph) > 40  # every module was read


def test_the_package_has_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def private_uses() -> list[str]:
    """`alias._name` where alias is another of the package's modules, and `from module import
    _name`, in the package's modules (dunders are not private)."""
    modules = _modules()
    found = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in modules and a.asname:
                        aliases[a.asname] = a.name
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    if sub in modules:
                        aliases[a.asname or a.name] = sub
                    elif node.module in modules and _private(a.name):
                        if node.module.rpartition(".")[0] != name:  # a package's own submodule
                            found.append(f"{name}: from {node.module} import {a.name}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and aliases[node.value.id] != name
                and _private(node.attr)
            ):
                found.append(f"{name}: {node.value.id}.{node.attr}")
    return found


def _private(attr: str) -> bool:
    return attr.startswith("_") and not attr.startswith("__")


def test_no_module_uses_another_modules_private_names():
    assert private_uses() == []

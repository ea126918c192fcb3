"""The package's import structure: its layers, no import cycles, no module reaching into
another's privates.

Read from the source with `ast` (nothing is imported). An edge A -> B is an import in A of
module B: `import swarmjoco.B`, `from swarmjoco import B` (B a module or a package) and
`from swarmjoco.B import name` (name not itself a module). Module-level imports run when the
module loads; imports inside functions run when the function is called, which is how the
package defers MuJoCo, numba and matplotlib: they are edges of the structure too, so that a
function-local import cannot hide a call up a layer. Imports under `if TYPE_CHECKING:` never
run and are not edges. A package's `__init__` is not added as an edge of importing one of its
submodules (Python has the parent in sys.modules, half-initialised, before the child runs).

The layers, top down (LAYERS): the commands (argument parsing, printing), the orchestration
(plans, study, reproduction: many jobs and their records), the jobs (one command's work as a
library call, and the command lines rendered from its values), and the core (the model, the
engine, the search, the analyses). A module imports from its own layer or those below it,
never from one above, and the whole graph (module-level and function-local imports) has no
cycle.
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


def _all_levels(tree: ast.Module):
    """Every import statement that can run: at module level and inside functions and classes,
    not under `if TYPE_CHECKING:`."""
    skipped = {
        id(s)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and _type_checking(node)
        for stmt in node.body
        for s in ast.walk(stmt)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in skipped:
            yield node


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


def import_graph(functions: bool = False) -> dict[str, set[str]]:
    """The edges of module-level imports; with `functions`, of function-local ones too."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        statements = _all_levels(tree) if functions else _module_level(tree.body)
        for node in statements:
            graph[name].update(m for m in _imported(node, name, modules) if m != name)
    return graph


# The layers, top first: a module's layer is that of the longest prefix listed here (the core
# holds every other module).
LAYERS = (
    ("commands", ("swarmjoco.cli", "swarmjoco.__main__", "swarmjoco.commands")),
    ("orchestration", ("swarmjoco.plan", "swarmjoco.plan_reproduction", "swarmjoco.reproduction")),
    ("jobs", ("swarmjoco.jobs", "swarmjoco.argv")),
)


def layer(module: str) -> int:
    """0 for the commands, 1 the orchestration, 2 the jobs, 3 the core."""
    for i, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return i
    return len(LAYERS)


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """The edges from a module to one of a higher layer."""
    return sorted(f"{a} -> {b}" for a, bs in graph.items() for b in bs if layer(b) < layer(a))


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


def test_the_graph_with_functions_sees_function_local_imports():
    graph = import_graph(functions=True)
    # parallel imports the engine inside its functions; the CLI the package for its version
    assert "swarmjoco.engine" in graph["swarmjoco.parallel"]
    assert "swarmjoco" in graph["swarmjoco.cli"]
    # the evolve job imports the evolution (DEAP, pycma, pyribs) only when it runs
    assert "swarmjoco.evolution" in graph["swarmjoco.jobs.evolution"]
    assert "swarmjoco.evolution" not in import_graph()["swarmjoco.jobs.evolution"]


def test_the_layers_are_read_as_written():
    assert [layer(m) for m in ("swarmjoco.commands.evolve", "swarmjoco.plan",
                               "swarmjoco.jobs", "swarmjoco.engine")] == [0, 1, 2, 3]  # fmt: skip
    # hand-made: a core module importing a job goes up; a command importing the core does not
    graph = {"swarmjoco.engine": {"swarmjoco.jobs"}, "swarmjoco.cli": {"swarmjoco.task"}}
    assert upward_imports(graph) == ["swarmjoco.engine -> swarmjoco.jobs"]


def test_the_package_has_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_no_cycle_even_through_function_local_imports():
    cycle = find_cycle(import_graph(functions=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_no_module_imports_from_a_layer_above_its_own():
    assert upward_imports(import_graph(functions=True)) == []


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

"""The imports of ocra_drake/ run one way: no cycle, and no module imports from a layer above its
own (docs/architecture.md). Read from the source (ast), nothing is executed."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

LIBRARY = Path(__file__).resolve().parents[1] / "ocra_drake"

#: The layers, lowest first: a module may import its own layer and those below. A module is
#: in the layer of the longest prefix that names it (``taskset.__main__``, the validator
#: command, sits with the commands, above the server; the rest of ``taskset`` below it).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "foundation",
        (
            "_package",
            "balance",
            "cli",
            "config",
            "config_yaml",
            "data",
            "exceptions",
            "executors",
            "model",
            "parameters",
            "registry",
            "rotations",
            "terms",
        ),
    ),
    ("systems", ("constraints", "filters", "robots", "sensors", "tasks", "trajectories")),
    ("controllers", ("controllers",)),
    ("task sets", ("taskset",)),
    ("server", ("server",)),
    ("clients", ("clients", "connections", "references", "support")),
    (
        "commands",
        ("bench", "bench_peers", "new_client", "robustness", "sim", "sweep", "taskset.__main__"),
    ),
)


def compiled_modules(library: Path) -> set[str]:
    """Dotted names of the compiled extensions (built, or their C++ source): leaves."""
    names = set()
    for path in library.rglob("*"):
        if path.suffix in (".so", ".pyd", ".cpp"):
            parts = [library.name, *path.relative_to(library).parts]
            parts[-1] = parts[-1].split(".")[0]
            names.add(".".join(parts))
    return names


def module_files(library: Path) -> dict[str, Path]:
    """Dotted module name → its file, for every module of the package."""
    modules = {}
    for path in sorted(library.rglob("*.py")):
        parts = [library.name, *path.relative_to(library).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST):
    """Every import statement that runs (inside functions too; not under TYPE_CHECKING)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from (i for child in node.orelse for i in _imports_of(child))
            continue
        yield from _imports_of(node)


def _imports_of(node: ast.AST):
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    else:
        yield from _imports(node)


def import_graph(library: Path) -> dict[str, set[str]]:
    """Module → the package's modules its imports execute.

    ``import a.b.c`` (or ``from a.b import c``) executes ``a.b.c`` and the ``__init__`` of
    each package on the way that is not also a package of the importer; a name that is
    not a module (a class, a compiled extension) stands for the module it comes from.
    """
    modules = module_files(library)
    compiled = compiled_modules(library)
    root = library.name
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        own_packages = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
        targets: set[str] = set()
        for node in _imports(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                wanted = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                wanted = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in {*modules, *compiled} else base
                    for a in node.names
                ]
            for module in wanted:
                if module in compiled or not (module == root or module.startswith(root + ".")):
                    continue
                while module not in modules:
                    module = module.rpartition(".")[0]
                parts = module.split(".")
                for i in range(2, len(parts) + 1):
                    step = ".".join(parts[:i])
                    if step != name and (step == module or step not in own_packages):
                        targets.add(step)
        graph[name] = targets
    return graph


def layer_of(module: str) -> int:
    """The index in LAYERS of a module (``ocra_drake.x.y``)."""
    local = module.split(".", 1)[1] if "." in module else ""
    matches = [
        (len(prefix), index)
        for index, (_, prefixes) in enumerate(LAYERS)
        for prefix in prefixes
        if local == prefix or local.startswith(prefix + ".")
    ]
    if not matches:
        raise KeyError(module)
    return max(matches)[1]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for successor in sorted(graph.get(node, ())):
            if state.get(successor) == 1:
                return [*path[path.index(successor) :], successor]
            if successor not in state:
                cycle = visit(successor)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


@pytest.fixture(scope="module")
def graph():
    return import_graph(LIBRARY)


def test_every_module_has_a_layer(graph):
    unplaced = []
    for module in graph:
        if module == LIBRARY.name:
            continue
        try:
            layer_of(module)
        except KeyError:
            unplaced.append(module)
    assert not unplaced, f"place these modules in a layer of LAYERS: {unplaced}"


def test_the_imports_have_no_cycle(graph):
    assert graph["ocra_drake.taskset.spec"], "the graph has edges"
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_module_imports_a_higher_layer(graph):
    upward = [
        f"{module} ({LAYERS[layer_of(module)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})"
        for module, targets in sorted(graph.items())
        if module != LIBRARY.name
        for target in sorted(targets)
        if layer_of(target) > layer_of(module)
    ]
    assert not upward, "imports from a lower layer to a higher one:\n" + "\n".join(upward)


def test_no_module_hides_imports_behind_a_lazy_getattr():
    lazy = [
        str(path.relative_to(LIBRARY.parent))
        for path in module_files(LIBRARY).values()
        if any(
            isinstance(node, ast.FunctionDef) and node.name == "__getattr__"
            for node in ast.parse(path.read_text(encoding="utf-8")).body
        )
    ]
    assert not lazy, f"module-level __getattr__ in {lazy}"


def test_the_graph_reader_sees_hidden_and_package_imports(tmp_path):
    """The reader itself: an import inside a function counts, the package a module is
    imported through counts, TYPE_CHECKING imports do not, and a loop is found."""
    library = tmp_path / "lib"
    (library / "low").mkdir(parents=True)
    (library / "__init__.py").write_text("")
    (library / "low" / "__init__.py").write_text("from lib.low import base\n")
    (library / "low" / "base.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from lib import top\n"
    )
    (library / "top.py").write_text("def f():\n    from lib.low.base import x\n")
    graph = import_graph(library)
    assert graph["lib.top"] == {"lib.low", "lib.low.base"}
    assert graph["lib.low.base"] == set()
    assert find_cycle(graph) is None
    (library / "low" / "base.py").write_text("def g():\n    from .. import top\n")
    graph = import_graph(library)
    assert graph["lib.low.base"] == {"lib.top"}
    assert find_cycle(import_graph(library)) == ["lib.low", "lib.low.base", "lib.top", "lib.low"]

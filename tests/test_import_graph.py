"""The package's import graph, read from the source with ``ast``: module-level and function-level imports alike.

Layers point one way: ``envs`` -> ``common`` -> ``mack`` -> ``magail`` -> ``data``/``baselines``/``evaluation``
-> ``experiments`` -> ``cli``. A function-level import is still an arrow: it only delays the circle to run time.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "sb3_magail"
#: what the two bottom layers may not import
ABOVE_ENVS_AND_COMMON = (
    "sb3_magail.mack",
    "sb3_magail.magail",
    "sb3_magail.baselines",
    "sb3_magail.experiments",
    "sb3_magail.cli",
)


def package_modules(package_dir: Path = PACKAGE_DIR) -> dict[str, tuple[Path, bool]]:
    """Every module of the package by dotted name, with its file and whether it is a package ``__init__``."""
    modules = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = list(path.relative_to(package_dir.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        modules[".".join(parts)] = (path, is_package)
    return modules


def _owner(name: str, modules: dict) -> str | None:
    """The package module that ``name`` (a module, or a name inside one) belongs to."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph(modules: dict[str, tuple[Path, bool]]) -> dict[str, dict[str, int]]:
    """``{module: {imported package module: first line}}``, from every ``import`` statement anywhere in a file
    (module level, inside functions and classes, under ``if TYPE_CHECKING``)."""
    root = next(iter(modules)).split(".")[0]
    graph: dict[str, dict[str, int]] = {name: {} for name in modules}
    for name, (path, is_package) in modules.items():
        here = name if is_package else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.rsplit(".", node.level - 1)[0] if node.level > 1 else here
                    source = f"{base}.{node.module}" if node.module else base
                else:
                    source = node.module or ""
                # ``from pkg import sub`` imports the submodule; ``from mod import name`` the module
                targets = [f"{source}.{alias.name}" for alias in node.names]
            else:
                continue
            for target in targets:
                if target.split(".")[0] != root:
                    continue
                owner = _owner(target, modules)
                if owner is not None and owner != name:
                    graph[name].setdefault(owner, node.lineno)
    return graph


def import_circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        circles.append(sorted(component))
    return circles


def _describe(circle: list[str], graph: dict[str, dict[str, int]], modules: dict) -> str:
    members = set(circle)
    arrows = [
        f"  {a} -> {b} ({modules[a][0].relative_to(PACKAGE_DIR.parent)}:{line})"
        for a in circle
        for b, line in sorted(graph[a].items())
        if b in members
    ]
    return f"{len(circle)} modules:\n" + "\n".join(arrows)


@pytest.fixture(scope="module")
def modules():
    return package_modules()


@pytest.fixture(scope="module")
def graph(modules):
    return import_graph(modules)


def test_the_graph_reader_sees_function_level_and_relative_imports(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("from pkg.a import f\n")
    (package / "a.py").write_text("def f():\n    from pkg.sub import b\n    return b\n")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "b.py").write_text("from .. import a\n\n\nclass C:\n    def m(self):\n        import pkg\n")
    modules = package_modules(package)
    graph = import_graph(modules)
    assert graph["pkg"] == {"pkg.a": 1}
    assert graph["pkg.a"] == {"pkg.sub.b": 2}  # ``from pkg.sub import b``: the submodule, found in a function
    assert graph["pkg.sub.b"] == {"pkg.a": 1, "pkg": 6}  # a relative import, and one inside a method
    assert import_circles(graph) == [["pkg", "pkg.a", "pkg.sub.b"]]


def test_the_package_has_no_import_circle(graph, modules):
    circles = import_circles(graph)
    assert not circles, "import circles among the package's modules:\n" + "\n".join(
        _describe(circle, graph, modules) for circle in circles
    )


@pytest.mark.parametrize("layer", ["sb3_magail.envs", "sb3_magail.common"])
def test_the_bottom_layers_import_nothing_above_them(graph, modules, layer):
    upward = [
        f"{name} -> {target} ({modules[name][0].relative_to(PACKAGE_DIR.parent)}:{line})"
        for name, targets in graph.items()
        if name == layer or name.startswith(layer + ".")
        for target, line in targets.items()
        if any(target == above or target.startswith(above + ".") for above in ABOVE_ENVS_AND_COMMON)
    ]
    assert not upward, f"{layer} imports from a layer above it:\n" + "\n".join(upward)

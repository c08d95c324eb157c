"""The package's structure: no import circle, no private name imported across modules,
and loading a task file imports neither Pinocchio nor scipy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import srl_planner

PACKAGE = Path(srl_planner.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(path: Path):
    """(target module, imported names) of the module-level imports, outside ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in tree.body:
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, tuple(a.name for a in node.names)


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for target, names in _top_level_imports(path):
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            # ``from pkg import submodule`` depends on the submodule; pkg itself is already being
            # initialised when one of its own modules runs, so that edge is no circle.
            own_package = name.startswith(target + ".") and len(submodules) == len(names)
            for candidate in ([] if own_package else [target]) + submodules:
                if candidate in modules and candidate != name:
                    graph[name].add(candidate)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_inside_the_package():
    graph = _graph()
    assert "srl_planner.model.arm" in graph and graph["srl_planner.model.arm"]  # the walk sees the imports
    assert _cycles(graph) == []


def test_no_private_name_is_imported_from_another_module():
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                if private:
                    offenders.append(f"{path.relative_to(PACKAGE)}: {node.module} {private}")
    assert offenders == []


def test_loading_a_task_imports_neither_pinocchio_nor_scipy():
    code = (
        "import sys, srl_planner.tasks as t; t.load_task(t.task_files()[0]);"
        " print('pinocchio' in sys.modules, 'scipy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_the_viewer_server_imports_no_model_and_the_viz_names_load_on_use():
    code = (
        "import sys, srl_planner.viz as v; import srl_planner.viz.server;"
        " print('pinocchio' in sys.modules, 'srl_planner.viz.scene' in sys.modules);"
        " v.export_html; v.set_pose; print('pinocchio' in sys.modules, sorted(v._HOME) == sorted(v.__all__))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "True", "True"]

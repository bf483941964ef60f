"""The folders are the architecture: no import circles, and no layer imports a higher one.

Every import counts, ``TYPE_CHECKING`` and function-local ones included (read with ``ast``, nothing is imported).
The layer order is the one in docs/architecture.md; drivers and worlds may import only ``app.core`` and ``app.robot``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("app", "drivers", "worlds")
# lowest first; a module may import its own layer and every lower one
LAYERS = {
    "app.core": 0, "app.robot": 1, "app.control": 2, "app.actuation": 2, "drivers": 3, "worlds": 3,
    "app.recording": 4, "app.session": 5, "app.operator": 6, "app.remote": 7, "app.tools": 8, "app.cli": 9,
}
PLUGIN_ALLOWED = ("app.core", "app.robot")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods[".".join(parts)] = path
    return mods


MODULES = _modules()


def _project_module(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> set[str]:
    path = MODULES[module]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join([*parts, base] if base else parts)
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        for name in names:
            target = _project_module(name)
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {module: _imports(module) for module in MODULES}


def layer_of(module: str) -> tuple[str, int] | None:
    """The layer a module belongs to (its longest matching prefix), or None for the bare ``app`` package."""
    best = None
    for prefix, rank in LAYERS.items():
        if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > len(best[0])):
            best = (prefix, rank)
    return best


def test_every_module_has_a_layer() -> None:
    stray = sorted(m for m in MODULES if m != "app" and layer_of(m) is None)
    assert not stray, f"modules outside every layer (move them into a layer folder): {stray}"


def test_no_layer_imports_a_higher_one() -> None:
    bad = []
    for module, targets in GRAPH.items():
        own = layer_of(module)
        for target in targets:
            theirs = layer_of(target)
            if own and theirs and theirs[1] > own[1]:
                bad.append(f"{module} ({own[0]}) imports {target} ({theirs[0]})")
    assert not bad, "\n".join(sorted(bad))


@pytest.mark.parametrize("family", ["drivers", "worlds"])
def test_plugins_import_only_the_lowest_layers(family: str) -> None:
    bad = sorted(f"{m} imports {t}" for m, ts in GRAPH.items() if m.startswith(family + ".") or m == family
                 for t in ts if not t.startswith((family, *PLUGIN_ALLOWED)))
    assert not bad, "\n".join(bad)


def test_no_import_circles() -> None:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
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
                circles.append(sorted(component))

    for module in GRAPH:
        if module not in index:
            visit(module)
    assert not circles, "import circles: " + "; ".join(" <-> ".join(c) for c in circles)


def test_the_checker_sees_a_violation() -> None:
    """The graph is real: the loop imports the resolvers, and the CLI sits above everything."""
    assert "app.control.resolvers" in GRAPH["app.session.loop"]
    assert layer_of("app.cli.main") == ("app.cli", 9)

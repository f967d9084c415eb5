"""The add-on's shape, read from its source: layering, no import circles, short functions.

Reads the files as text (AST), so it runs without bpy. The add-on is everything but
``tests/``, ``bench/`` and ``scripts/`` (developer tooling, not shipped).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("prt_addon", "operators", "panels", "shaders")
MAX_FUNCTION_LINES = 80


def addon_modules():
    """Module name (``operators.bake``) → parsed source, for every add-on module."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = ast.parse(path.read_text(), str(path))
    return out


def is_package(name: str) -> bool:
    return (ROOT / name.replace(".", "/") / "__init__.py").exists()


def imports_of(name, tree):
    """Add-on modules that ``name`` imports (relative imports, at any depth, lazy ones included)."""
    package = (name if is_package(name) else name.rsplit(".", 1)[0]).split(".")
    found = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or node.level == 0:
            continue
        base = package[:len(package) - (node.level - 1)]  # each extra dot climbs one package
        target = ".".join(base + ([node.module] if node.module else []))
        if target and is_package(target):  # ``from . import x`` / ``from ..shaders import x``: x may be a module
            found |= {f"{target}.{alias.name}" for alias in node.names
                      if (ROOT / target.replace(".", "/") / f"{alias.name}.py").exists()
                      or is_package(f"{target}.{alias.name}")} or {target}
        else:
            found.add(target)
    return {m for m in found if m.split(".")[0] in PACKAGES and m != name}


def graph():
    modules = addon_modules()
    return {name: {m for m in imports_of(name, tree) if m in modules} for name, tree in modules.items()}


def test_no_import_circles():
    g = graph()
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(g[node]):
            if state.get(nxt) == "open":
                raise AssertionError("import circle: " + " → ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(g):
        if node not in state:
            visit(node)


def test_layers():
    """The core imports only itself; shaders/ never imports operators/ or panels/; nothing
    imports panels/ but the root."""
    for name, deps in graph().items():
        layer = name.split(".")[0]
        allowed = {"prt_addon": {"prt_addon"}, "shaders": {"prt_addon", "shaders"},
                   "operators": {"prt_addon", "shaders", "operators"},
                   "panels": {"prt_addon", "shaders", "operators", "panels"}}[layer]
        bad = {d for d in deps if d.split(".")[0] not in allowed}
        assert not bad, f"{name} imports {sorted(bad)}"


def test_core_holds_no_renderer_budget():
    """No name in the core speaks of a renderer's limits (they live in shaders/budgets.py)."""
    for name, tree in addon_modules().items():
        if not name.startswith("prt_addon"):
            continue
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        bad = {n for n in names if any(w in n.upper() for w in ("EEVEE", "ATTRIBUTE_LIMIT", "VERTEX_INPUT"))}
        assert not bad, f"{name} uses {sorted(bad)}: renderer budgets live in shaders/"


def test_no_function_longer_than_a_screen():
    long = []
    for name, tree in addon_modules().items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {lines} lines")
    assert not long, long

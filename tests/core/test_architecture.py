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


# The kinds of bake: a storage (per vertex, per face corner, per texel) × a transfer (diffuse vector,
# glossy matrix). Only their implementations may ask which kind a bake is; the glue asks them.
KIND_IMPLEMENTATIONS = ("operators.kinds", "shaders.viewport_programs")
KIND_WORDS = {"GLOSSY", "TEXEL", "TEXELS", "CORNER", "VERTICES"}
KIND_QUESTIONS = {"shows_texels", "is_glossy", "_is_glossy"}  # calls that ask a bake's kind


def _is_kind_word(node) -> bool:
    return isinstance(node, ast.Constant) and node.value in KIND_WORDS


def _names_a_domain(node) -> bool:
    return "domain" in ast.unparse(node)


def _user_attribute(node) -> bool:
    """``attr.domain``: a Blender attribute's own domain (a user colour attribute, the ownership
    mark), not a bake's storage."""
    return isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "attr"


def kind_branches(name, tree) -> list:
    """Where a module asks which kind a bake is: a comparison with a kind's word (``mode ==
    "GLOSSY"``, ``domain == "CORNER"``, ``domain == "POINT"``, ``target == "TEXELS"``, ``x in
    {"TEXEL", …}``), a call asking it (:data:`KIND_QUESTIONS`), or a glossy payload tested for
    ``None``/truth (``result.glossy is None``, ``item.glossy is not None``)."""
    found = []
    for node in ast.walk(tree):
        where = f"{name}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Compare) and not _user_attribute(node.left):
            sides = [node.left, *node.comparators]
            words = [s for s in sides if _is_kind_word(s)]
            words += [e for s in sides if isinstance(s, (ast.Set, ast.Tuple, ast.List)) for e in s.elts
                      if _is_kind_word(e)]
            point = any(isinstance(s, ast.Constant) and s.value == "POINT" for s in sides) and any(
                _names_a_domain(s) for s in sides)
            glossy_none = any(isinstance(s, ast.Attribute) and s.attr == "glossy" for s in sides) and any(
                isinstance(s, ast.Constant) and s.value is None for s in sides)
            if words or point or glossy_none:
                found.append(f"{where} {ast.unparse(node)}")
        elif isinstance(node, ast.Call):
            fn = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if fn in KIND_QUESTIONS:
                found.append(f"{where} {ast.unparse(node)}")
        elif isinstance(node, (ast.If, ast.IfExp)) and isinstance(node.test, ast.Attribute) \
                and node.test.attr == "glossy":
            found.append(f"{where} if {ast.unparse(node.test)}")
    return found


def test_only_the_bake_kinds_ask_which_kind_a_bake_is():
    """No module outside the kind implementations branches on the storage or the transfer: the
    glue asks the bake's kind (:mod:`operators.kinds`) for what differs."""
    sites = [site for name, tree in addon_modules().items()
             if not name.startswith(("prt_addon",) + KIND_IMPLEMENTATIONS)
             for site in kind_branches(name, tree)]
    assert not sites, "\n".join(sites)


def test_the_kind_question_finder_finds_kind_questions():
    """The check above is not vacuous: it finds each form of the question in a sample."""
    sample = ast.parse("a = meta.mode == 'GLOSSY'\nb = domain == 'POINT'\nc = shows_texels(obj)\n"
                       "d = None if r.glossy is None else 1\ne = cfg.target != 'TEXELS'\nif item.glossy:\n    pass\n")
    assert len(kind_branches("sample", sample)) == 6


# Every change to user data goes through operators.guard: its write helpers keep what they change
# (and raise when no change is running); deletions wait for the change to finish.
SCRATCH_OWNERS = {"operators.scene.world_light"}  # renders the World in a scratch scene it removes again


def direct_removals(name, tree) -> list:
    """``bpy.data.<collection>.remove(…)`` calls: a deletion no failed change could put back."""
    return [f"{name}:{node.lineno} {ast.unparse(node.func)}" for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "remove"
            and ast.unparse(node.func.value).startswith("bpy.data.")]


def test_user_data_is_deleted_only_through_the_guard():
    found = [site for name, tree in addon_modules().items()
             if name.startswith("operators") and name != "operators.guard" and name not in SCRATCH_OWNERS
             for site in direct_removals(name, tree)]
    assert not found, found
    sample = ast.parse("bpy.data.images.remove(image)\nmesh.attributes.remove(a)\n")
    assert len(direct_removals("sample", sample)) == 1  # the finder finds what it looks for

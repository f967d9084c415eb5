"""The numeric core imports and works with bpy made unimportable."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = r"""
import importlib, pkgutil, sys
sys.modules['bpy'] = None       # any 'import bpy' now raises ImportError
sys.modules['mathutils'] = None
import prt_addon
names = [m.name for m in pkgutil.iter_modules(prt_addon.__path__)]
for name in names:
    importlib.import_module('prt_addon.' + name)
import numpy as np
from prt_addon import envmap
c = envmap.project_equirect(np.ones((8, 16, 3)), 2)
print(len(names), round(float(c[0, 0]), 6))
"""


def test_core_imports_without_bpy():
    run = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    count, l00 = run.stdout.split()
    assert int(count) == len([p for p in (ROOT / "prt_addon").glob("*.py") if p.stem != "__init__"])  # all
    assert abs(float(l00) - 3.544908) < 1e-5  # 2√π


BLENDER_MODULES = {"bpy", "mathutils", "gpu", "gpu_extras", "bmesh", "bl_operators", "bl_ui", "addon_utils"}


def test_no_blender_import_anywhere_in_core_sources():
    """Every import statement of the core, lazy ones inside functions included (read from the
    syntax tree, so a string that merely mentions ``import bpy`` — a preset file's text — is
    not an import)."""
    import ast

    for path in (ROOT / "prt_addon").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                roots = {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                roots = {(node.module or "").split(".")[0]} if node.level == 0 else set()
            else:
                continue
            assert not roots & BLENDER_MODULES, f"{path}:{node.lineno} imports {roots & BLENDER_MODULES}"

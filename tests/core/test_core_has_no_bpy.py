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


def test_no_bpy_in_core_sources():
    for path in (ROOT / "prt_addon").rglob("*.py"):
        text = path.read_text()
        assert "import bpy" not in text and "from bpy" not in text, path

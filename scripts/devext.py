"""Run the checkout as an installed extension under the bpy module (tests, demo, benches).

Call :func:`isolate_user_resources` before ``import bpy``; then :func:`enable_checkout`
installs the repository root as a developer extension repository and enables
``bl_ext.<repo_module>.prt_bake``. Works for a clone in a folder of any name: the
extension folder is a link named after the extension id.
"""

from __future__ import annotations

import importlib
import os
import shutil
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXT_ID = "prt_bake"


def isolate_user_resources(base: Path | None = None) -> Path:
    """Point ``BLENDER_USER_RESOURCES`` at a fresh folder (wiped) and return it."""
    base = Path(base or Path(tempfile.gettempdir()) / f"prt_bake_user_{os.getpid()}")
    shutil.rmtree(base, ignore_errors=True)
    (base / "resources").mkdir(parents=True)
    os.environ["BLENDER_USER_RESOURCES"] = str(base / "resources")
    return base


def enable_checkout(user_dir: Path, repo_module: str = "prt_dev"):
    """Install the checkout as a developer repository and enable it; returns (name, repo)."""
    return _batch().enable_checkout(user_dir, repo_module, ROOT)


def _batch():
    """operators/batch.py, loaded by path (it is a script, not part of the add-on's imports)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("prt_batch_script", ROOT / "operators" / "batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def submodule(name: str, path: str):
    """Import ``<name>.<path>`` of the enabled extension."""
    return importlib.import_module(f"{name}.{path}")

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


def enable_checkout(user_dir: Path, repo_module: str = "prt_dev", root: Path = ROOT):
    """Install ``root`` as a developer extension repository and enable it → (module, repo)."""
    import addon_utils
    import bpy

    parent = Path(user_dir) / "repo"
    parent.mkdir(parents=True, exist_ok=True)
    link = parent / EXT_ID  # the extension folder's name is its module name
    if not link.exists():
        link.symlink_to(root, target_is_directory=True)
    repo = bpy.context.preferences.extensions.repos.new(
        name="PRT checkout", module=repo_module, custom_directory=str(parent), source="USER")
    name = f"bl_ext.{repo_module}.{EXT_ID}"
    errors: list = []
    addon_utils.enable(name, default_set=True, handle_error=errors.append)
    if errors:
        raise RuntimeError(f"enabling {name} failed: {errors}")
    return name, repo


def submodule(name: str, path: str):
    """Import ``<name>.<path>`` of the enabled extension."""
    return importlib.import_module(f"{name}.{path}")

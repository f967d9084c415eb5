"""Test harness.

Pure-core tests (``tests/core``) import ``prt_addon`` as a top-level package and never
touch bpy. Blender tests (``tests/blender``) use the ``addon`` fixture: the checkout is
installed as a developer extension repository inside an isolated
``BLENDER_USER_RESOURCES`` and enabled as ``bl_ext.<repo>.prt_bake``; ``scene`` resets to
an empty factory scene before each test.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
from pathlib import Path

import devext  # scripts/ is on the path through pyproject.toml's pythonpath
import pytest

# Must happen before bpy is imported anywhere, so Blender never reads ~/.config/blender.
_USER_DIR = devext.isolate_user_resources(Path(tempfile.gettempdir()) / f"prt_bake_tests_{os.getpid()}")
os.environ.setdefault("MESA_SHADER_CACHE_DIR", str(Path(tempfile.gettempdir()) / "prt_mesa_cache"))


def _bpy_or_skip():
    try:
        import bpy  # noqa: F401
    except ImportError:
        pytest.skip("the bpy module is not installed")
    return sys.modules["bpy"]


@pytest.fixture(scope="session")
def addon():
    """The enabled extension: ``addon.module`` is the imported ``bl_ext.<repo>.prt_bake``."""
    bpy = _bpy_or_skip()
    name, repo = devext.enable_checkout(_USER_DIR, "prt_test")

    class Addon:
        module_name = name
        module = importlib.import_module(name)

        @staticmethod
        def sub(path: str):
            return importlib.import_module(f"{name}.{path}")

    yield Addon
    import addon_utils

    addon_utils.disable(name, default_set=True)
    if bpy.app.version >= (5, 0, 0):  # bpy 4.2 segfaults at exit after a repository is removed
        bpy.context.preferences.extensions.repos.remove(repo)


@pytest.fixture
def scene(addon):
    """A fresh, empty factory scene (the add-on stays enabled)."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


@pytest.fixture(scope="session")
def bundled_hdri():
    """Path of one of Blender's bundled CC0 HDRIs by name (e.g. ``bundled_hdri('forest')``)."""
    bpy = _bpy_or_skip()
    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))

    def get(name: str) -> Path:
        path = folder / f"{name}.exr"
        if not path.exists():
            pytest.skip(f"bundled HDRI {path} is missing")
        return path

    return get

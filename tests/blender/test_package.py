"""`make package` builds validated zips; the linux-x64 zip installs into a fresh Blender, bakes, and
its extension command runs a batch bake (also under 4.2 LTS: ``make test-lts`` runs this file)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

INSTALL_AND_BAKE = r"""
import sys
import bpy, addon_utils
zip_path = sys.argv[1]
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
assert hasattr(bpy.types, "PRT_OT_bake"), "not registered after install"
mod = next(m for m in bpy.context.preferences.addons.keys() if m.endswith("prt_bake"))
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
scene = bpy.context.scene
world = bpy.data.worlds.new("W")
if bpy.app.version < (5, 0, 0):
    world.use_nodes = True
scene.world = world
bpy.ops.mesh.primitive_grid_add(x_subdivisions=8, y_subdivisions=8, size=4)
plane = bpy.context.active_object
bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 1))
for o in bpy.context.view_layer.objects:
    o.select_set(True)
bpy.ops.prt.bake(mode="SHADOWED", samples=32)
import importlib
pkg = importlib.import_module(mod)
T, meta = importlib.import_module(mod + ".operators").read_transport(plane)
assert T.shape == (len(plane.data.vertices), 9) and meta["rays"] > 0
print("MODULE", mod, pkg.__file__)
import embreex
print("EMBREEX", embreex.__file__)  # the zip's wheel, installed by Blender: nothing else provides it here
import os, tempfile
assert any(os.path.isfile(os.path.join(d, "Production.py")) for d in bpy.utils.preset_paths("prt_bake/bake"))
folder = tempfile.mkdtemp()
source, baked = os.path.join(folder, "scene.blend"), os.path.join(folder, "baked.blend")
bpy.ops.wm.save_as_mainfile(filepath=source)
cli = importlib.import_module(mod + ".operators.cli")  # what `blender -c prt_bake` runs
assert cli.execute([source, "--samples", "8", "--objects", plane.name, "--output", baked]) == 0
assert os.path.getsize(baked) > 0
print("COMMAND baked", baked)
"""


def _path_without_embreex(tmp_path) -> Path:
    """A folder of links to this interpreter's packages but embreex: with ``-S`` and it as the
    only path, the bake can get embreex from the installed zip alone."""
    import site

    folder = tmp_path / "packages"
    folder.mkdir()
    for base in site.getsitepackages():
        for entry in Path(base).iterdir():
            if not entry.name.lower().startswith("embreex") and not (folder / entry.name).exists():
                (folder / entry.name).symlink_to(entry)
    return folder


def _zip_contents(zip_path) -> set:
    import zipfile

    with zipfile.ZipFile(zip_path) as z:
        return set(z.namelist())


def test_package_builds_installs_and_bakes(tmp_path):
    out = tmp_path / "pkg"
    build = subprocess.run([sys.executable, str(ROOT / "scripts" / "package.py"), "--out", str(out)],
                           capture_output=True, text=True, timeout=600)
    if build.returncode != 0 and "No matching distribution" in build.stdout + build.stderr:
        pytest.skip("embreex wheels could not be downloaded here")
    assert build.returncode == 0, build.stdout + build.stderr
    zips = sorted(p.name for p in out.glob("*.zip"))
    assert [z.split("-")[-1] for z in zips] == ["linux_x64.zip", "macos_arm64.zip", "macos_x64.zip",
                                                "windows_x64.zip"]
    assert build.stdout.count("validated") == 4
    zip_path = next(out.glob("*linux_x64.zip"))
    names = _zip_contents(zip_path)
    assert not [n for n in names if n.startswith("farm/")], "the farm job types are not part of the extension"
    assert {"LICENSE", "licenses/Embree-Apache-2.0.txt", "licenses/oneTBB-Apache-2.0.txt"} <= names
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"),
               PYTHONPATH=str(_path_without_embreex(tmp_path)))
    (tmp_path / "user").mkdir()
    run = subprocess.run([sys.executable, "-S", "-c", INSTALL_AND_BAKE, str(zip_path)], capture_output=True,
                         text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("MODULE"))
    assert str(tmp_path / "user") in line  # baked by the installed copy, not the checkout
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("EMBREEX"))
    assert str(tmp_path / "user") in line  # with the zip's embreex wheel: the test's own is out of reach
    assert any(ln.startswith("COMMAND baked") for ln in run.stdout.splitlines())

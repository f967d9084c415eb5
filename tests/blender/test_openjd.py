"""The Open Job Description template (``farm/openjd/``, the job format of AWS Deadline Cloud):
generated from the one job description (``farm/jobs.py``) that generates the Flamenco job type
too, validated by the real model, and run by the real local runtime (``openjd run``, step by
step in dependency order) — the merged file equals the one-process bake bit for bit. The
workers' ``blender`` is a shim that runs the batch script under the bpy module's Python
(``blender -b file --python batch.py -- args`` → ``python batch.py file args``)."""

import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, prt_attributes, select_only, uniform_world

from farm import jobs

ROOT = Path(__file__).resolve().parents[2]
BATCH = ROOT / "operators" / "batch.py"
OPENJD = Path(sys.executable).parent / "openjd"
SHIM = f"""#!{sys.executable}
import os, sys
args = sys.argv[1:]
assert args[0] == "-b" and args[2] == "--python" and args[4] == "--", args
os.execv(sys.executable, [sys.executable, args[3], args[1], *args[5:]])
"""


def test_the_farm_job_types_are_the_ones_the_description_generates():
    assert jobs.OPENJD_PATH.read_text() == jobs.openjd_yaml(), "run: python farm/jobs.py"
    assert jobs.FLAMENCO_PATH.read_text() == jobs.flamenco_script(), "run: python farm/jobs.py"


def test_the_templates_pass_the_real_model():
    model = pytest.importorskip("openjd.model")
    import yaml

    for text in (jobs.openjd_yaml(), jobs.openjd_yaml(["/farm/rock.blend", "/farm/crate.blend"])):
        template = model.decode_job_template(template=yaml.safe_load(text))
        assert [s.name for s in template.steps] == ["Shards", "Merge"]
    with pytest.raises(ValueError, match="same name"):
        jobs.openjd_template(["/a/scene.blend", "/b/scene.blend"])


def _openjd(template: Path, step: str, params: dict, tmp_path: Path):
    if not OPENJD.exists():
        pytest.skip("openjd-cli is not installed (requirements-dev.txt)")
    shim = tmp_path / "blender"
    shim.write_text(SHIM)
    shim.chmod(0o755)
    args = [str(OPENJD), "run", str(template), "--step", step, "-p", f"Blender={shim}"]
    for key, value in {"BatchScript": str(BATCH), "Samples": 32, **params}.items():
        args += ["-p", f"{key}={value}"]
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    run = subprocess.run(args, capture_output=True, text=True, timeout=900, env=env, cwd=tmp_path)
    assert run.returncode == 0 and "Session ended successfully" in run.stdout, run.stdout[-4000:] + run.stderr
    return run.stdout


def _same_bake(addon, blend, merged, objects, mode="SHADOWED"):
    one = merged.parent / f"one_{merged.name}"
    assert addon.sub("operators.cli").execute([str(blend), "--mode", mode, "--samples", "32", "--objects", objects,
                                               "--output", str(one)]) == 0
    want, got = prt_attributes(one), prt_attributes(merged)
    assert want.keys() == got.keys() and all(want[o].keys() == got[o].keys() for o in want)
    assert all(np.array_equal(want[o][a], got[o][a]) for o in want for a in want[o])


def _scene(path, kind="monkey"):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=6).name = "Ground"
    add_mesh(kind, location=(0, 0, 1.2)).name = "Asset"
    select_only()
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


def test_openjd_runs_the_shards_then_the_merge_equal_to_one_process(addon, tmp_path):
    blend = tmp_path / "scene.blend"
    _scene(blend)
    (tmp_path / "parts").mkdir()
    params = {"BlendFile": blend, "Objects": "Ground,Asset", "Shards": 3, "PartsDir": tmp_path / "parts",
              "Output": tmp_path / "farm.blend"}
    out = _openjd(jobs.OPENJD_PATH, "Shards", params, tmp_path)
    assert "Chunks run: 3" in out  # one task per shard
    assert sorted(p.name for p in (tmp_path / "parts").iterdir()) == ["part_1.npz", "part_2.npz", "part_3.npz"]
    _openjd(jobs.OPENJD_PATH, "Merge", params, tmp_path)
    _same_bake(addon, blend, tmp_path / "farm.blend", "Ground,Asset")


def test_openjd_bakes_a_list_of_files_each_whole_interreflected(addon, tmp_path):
    """The template for a list of files (``python farm/jobs.py openjd-files …``): each file's
    shards and merge; the merges run the bounces; each baked file equals its one-process bake."""
    blends = [tmp_path / "rock.blend", tmp_path / "crate.blend"]
    _scene(blends[0], "ico_sphere")
    _scene(blends[1], "cube")
    template = tmp_path / "files.yaml"
    template.write_text(jobs.openjd_yaml([str(b) for b in blends]))
    (tmp_path / "parts").mkdir()
    (tmp_path / "baked").mkdir()
    params = {"Objects": "Ground,Asset", "Mode": "INTERREFLECTED", "Shards": 2, "PartsDir": tmp_path / "parts",
              "Output": tmp_path / "baked"}
    for step in ("Shards", "Merge"):
        _openjd(template, step, params, tmp_path)
    for blend in blends:
        _same_bake(addon, blend, tmp_path / "baked" / blend.name, "Ground,Asset", "INTERREFLECTED")

"""The Flamenco job type (``farm/flamenco/prt_bake.js``, its settings and batch arguments generated
from the job description ``farm/jobs.py`` — test_openjd checks they are current) without a farm:
its job compiler run under Node against a stub of Flamenco's ``author`` API, then the authored
command lines run locally as a worker would, in dependency order (``blender -b`` replaced by the
bpy module's Python)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, prt_attributes, select_only, uniform_world

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "farm" / "flamenco" / "prt_bake.js"
STUB = ROOT / "tests" / "farm" / "flamenco_stub.js"
BATCH = ROOT / "operators" / "batch.py"


def _compile(settings: dict) -> dict:
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node is not installed (it runs the job compiler script)")
    run = subprocess.run([node, str(STUB), str(SCRIPT), json.dumps(settings)], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def _as_worker(command: dict) -> list:
    """A ``blender-render`` command as the bpy-module Python runs it: ``python batch.py file args``."""
    p = command["parameters"]
    assert command["type"] == "blender-render" and p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}"
    args = p["args"]
    assert args[:3] == ["--python", str(BATCH), "--"]
    return [sys.executable, str(BATCH), p["blendfile"], *args[3:]]


def test_job_type_authors_shards_and_a_merge_that_reproduce_the_one_process_bake(scene, addon, tmp_path):
    uniform_world(scene)
    add_mesh("grid", x_subdivisions=10, y_subdivisions=10, size=8).name = "Ground"
    add_mesh("monkey", location=(0, 0, 1.2)).name = "Monkey"
    select_only()
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    settings = {"blendfile": str(blend), "batch_script": str(BATCH), "objects": "Ground,Monkey", "samples": 32,
                "shards": 3, "parts_dir": str(tmp_path / "parts"), "output": str(tmp_path / "farm.blend")}
    authored = _compile(settings)
    tasks = authored["tasks"]
    assert authored["label"] == "PRT Bake" and [t["name"] for t in tasks] == [
        "prt-shard-1", "prt-shard-2", "prt-shard-3", "prt-merge"]  # a farm's task numbers, from 1
    assert tasks[-1]["dependsOn"] == ["prt-shard-1", "prt-shard-2", "prt-shard-3"]
    assert all(t["dependsOn"] == [] and len(t["commands"]) == 1 for t in tasks[:-1])
    (tmp_path / "parts").mkdir()
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    done = set()
    for task in tasks:  # dependency order, as the Manager hands them out
        assert set(task["dependsOn"]) <= done
        run = subprocess.run(_as_worker(task["commands"][0]), capture_output=True, text=True, timeout=300, env=env)
        assert run.returncode == 0, task["name"] + run.stderr[-2000:]
        done.add(task["name"])
    one = tmp_path / "one.blend"
    assert addon.sub("operators.cli").execute([str(blend), "--mode", "SHADOWED", "--degree", "2", "--samples", "32",
                                               "--objects", "Ground,Monkey", "--output", str(one)]) == 0
    want, got = prt_attributes(one), prt_attributes(tmp_path / "farm.blend")
    assert want.keys() == got.keys() and all(want[o].keys() == got[o].keys() for o in want)
    assert all(np.array_equal(want[o][a], got[o][a]) for o in want for a in want[o])


def test_job_type_refuses_zero_shards():
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node is not installed")
    run = subprocess.run([node, str(STUB), str(SCRIPT), json.dumps({"shards": 0, "parts_dir": "/p"})],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0 and "shards must be at least 1" in run.stderr


def test_job_type_bakes_a_list_of_files_each_whole(scene, addon, tmp_path):
    """Several .blend files (assets): each gets its own shard tasks and merge (named after it),
    merges depend only on their file's shards, and each baked file lands in the output folder
    under its own name, equal to its one-process bake (interreflected: the merges bounce)."""
    blends = []
    for name, kind in (("rock", "ico_sphere"), ("crate", "cube")):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        uniform_world(bpy.context.scene)
        add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=6).name = "Ground"
        add_mesh(kind, location=(0, 0, 1.2)).name = "Asset"
        select_only()
        blends.append(tmp_path / f"{name}.blend")
        bpy.ops.wm.save_as_mainfile(filepath=str(blends[-1]))
    (tmp_path / "parts").mkdir()
    (tmp_path / "baked").mkdir()
    settings = {"blendfile": ";".join(map(str, blends)), "batch_script": str(BATCH), "objects": "Ground,Asset",
                "mode": "INTERREFLECTED", "samples": 32, "shards": 2, "parts_dir": str(tmp_path / "parts"),
                "output": str(tmp_path / "baked")}
    tasks = _compile(settings)["tasks"]
    assert [t["name"] for t in tasks] == ["prt-rock-shard-1", "prt-rock-shard-2", "prt-rock-merge",
                                          "prt-crate-shard-1", "prt-crate-shard-2", "prt-crate-merge"]
    assert tasks[5]["dependsOn"] == ["prt-crate-shard-1", "prt-crate-shard-2"]
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    for task in tasks:
        run = subprocess.run(_as_worker(task["commands"][0]), capture_output=True, text=True, timeout=300, env=env)
        assert run.returncode == 0, task["name"] + run.stderr[-2000:]
    cli = addon.sub("operators.cli")
    for blend in blends:
        one = tmp_path / f"one_{blend.name}"
        assert cli.execute([str(blend), "--mode", "INTERREFLECTED", "--samples", "32", "--objects", "Ground,Asset",
                            "--output", str(one)]) == 0
        want, got = prt_attributes(one), prt_attributes(tmp_path / "baked" / blend.name)
        assert want.keys() == got.keys() and all(np.array_equal(want[o][a], got[o][a]) for o in want for a in want[o])


def test_job_type_refuses_two_files_of_one_name(tmp_path):
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node is not installed")
    settings = {"blendfile": "/a/scene.blend;/b/scene.blend", "shards": 1, "parts_dir": "/p", "output": "/o"}
    run = subprocess.run([node, str(STUB), str(SCRIPT), json.dumps(settings)], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode != 0 and "same name" in run.stderr

"""The headless batch script under the bpy module: bakes, saves, and fails cleanly."""

import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, prt_attributes, select_only, uniform_world

ROOT = Path(__file__).resolve().parents[2]
BATCH = ROOT / "operators" / "batch.py"


def _run(*args, timeout=300):
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    return subprocess.run([sys.executable, str(BATCH), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture
def blend(scene, tmp_path):
    uniform_world(scene)
    add_mesh("grid", x_subdivisions=10, y_subdivisions=10, size=8)
    bpy.context.active_object.name = "Ground"
    add_mesh("monkey", location=(0, 0, 1.2))
    bpy.context.active_object.name = "Monkey"
    select_only()
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def test_batch_bake_writes_the_output(blend, tmp_path, addon):
    out = tmp_path / "baked.blend"
    run = _run(blend, "--mode", "shadowed", "--degree", "2", "--samples", "64", "--objects", "Ground,Monkey",
               "--output", out)
    assert run.returncode == 0, run.stderr
    assert "%" in run.stderr and "saved" in run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out))
    read = addon.sub("operators").read_transport
    for name in ("Ground", "Monkey"):
        T, meta = read(bpy.data.objects[name])
        assert meta["mode"] == "SHADOWED" and meta["samples"] == 64 and np.all(np.isfinite(T))
    # the input file is untouched when --output is given
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    assert "prt_bake" not in bpy.data.objects["Ground"].data


def test_batch_interreflected_auto_bounces_and_dry_run(blend, tmp_path):
    before = blend.read_bytes()
    dry = _run(blend, "--mode", "interreflected", "--samples", "32", "--dry-run")
    assert dry.returncode == 0, dry.stderr
    assert "dry run" in dry.stderr and blend.read_bytes() == before
    assert "predicted" in dry.stderr and "rays" in dry.stderr
    run = _run(blend, "--mode", "interreflected", "--samples", "32", "--bounces", "auto", "--output",
               tmp_path / "ir.blend")
    assert run.returncode == 0, run.stderr
    assert "bounce(s)" in run.stderr


@pytest.mark.parametrize("args, message", [
    (["--objects", "Nope"], "no object named Nope"),
    (["--bounces", "many"], "--bounces takes a whole number or auto, got 'many'"),
    (["--mode", "mirror"], "invalid choice"),
])
def test_batch_bad_input_exits_nonzero_with_one_line(blend, args, message):
    before = blend.read_bytes()
    run = _run(blend, *args)
    assert run.returncode != 0
    assert message in run.stderr
    assert blend.read_bytes() == before


def test_batch_missing_file(tmp_path):
    run = _run(tmp_path / "missing.blend")
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1].startswith("prt-bake: error: cannot open")


def test_installed_extension_command_runs_a_batch_bake(blend, tmp_path, addon):
    """``blender -c prt_bake …``: the command registered by the installed extension takes the batch
    script's options, bakes and saves (0), or says one line and returns 1."""
    cli = addon.sub("operators.cli")
    out = tmp_path / "cli.blend"
    assert cli.execute([str(blend), "--samples", "8", "--objects", "Ground", "--output", str(out)]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(out))
    assert "prt_bake" in bpy.data.objects["Ground"].data
    assert cli.execute([str(blend), "--degree", "99"]) == 1


@pytest.mark.parametrize("mode, n, extra", [("shadowed", 1, []), ("shadowed", 2, []), ("shadowed", 7, []),
                                             ("shadowed", 2, ["--no-plan"]), ("interreflected", 1, []),
                                             ("interreflected", 2, []), ("interreflected", 7, []),
                                             ("interreflected", 3, ["--samples", "600"]), ("glossy", 3, []),
                                             ("glossy", 2, ["--no-glossy-bounces"])])
def test_sharded_bake_merges_bitwise_into_the_one_process_bake(blend, tmp_path, addon, mode, n, extra):
    """Issue 16: ``--shard i/n`` parts merged with ``--merge`` give exactly (bitwise) the
    transport of the same bake run in one process, whatever n (with the plan, and without:
    then every vertex is traced). Interreflected parts carry their direct transport and their
    rows of the bounce operator, and the merge runs the bounces (600 samples: the adaptive
    sampler's pilot gathers); glossy parts carry their matrices — with the light the ground bounces,
    per channel, each shard tracing the diffuse solution in full (issue 40)."""
    cli = addon.sub("operators.cli")
    common = ["--mode", mode, "--degree", "2", "--samples", "32", "--objects", "Ground,Monkey", *extra]
    one = tmp_path / "one.blend"
    assert cli.execute([str(blend), *common, "--output", str(one)]) == 0
    parts = [tmp_path / f"part_{i}.npz" for i in range(n)]
    for i, part in enumerate(parts):
        assert cli.execute([str(blend), *common, "--shard", f"{i}/{n}", "--output", str(part)]) == 0
    merged = tmp_path / "merged.blend"
    assert cli.execute([str(blend), "--merge", *map(str, parts[::-1]), "--output", str(merged)]) == 0
    want, got = prt_attributes(one), prt_attributes(merged)
    assert want.keys() == got.keys() and all(want[o].keys() == got[o].keys() for o in want)
    if mode == "glossy":  # degree 2 per channel: 243 floats in 61 attributes; shadowed: 45 in 12
        assert ("_prt_m60" in want["Monkey"]) == (not extra) and "_prt_m11" in want["Monkey"]
    for o in want:
        for name in want[o]:
            assert np.array_equal(want[o][name], got[o][name]), (o, name)
    noise = []
    for path in (one, merged):  # the parts carry the noise pilot: the merge states the same noise, tracing none
        bpy.ops.wm.open_mainfile(filepath=str(path))
        noise.append(addon.sub("operators.store.vertex_attributes").read_meta(bpy.data.objects["Monkey"].data)
                     .error_estimate)
    assert noise[0] == noise[1] > 0


def test_a_bad_set_of_parts_is_refused_and_nothing_is_written(blend, tmp_path, addon, capsys):
    """Issue 16: a missing shard, a part of another bake and a shard index out of range are one
    clear error each, and no .blend is written."""
    cli = addon.sub("operators.cli")
    common = ["--mode", "shadowed", "--samples", "32", "--objects", "Ground,Monkey"]
    parts = [tmp_path / f"part_{i}.npz" for i in range(3)]
    for i, part in enumerate(parts):
        assert cli.execute([str(blend), *common, "--shard", f"{i}/3", "--output", str(part)]) == 0
    other = tmp_path / "other_1.npz"
    assert cli.execute([str(blend), *common[:2], "--samples", "64", *common[4:], "--shard", "1/3",
                        "--output", str(other)]) == 0
    out = tmp_path / "merged.blend"
    capsys.readouterr()
    assert cli.execute([str(blend), "--merge", str(parts[0]), str(parts[2]), "--output", str(out)]) == 1
    assert "missing [1]" in capsys.readouterr().err
    assert cli.execute([str(blend), "--merge", str(parts[0]), str(other), str(parts[2]), "--output", str(out)]) == 1
    err = capsys.readouterr().err
    assert "from another bake" in err and "settings" in err  # its samples differ
    assert not out.exists()
    assert cli.execute([str(blend), *common, "--shard", "3/3", "--output", str(parts[0])]) == 1


def test_batch_texel_bake_and_its_shards(blend, tmp_path, addon):
    """``--target texels --resolution R``: the Ground's image is saved in the output, and a bake
    sharded in 3 and merged gives the same texels bit for bit (the probes and the completion
    run once, at the merge)."""
    cli = addon.sub("operators.cli")
    common = ["--mode", "shadowed", "--samples", "32", "--objects", "Ground", "--target", "texels",
              "--resolution", "24"]
    one = tmp_path / "one.blend"
    assert cli.execute([str(blend), *common, "--output", str(one)]) == 0
    parts = [tmp_path / f"texel_{i}.npz" for i in range(3)]
    for i, part in enumerate(parts):
        assert cli.execute([str(blend), *common, "--shard", f"{i}/3", "--output", str(part)]) == 0
    merged = tmp_path / "merged.blend"
    assert cli.execute([str(blend), "--merge", *map(str, parts), "--output", str(merged)]) == 0
    read = addon.sub("operators").read_texel_transport
    got = []
    for path in (one, merged):
        bpy.ops.wm.open_mainfile(filepath=str(path))
        T, valid, meta = read(bpy.data.objects["Ground"])
        assert meta["resolution"] == 24 and "_prt_0" not in bpy.data.objects["Ground"].data.attributes
        got.append((T, valid))
    assert np.array_equal(got[0][0], got[1][0]) and np.array_equal(got[0][1], got[1][1])
    white = 2.0 * np.sqrt(np.pi) * got[0][0][..., 0]
    assert white.min() < 0.8  # Suzanne's shadow

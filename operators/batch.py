"""Headless batch bake.

    blender -b scene.blend --python operators/batch.py -- --mode shadowed --degree 2 \\
        --samples 1024 [--objects A,B] [--bounces auto|N] [--output out.blend] [--dry-run]
    python operators/batch.py scene.blend --mode shadowed ...        (under the bpy module)

Bakes the named objects (default: the file's selected meshes, else every mesh) and saves
to ``--output`` (default: over the input file; Blender keeps its ``.blend1`` backup).
Progress goes to stderr; on error it prints one line ``prt-bake: error: …`` and exits 1,
saving nothing. If PRT Bake is not installed in that Blender, this checkout is enabled as a
developer extension for the run (nothing is written to the user's preferences).

This file is run as a script, not imported by the add-on: it uses no relative imports.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
from pathlib import Path

EXT_ID = "prt_bake"
CHECKOUT = Path(__file__).resolve().parents[1]


class BatchError(Exception):
    pass


def enable_checkout(user_dir: Path, repo_module: str = "prt_dev", root: Path = CHECKOUT):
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


def installed_module():
    """The package name of an enabled PRT Bake, or None."""
    import bpy

    for name in bpy.context.preferences.addons.keys():
        if name == EXT_ID or name.endswith("." + EXT_ID):
            return name
    return None


def parse(argv):
    p = argparse.ArgumentParser(prog="prt-bake", description="Batch PRT bake")
    p.add_argument("blend", nargs="?", help="the .blend to open (bpy module only)")
    p.add_argument("--mode", default="shadowed", type=str.upper,
                   choices=["UNSHADOWED", "SHADOWED", "INTERREFLECTED"])
    p.add_argument("--degree", default="2", help="SH degree, or 'auto' (what the lighting needs)")
    p.add_argument("--samples", default="256", help="samples per vertex, or 'auto' (for --target-error)")
    p.add_argument("--target-error", type=float, default=0.01, help="relative RMS error for the auto choices")
    p.add_argument("--no-plan", action="store_true",
                   help="trace every vertex against every occluder (no exact skipping)")
    p.add_argument("--bounces", default="auto", help="'auto' (until converged) or a count")
    p.add_argument("--tolerance", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--objects", default="", help="comma-separated object names")
    p.add_argument("--occluders", default="visible", type=str.upper, choices=["VISIBLE", "SELECTED", "NONE"])
    p.add_argument("--output", default="", help="where to save (default: over the input file)")
    p.add_argument("--dry-run", action="store_true", help="check and describe the bake, change nothing")
    args = p.parse_args(argv)
    args.auto_degree = args.degree == "auto"
    args.auto_samples = args.samples == "auto"
    try:
        args.degree = 2 if args.auto_degree else int(args.degree)
        args.samples = 256 if args.auto_samples else int(args.samples)
    except ValueError:
        raise BatchError("--degree and --samples take a number or 'auto'") from None
    if args.bounces == "auto":
        args.bounces = 0
    else:
        try:
            args.bounces = int(args.bounces)
        except ValueError:
            raise BatchError(f"--bounces must be 'auto' or a number, got {args.bounces!r}") from None
    return args


def pick_objects(bpy, names: str):
    if names:
        wanted = [n.strip() for n in names.split(",") if n.strip()]
        missing = [n for n in wanted if n not in bpy.data.objects]
        if missing:
            raise BatchError(f"no object named {', '.join(missing)} in the file")
        return [bpy.data.objects[n] for n in wanted]
    selected = [o for o in bpy.context.view_layer.objects if o.select_get() and o.type == "MESH"]
    return selected or [o for o in bpy.context.view_layer.objects if o.type == "MESH"]


def run(argv) -> int:
    args = parse(argv)
    import bpy

    if args.blend:
        if not os.path.isfile(args.blend):
            raise BatchError(f"cannot open {args.blend!r}: no such file")
        try:
            bpy.ops.wm.open_mainfile(filepath=args.blend)
        except RuntimeError as exc:
            raise BatchError(f"cannot open {args.blend!r}: {exc}") from None
    if not bpy.data.filepath and not args.output:
        raise BatchError("no .blend file open: pass one (bpy module) or run blender with a file")
    module = installed_module()
    if module is None:
        module, _ = enable_checkout(Path(tempfile.mkdtemp(prefix="prt_batch_")))
    bake = importlib.import_module(f"{module}.operators.bake")
    transport = importlib.import_module(f"{module}.prt_addon.transport")

    objects = pick_objects(bpy, args.objects)
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    try:
        job = bake.prepare_job(bpy.context, objects, args.occluders, args.mode, args.degree)
    except ValueError as exc:
        raise BatchError(str(exc)) from None
    for note in job.notes:
        print(f"prt-bake: warning: {note}", file=sys.stderr)
    params = dict(mode=args.mode, degree=args.degree, samples=args.samples, seed=args.seed,
                  bounces=args.bounces, tolerance=args.tolerance)
    if not args.no_plan or args.auto_degree or args.auto_samples:
        light = bake.planning_light(bpy.context.scene) if args.auto_degree else None
        try:
            params = bake.plan_job(job, params, light=light, target_error=args.target_error,
                                   auto_degree=args.auto_degree, auto_samples=args.auto_samples)
        except ValueError as exc:
            raise BatchError(str(exc)) from None
        for line in job.plan.explain().splitlines():
            print(f"prt-bake: {line}", file=sys.stderr)
    rays = job.plan.rays if job.plan is not None else (0 if args.mode == "UNSHADOWED"
                                                        else job.verts.shape[0] * params["samples"])
    print(f"prt-bake: {len(job.receivers)} object(s) ({', '.join(o.name for o in job.receivers)}), "
          f"{job.verts.shape[0]} vertices, {len(job.occluders)} occluder triangles, "
          f"mode {args.mode.lower()}, degree {params['degree']}, {rays:,} rays", file=sys.stderr)
    if args.dry_run:
        pred = bake.predict_job(job, params)
        print(f"prt-bake: {pred.describe()}", file=sys.stderr)
        print("prt-bake: dry run, nothing baked or saved", file=sys.stderr)
        return 0
    steps = bake.job_steps(job, params)
    last = -1
    while True:
        try:
            fraction, phase = next(steps)
        except StopIteration as stop:
            result = stop.value
            break
        except ValueError as exc:
            raise BatchError(str(exc)) from None
        pct = int(100 * fraction)
        if pct != last:
            print(f"prt-bake: {pct:3d}% {phase}", file=sys.stderr, flush=True)
            last = pct
    error = bake.measure_error(job, result)
    bake.commit(job, result, params, error)
    for w in result.warnings:
        print(f"prt-bake: warning: {w}", file=sys.stderr)
    out = os.path.abspath(args.output) if args.output else bpy.data.filepath
    bpy.ops.wm.save_as_mainfile(filepath=out, copy=bool(args.output))
    print(f"prt-bake: {bake.summary(job, result, error)}; saved {out}", file=sys.stderr)
    assert isinstance(result, transport.BakeResult)
    return 0


def main():
    if "--" in sys.argv:  # blender -b file.blend --python batch.py -- args
        argv = sys.argv[sys.argv.index("--") + 1:]
    else:  # python batch.py file.blend args (bpy module)
        argv = sys.argv[1:]
        os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="prt_batch_user_"))
    try:
        code = run(argv)
    except BatchError as exc:
        print(f"prt-bake: error: {exc}", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    if code:
        os._exit(code)  # also ends a `blender -b` session with this status
    return code


if __name__ == "__main__":
    main()

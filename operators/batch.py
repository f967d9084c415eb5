"""Headless batch bake.

    blender -b scene.blend --python operators/batch.py -- --mode shadowed --degree 2 \\
        --samples 1024 [--objects A,B] [--bounces auto|N] [--output out.blend] [--dry-run]
    python operators/batch.py scene.blend --mode shadowed ...        (under the bpy module)
    … --shard i/n --output part_i.npz     (bake part i of n, i = 0 … n−1; :mod:`prt_addon.shards`)
    … --shard-number k/n --output part_k.npz     (the same, counting from 1: a farm's task number)
    … --merge part_0.npz … part_n-1.npz [--output baked.blend]     (write the parts, save)
    … --merge 'parts/part_*.npz' …     (a pattern is expanded here: farms run no shell)

Every bake setting of :mod:`prt_addon.settings` is an option (``--target-error``,
``--single-user``, ``--no-plan``, …; ``--degree``/``--samples`` also take ``auto``), with the
operator's ranges, checked before anything is opened. Bakes the named objects (default: the
file's selected meshes, else every mesh) and saves to ``--output`` (default: over the input
file; Blender keeps its ``.blend1`` backup). Progress goes to stderr; on any error it prints
one line ``prt-bake: error: …`` and exits 1, saving nothing.

PRT Bake must be enabled in that Blender; run from a checkout of the source, the checkout is
enabled for the run instead (nothing is written to the user's preferences, no temporary
folder is left behind). This file is run as a script: it uses no relative imports.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

EXT_ID = "prt_bake"
ROOT = Path(__file__).resolve().parents[1]


class BatchError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 1, as every other error
        raise BatchError(message)


def _core_module(name: str):
    """prt_addon/<name>.py of this copy, loaded by path before Blender opens anything (the
    settings table and the shard format import nothing but the stdlib, numpy and each other):
    the core folder becomes the package ``prt_bake_core``, so their relative imports work."""
    if "prt_bake_core" not in sys.modules:
        spec = importlib.util.spec_from_file_location("prt_bake_core", ROOT / "prt_addon" / "__init__.py",
                                                      submodule_search_locations=[str(ROOT / "prt_addon")])
        package = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = package
        spec.loader.exec_module(package)
    return importlib.import_module(f"prt_bake_core.{name}")


def _check_output(output: str) -> None:
    """Refuse an output that cannot be written before any work (the bake would be lost)."""
    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise BatchError(f"--output {output!r}: the folder {folder!r} does not exist")
    if os.path.isdir(output):
        raise BatchError(f"--output {output!r} is a folder: give a file name in it")
    if not os.access(folder, os.W_OK):
        raise BatchError(f"--output {output!r}: the folder {folder!r} is not writable")


def _settings_table():
    return _core_module("settings")


def _add_setting(p, s) -> None:
    text = s.description.replace("%", "%%")  # argparse formats help with %: "1%" must stay text
    if s.kind is bool:
        p.add_argument(s.flag, action=argparse.BooleanOptionalAction, default=s.default, help=text)
    elif s.kind == "enum":
        ids = [i for i, _, _ in s.items]
        p.add_argument(s.flag, default=s.default, type=str.upper, choices=ids, help=text)
    elif s.kind is str:
        p.add_argument(s.flag, default=s.default, help=text)
    else:
        extra = " (or 'auto')" if s.auto or s.auto_means is not None else ""
        p.add_argument(s.flag, default=str(s.default), help=f"{text}; {s.min:g}…{s.max:g}{extra}")


def _value(s, text: str):
    if text == "auto" and (s.auto or s.auto_means is not None):
        return s.default if s.auto else s.auto_means
    try:
        return s.kind(text) if s.kind is float else int(text)
    except ValueError:
        raise BatchError(f"{s.flag} takes {'a number' if s.kind is float else 'a whole number'}"
                         f"{' or auto' if s.auto or s.auto_means is not None else ''}, got {text!r}") from None


def build_parser(table) -> argparse.ArgumentParser:
    """The command line: every bake setting of ``table`` (:mod:`prt_addon.settings`) and the
    batch script's own options."""
    p = _Parser(prog="prt-bake", description="Batch PRT bake")
    p.add_argument("blend", nargs="?", help="the .blend to open (bpy module only)")
    for s in table.BAKE_SETTINGS:
        _add_setting(p, s)
    p.add_argument("--objects", default="", help="comma-separated object names")
    p.add_argument("--output", default="", help="where to save (default: over the input file)")
    p.add_argument("--dry-run", action="store_true", help="check and describe the bake, change nothing")
    p.add_argument("--shard", default="", help="bake part i of n (i/n) of the traced vertices into --output "
                                               "part.npz; nothing is saved to the .blend")
    p.add_argument("--shard-number", default="", help="bake shard k of n, counting from 1 (k/n, a farm's "
                                                      "task number): the same as --shard k-1/n")
    p.add_argument("--merge", nargs="+", default=[], help="part files of every shard (or patterns such as "
                                                         "'parts/part_*.npz'): write them into the scene (their "
                                                         "settings are used) and save")
    return p


BATCH_ONLY = ("blend", "objects", "output", "dry_run", "shard", "shard_number", "merge")


def _shard_from_number(text: str) -> str:
    """``"k/n"`` counting from 1 → the ``"i/n"`` of ``--shard``; BatchError otherwise."""
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise BatchError(f"--shard-number takes k/n counting from 1 (e.g. 1/4), got {text!r}") from None
    if not 1 <= k <= n:
        raise BatchError(f"--shard-number {text}: k must be 1 … n")
    return f"{k - 1}/{n}"


def _expand_parts(paths) -> list:
    """Every ``--merge`` argument as files: a pattern (``*``, ``?``, ``[``) expands to its matches,
    sorted; one that matches nothing, or a missing file, is an error."""
    import glob

    out = []
    for path in paths:
        if glob.has_magic(path):
            found = sorted(glob.glob(path))
            if not found:
                raise BatchError(f"--merge {path!r}: no part file matches")
            out += found
        elif not os.path.isfile(path):
            raise BatchError(f"--merge {path!r}: no such file")
        else:
            out.append(path)
    return out


def parse(argv):
    """Parse and check every option → ``(args, values)``; raises :class:`BatchError`."""
    table = _settings_table()
    args = build_parser(table).parse_args(argv)
    values = {}
    for s in table.BAKE_SETTINGS:
        raw = getattr(args, s.name)
        if s.kind in (int, float):
            values[s.name] = _value(s, raw)
            if raw == "auto" and s.auto:
                values[s.auto] = True
        else:
            values[s.name] = raw
    try:
        table.check(values)
    except ValueError as exc:
        raise BatchError(str(exc).replace("_", "-")) from None
    if args.output:
        _check_output(args.output)
    if args.shard_number:
        if args.shard:
            raise BatchError("give --shard or --shard-number, not both")
        args.shard = _shard_from_number(args.shard_number)
    if args.shard:
        try:
            _core_module("shards").parse_shard(args.shard)
        except ValueError as exc:
            raise BatchError(str(exc)) from None
    if args.shard and not args.output.endswith(".npz"):
        raise BatchError("--shard writes a part file: give --output part_i.npz")
    if args.shard and args.merge:
        raise BatchError("--shard and --merge are separate runs: bake the shards, then merge them")
    args.merge = _expand_parts(args.merge)
    return args, values


def installed_module():
    """The package name of an enabled PRT Bake, or None."""
    import bpy

    for name in bpy.context.preferences.addons.keys():
        if name == EXT_ID or name.endswith("." + EXT_ID):
            return name
    return None


def enable_this_checkout(user_dir: Path) -> str:
    """Enable the source checkout this script belongs to (developers: scripts/devext.py)."""
    devext_path = ROOT / "scripts" / "devext.py"
    if not devext_path.exists():
        raise BatchError("PRT Bake is not enabled in this Blender: enable it (Edit › Preferences › Add-ons) "
                         "and run again")
    spec = importlib.util.spec_from_file_location("prt_devext", devext_path)
    devext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(devext)
    return devext.enable_checkout(user_dir, "prt_dev", ROOT)[0]


def pick_objects(bpy, names: str):
    if names:
        wanted = list(dict.fromkeys(n.strip() for n in names.split(",") if n.strip()))
        missing = [n for n in wanted if n not in bpy.data.objects]
        if missing:
            raise BatchError(f"no object named {', '.join(missing)} in the file")
        return [bpy.data.objects[n] for n in wanted]
    selected = [o for o in bpy.context.view_layer.objects if o.select_get() and o.type == "MESH"]
    return selected or [o for o in bpy.context.view_layer.objects if o.type == "MESH"]


def _open(bpy, args) -> None:
    if args.blend:
        if not os.path.isfile(args.blend):
            raise BatchError(f"cannot open {args.blend!r}: no such file")
        try:
            bpy.ops.wm.open_mainfile(filepath=args.blend)
        except RuntimeError as exc:
            raise BatchError(f"cannot open {args.blend!r}: {exc}") from None
    if not bpy.data.filepath and not args.output:
        raise BatchError("no .blend file open: pass one (bpy module) or run blender with a file")


def _log(text: str) -> None:
    print(f"prt-bake: {text}", file=sys.stderr, flush=True)


def _drain(steps):
    last = -1
    while True:
        try:
            fraction, phase = next(steps)
        except StopIteration as stop:
            return stop.value
        except ValueError as exc:
            raise BatchError(str(exc)) from None
        pct = int(100 * fraction)
        if pct != last:
            _log(f"{pct:3d}% {phase}")
            last = pct


def _stale_report(bpy, module, objects) -> None:
    """Warn about existing bakes in the file that no longer match their scene."""
    attributes = importlib.import_module(f"{module}.operators.store.vertex_attributes")
    freshness = importlib.import_module(f"{module}.operators.store.freshness")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    by_name = {o.name_full: o for o in bpy.data.objects}
    for obj in objects:
        try:
            meta = attributes.read_meta(obj.data) if obj.type == "MESH" else None
        except ValueError as exc:  # metadata of another version: say so, bake on
            _log(f"warning: {exc}")
            continue
        if meta is not None:
            for reason in freshness.stale_reasons(obj, meta.depends, depsgraph, by_name):
                _log(f"warning: the existing bake of '{obj.name}' is out of date: {reason}")


def run(argv, user_dir: Path) -> int:
    args, values = parse(argv)
    import bpy

    _open(bpy, args)
    module = installed_module() or enable_this_checkout(user_dir)
    bake = importlib.import_module(f"{module}.operators.bake")
    bake_job = importlib.import_module(f"{module}.operators.job.bake_job")
    settings = importlib.import_module(f"{module}.prt_addon.settings")
    shards = importlib.import_module(f"{module}.prt_addon.shards")
    change = importlib.import_module(f"{module}.operators.guard").Change()  # the fixes, then the writes
    merged = None
    if args.merge:
        try:
            merged = shards.read_parts(args.merge)
        except ValueError as exc:
            raise BatchError(str(exc)) from None
        values, args.objects = merged.meta["settings"], ",".join(merged.meta["objects"])
        _log(f"merging {len(args.merge)} part(s) of {merged.meta['count']}; their settings are used")
    cfg = settings.check(values)
    objects = pick_objects(bpy, args.objects)
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    _stale_report(bpy, module, [o for o in bpy.data.objects if args.dry_run or o not in objects])
    try:
        with change.step():
            job, params, notes = bake.prepare(bpy.context, objects, cfg, dry_run=args.dry_run)
    except ValueError as exc:
        raise BatchError(str(exc)) from None
    note_level = importlib.import_module(f"{module}.operators.reporting").note_level
    for note in notes:
        _log(note if note_level(note) == "INFO" else f"warning: {note}")
    if job.plan is not None:
        for line in job.plan.explain().splitlines():
            _log(line)
    rays = job.plan.rays if job.plan is not None else (0 if cfg.mode == "UNSHADOWED"
                                                        else job.verts.shape[0] * params["samples"])
    _log(f"{len(job.receivers)} object(s) ({', '.join(o.name for o in job.receivers)}), "
         f"{job.rows_text()}, {len(job.occluders)} occluder triangles, mode {cfg.mode.lower()}, "
         f"degree {params['degree']}, {rays:,} rays")
    if args.dry_run:
        _log(bake_job.predict_job(job, params).describe())
        _log("dry run, nothing baked or saved")
        return 0
    if args.shard:
        return _bake_shard(args, job, params, values, shards, bake_job)
    result = (_merged_result(job, params, merged, shards, bake_job) if merged
              else _drain(bake_job.job_steps(job, params)))
    warnings, text = change.finish(lambda: bake.finish(bpy.context, job, params, result))
    for w in warnings:
        _log(f"warning: {w}")
    out = os.path.abspath(args.output) if args.output else bpy.data.filepath
    try:
        bpy.ops.wm.save_as_mainfile(filepath=out, copy=bool(args.output))
    except RuntimeError as exc:
        raise BatchError(f"cannot save {out!r}: {exc}") from None
    _log(f"{text}; saved {out}")
    return 0


def _traced(job) -> np.ndarray:
    """The vertices the bake traces: the plan's, or every vertex without a plan."""
    return np.arange(job.verts.shape[0]) if job.traced is None else np.asarray(job.traced, np.int64)


def _part_meta(job, values, shards) -> dict:
    """What every part of one bake shares (checked at the merge)."""
    inputs = job.inputs()
    return {"settings": values, "objects": [o.name for o in job.receivers], "vertices": int(job.verts.shape[0]),
            "traced": int(_traced(job).size), "digest": shards.digest(inputs.verts, inputs.tris,
                                                                                 inputs.normals)}


def _bake_shard(args, job, params, values, shards, bake_job) -> int:
    """Bake shard i/n of the plan's traced vertices into a part file; the .blend is not saved."""
    i, n = shards.parse_shard(args.shard)
    traced = _traced(job)
    budget = job.ray_budget(params["samples"])  # rays per row, as in one process
    cost = bake_job.estimate.vertex_costs(job.inputs(), traced, samples=params["samples"], mode=params["mode"],
                                          seed=params["seed"]) * (budget[traced] / params["samples"])
    first, end = shards.cost_bounds(cost, n)[i:i + 2]  # about equal time per shard (the same cuts in each)
    rows, share = traced[first:end], float(cost[first:end].sum() / max(cost.sum(), 1e-12))
    started = time.perf_counter()
    result, bounce = _drain(bake_job.ray_budgets.traced_steps(job.inputs(), rows, budget,
                                                               albedo=job.bounce_albedo(params["mode"]),
                                                               glossy_rows=job.stored_rows(), universe=traced,
                                                               **params))
    seconds = time.perf_counter() - started
    meta = dict(_part_meta(job, values, shards), shard=i, count=n, rays=int(result.rays))
    if result.reuse is not None:  # the merge states what reuse did over every part
        meta["reuse"] = result.reuse.record()
    if result.rgb_matrices:  # every shard traced the same diffuse solution: the same bounces
        meta.update(bounces=int(result.bounces), bounce_energy=[float(e) for e in result.bounce_energy])
    out = os.path.abspath(args.output)
    estimate = bake_job.estimate
    pilot_rows = np.intersect1d(estimate.noise_rows(job.noise_rows(params["samples"])[0]), rows)
    pilot = estimate.trace_noise_pilot(result, job.inputs(), pilot_rows)  # the merge then traces no ray
    predicted = None if result.reuse is None else np.intersect1d(result.reuse.accepted, rows)
    rows_of = (lambda values: None if values is None else values[rows])
    shards.write_part(out, rows, result.transport[rows], meta, glossy=result.glossy_rows(rows), bounce=bounce,
                      pilot=(pilot.rows, pilot.first, pilot.second), predicted=predicted,
                      direct=rows_of(result.direct), glossy_direct=rows_of(result.glossy_direct))
    extra = "" if bounce is None else f", {bounce.nnz:,} bounce entries"
    extra += f", part file {os.path.getsize(out) / max(rows.size, 1):,.0f} B per vertex"
    _log(f"shard {i}/{n}: {rows.size:,} of {meta['traced']:,} traced vertices, {result.rays:,} rays{extra}; "
         f"predicted {100 * share:.1f}% of the work, traced in {seconds:.2f} s; wrote {out}")
    return 0


def _merged_result(job, params, merged, shards, bake_job):
    """The bake result of the merged parts: the untraced rows as the plan makes them (0 rays),
    the traced rows from the parts — after checking they are parts of this very bake."""
    mine = _part_meta(job, merged.meta["settings"], shards)
    wrong = sorted(k for k in mine if mine[k] != merged.meta.get(k))
    if wrong:
        raise BatchError(f"the parts were baked from other geometry or settings ({', '.join(wrong)} differ): "
                         "bake the shards again from this file")
    if not np.array_equal(np.sort(merged.rows), np.sort(_traced(job))):
        raise BatchError("the parts do not cover the traced vertices exactly: bake the shards again")
    untraced = {k: v for k, v in params.items() if k != "spatial_reuse"}  # no row is traced here
    if merged.glossy_direct is not None:  # a bounced glossy bake's layout (no light: nothing is traced)
        untraced["radiance"] = np.zeros((job.verts.shape[0], (params["degree"] + 1) ** 2, 3), np.float32)
    result = _drain(bake_job.transport.bake_steps(inputs=job.inputs(), vertices=np.zeros(0, np.int64),
                                                  bounce_pass=False, **untraced))
    shards.fill(result, merged)
    if merged.pilot is not None:
        result.noise_pilot = bake_job.estimate.NoisePilot(*merged.pilot)
    if params["mode"] != "INTERREFLECTED":
        return result
    if merged.bounce is None:
        raise BatchError("the parts carry no bounce-operator entries (baked by another version): bake the shards again")
    fill = bake_job.ray_budgets.reuse_fill(job.inputs(), _traced(job), job.ray_budget(params["samples"]),
                                           params["samples"], params["mode"], merged.predicted)
    return bake_job.transport.bounce_result(result, merged.bounce, job.albedo, bounces=params["bounces"],
                                            tolerance=params["tolerance"], fill=fill)


def main():
    user_dir = Path(tempfile.mkdtemp(prefix="prt_batch_"))
    if "--" in sys.argv:  # blender -b file.blend --python batch.py -- args
        argv = sys.argv[sys.argv.index("--") + 1:]
    else:  # python batch.py file.blend args (bpy module): never touch the user's Blender config
        argv = sys.argv[1:]
        os.environ.setdefault("BLENDER_USER_RESOURCES", str(user_dir / "resources"))
    try:
        code = run(argv, user_dir)
    except BatchError as exc:
        print(f"prt-bake: error: {exc}", file=sys.stderr)
        code = 1
    except Exception as exc:  # noqa: BLE001 — one line and exit 1, never a traceback and status 0
        print(f"prt-bake: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    shutil.rmtree(user_dir, ignore_errors=True)
    _remove_session_folder()
    os._exit(code)  # ends a `blender -b` session with this status, before Blender re-creates user files


def _remove_session_folder() -> None:
    """Blender's own temporary folder of this session (``blender_XXXXXX``): ``os._exit`` skips the
    clean-up that would remove it."""
    bpy = sys.modules.get("bpy")
    folder = getattr(getattr(bpy, "app", None), "tempdir", "") if bpy is not None else ""
    if folder and os.path.basename(os.path.normpath(folder)).startswith("blender_"):
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()

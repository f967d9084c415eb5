"""`make study`: what accuracy costs in time, measured on reference scenes → out/study/.

Scenes (built in bpy, baked with the core on world-space arrays):
  convex  — a UV sphere alone (white sky): no occlusion, every sampler is exact;
  suzanne — Suzanne (subdivision 1) on a plane, lit by Blender's bundled forest.exr (L = 2);
  courtyard — the same scene under courtyard.exr (sunny: sharper light);
  cavity  — a spherical bowl, albedo 0.9 (white sky): deep occlusion and many bounces;
  floor   — a 4-vertex floor baked per texel under Suzanne (scripts/study_texels.py).

Error = relative RMS of the per-vertex shading against a converged reference: the QMC
bake at 65,536 samples (its own noise, from two seeds, is printed in the table).
Times are medians of repeats (3 below 1 s), in one run on this machine.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
import devext  # noqa: E402

USER_DIR = devext.isolate_user_resources()

import bpy  # noqa: E402
import numpy as np  # noqa: E402
import study_glossy  # noqa: E402
import study_texels  # noqa: E402
from bpy_scenes import add_mesh, cycles_vertex_bake, image_world, smooth_suzanne, world_triangles  # noqa: E402
from meshes import uv_sphere  # noqa: E402

from prt_addon import envmap, estimate, sh, shading, transport  # noqa: E402

SAMPLES = [16, 64, 256, 1024, 2048, 4096, 16384]
REF_SAMPLES = 65536
SAMPLERS = ("adaptive", "qmc", "iid", "grid")
LABELS = {"adaptive": "adaptive (ours)", "qmc": "uniform QMC (ours before)", "iid": "i.i.d. sphere",
          "grid": "GAMES202 jittered grid"}
EQUAL_ERROR = 0.001  # the equal-error comparison's target (issue 18: 0.1%)


def timed(fn, budget=1.0):
    t = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t
    if first > budget:
        return first, out
    times = [first]
    for _ in range(2):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def build_scenes():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    image_world(scene, folder / "forest.exr")
    forest = envmap.project_equirect(envmap.load_image(folder / "forest.exr").pixels, 12)
    courtyard = envmap.project_equirect(envmap.load_image(folder / "courtyard.exr").pixels, 2)
    plane = add_mesh("grid", x_subdivisions=24, y_subdivisions=24, size=5)
    monkey = smooth_suzanne(1)
    sv, st, _ = world_triangles([monkey, plane])
    white = envmap.project_constant([1, 1, 1], 12)
    return scene, monkey, plane, {
        "convex": (*uv_sphere(32, 64), white, None),
        "suzanne": (sv, st, forest, None),
        "courtyard": (sv, st, courtyard, None),
        "cavity": (*uv_sphere(40, 80, inward=True, z_max=0.6), white, 0.9),
    }


def shade(T, light):
    K = T.shape[1]
    return shading.shade(T, light[:K])


def sample_sweep(scenes, rows_out, lines):
    lines += ["## Samples per vertex: error vs time (shadowed, degree 2)", "",
              "Costs for 1% error beyond the largest sample count measured (16,384) are extrapolated with "
              "the fitted slope.", "",
              "| scene | sampler | slope | rays/vertex for 1% | seconds for 1% | × QMC rays | × QMC seconds |",
              "|---|---|---|---|---|---|---|"]
    curves, refs = {}, {}
    for name, (v, t, light, _) in scenes.items():
        if id(v) not in refs:  # one reference per geometry (uniform QMC: the sampler the study started from)
            refs[id(v)] = [transport.bake(v, t, mode="SHADOWED", degree=2, samples=REF_SAMPLES, seed=seed,
                                          sampler="qmc") for seed in (101, 202)]
        ref, ref2 = refs[id(v)]
        traced = max(1, int(transport.vertex_normals(v, t)[1].sum()))  # loose vertices trace nothing
        s_ref = shade(ref.transport, light)
        ref_noise = estimate.relative_rms(shade(ref2.transport, light), s_ref) / math.sqrt(2)
        lines_ref = f"reference noise of `{name}`: {100 * ref_noise:.3f}% RMS"
        per = {}
        for sampler in SAMPLERS:
            pts = []
            for S in SAMPLES:
                secs, res = timed(lambda S=S, sampler=sampler, v=v, t=t: transport.bake(
                    v, t, mode="SHADOWED", degree=2, samples=S, seed=1, sampler=sampler))
                err = estimate.relative_rms(shade(res.transport, light), s_ref)
                pts.append((S, res.rays / traced, secs, err))
                rows_out.append(dict(study="samples", scene=name, sampler=sampler, samples=S,
                                     rays_per_vertex=pts[-1][1], seconds=round(secs, 5), rel_error=err))
                print(f"{name:8s} {sampler:8s} S={S:6d} rays={res.rays:>11,} {secs:8.3f} s err={err:.5f}",
                      flush=True)
            per[sampler] = pts
        curves[name] = per
        for sampler, pts in per.items():
            S, rays, secs, err = map(np.array, zip(*pts))
            usable = err > max(3 * ref_noise, 1e-6)
            slope = -np.polyfit(np.log(S[usable]), np.log(err[usable]), 1)[0] if usable.sum() >= 2 else float("nan")
            r1, s1 = _at_error(rays, err, 0.01, slope), _at_error(secs, err, 0.01, slope)
            q = per["qmc"]
            qr = _at_error(np.array([p[1] for p in q]), np.array([p[3] for p in q]), 0.01, 0.75)
            qs = _at_error(np.array([p[2] for p in q]), np.array([p[3] for p in q]), 0.01, 0.75)
            lines.append(f"| {name} | {sampler} | {slope:.2f} | {_fmt(r1, '{:,.0f}')} | {_fmt(s1, '{:.3g}')} | "
                         f"{_ratio(r1, qr)} | {_ratio(s1, qs)} |")
        lines.append(f"| | {lines_ref} | | | | | |")
    equal_error_table(curves, lines)
    return curves


def equal_error_table(curves, lines):
    """Mean rays per vertex and seconds to :data:`EQUAL_ERROR`: adaptive vs uniform QMC."""
    lines += ["", f"## Equal error: rays per vertex and time to {100 * EQUAL_ERROR:.1f}% (shadowed, degree 2)", "",
              "Interpolated (log–log) between the sweep's points; rays are those traced, counted.", "",
              "| scene | adaptive: rays/vertex | uniform QMC: rays/vertex | rays ratio | adaptive: s | uniform: s "
              "| time ratio |", "|---|---|---|---|---|---|---|"]
    for name, per in curves.items():
        if "adaptive" not in per:
            continue
        got = {}
        for sampler in ("adaptive", "qmc"):
            S, rays, secs, err = map(np.array, zip(*per[sampler]))
            got[sampler] = (_at_error(rays, err, EQUAL_ERROR, 0.75), _at_error(secs, err, EQUAL_ERROR, 0.75))
        (ar, asec), (qr, qsec) = got["adaptive"], got["qmc"]
        lines.append(f"| {name} | {_fmt(ar, '{:,.0f}')} | {_fmt(qr, '{:,.0f}')} | {_fmt(ar / qr, '{:.2f}')} | "
                     f"{_fmt(asec, '{:.3g}')} | {_fmt(qsec, '{:.3g}')} | {_fmt(asec / qsec, '{:.2f}')} |")


def _at_error(x, err, target, slope=float("nan")):
    """Interpolate (log-log) the cost x at which the error falls to target.

    Past the last point the fitted law ``err ∝ cost^−slope`` extrapolates (cost grows ∝ S).
    """
    if err.max() < target:
        return float(x[0]) if err[0] < target else float("nan")
    if err[-1] >= target:
        if not np.isfinite(slope) or slope <= 0:
            return float("nan")
        return float(x[-1] * (err[-1] / target) ** (1.0 / slope))
    for i in range(len(err) - 1):
        if err[i] >= target > err[i + 1] > 0:
            f = (math.log(target) - math.log(err[i])) / (math.log(err[i + 1]) - math.log(err[i]))
            return math.exp(math.log(x[i]) + f * (math.log(x[i + 1]) - math.log(x[i])))
    return float("nan")


def _fmt(x, f):
    return "—" if not np.isfinite(x) else f.format(x)


def _ratio(a, b):
    return "—" if not (np.isfinite(a) and np.isfinite(b) and b > 0) else f"{a / b:.1f}×"


def degree_sweep(scenes, rows_out, lines):
    v, t, light, _ = scenes["suzanne"]
    high = transport.bake(v, t, mode="SHADOWED", degree=12, samples=4096, seed=3)
    ref = shade(high.transport, light)
    lines += ["", "## Degree: what the band limit costs (Suzanne, forest.exr, shadowed, 1,024 samples)", "",
              "| L | coefficients | shading error vs L = 12 | bake time |", "|---|---|---|---|"]
    out = []
    for L in range(1, 9):
        K = sh.sh_count(L)
        err = estimate.relative_rms(shade(high.transport[:, :K], light), ref)
        secs, _ = timed(lambda L=L: transport.bake(v, t, mode="SHADOWED", degree=L, samples=1024, seed=1))
        out.append((L, err, secs))
        rows_out.append(dict(study="degree", scene="suzanne", degree=L, seconds=round(secs, 4), rel_error=err))
        lines.append(f"| {L} | {K} | {100 * err:.2f}% | {secs:.2f} s |")
        print(f"degree {L}: err {err:.4f} time {secs:.2f}", flush=True)
    return out


def bounce_sweep(scenes, rows_out, lines):
    v, t, light, albedo = scenes["cavity"]
    lines += ["", "## Bounces (cavity, albedo 0.9, 1,024 samples)", "",
              "| bounces | energy added by the last bounce | bake time | time of the bounce |", "|---|---|---|---|"]
    prev, out = None, []
    for k in range(0, 6):
        mode = "SHADOWED" if k == 0 else "INTERREFLECTED"
        secs, res = timed(lambda k=k, mode=mode: transport.bake(v, t, mode=mode, degree=2, samples=1024, seed=1,
                                                               bounces=k, albedo=albedo))
        energy = res.bounce_energy[-1] if res.bounce_energy else 1.0
        step = secs - prev if prev is not None else secs
        prev = secs
        out.append((k, energy, secs))
        rows_out.append(dict(study="bounces", scene="cavity", bounces=k, seconds=round(secs, 4), rel_error=energy))
        lines.append(f"| {k} | {100 * energy:.2f}% | {secs:.2f} s | {step:+.2f} s |")
        print(f"bounces {k}: energy {energy:.4f} time {secs:.2f}", flush=True)
    return out


def budget_sweep(scenes, rows_out, lines):
    """The bounce gather's own ray budget (every k-th ray gathers; what bounds memory on large
    meshes): error of the interreflected shading against k = 1, and the bake time."""
    v, t, light, albedo = scenes["cavity"]
    lines += ["", "## Bounce ray budget (cavity, albedo 0.9, 1,024 samples, 3 bounces)", "",
              "| every k-th pilot ray gathers | gather rays per vertex | error vs k = 1 | bake time |",
              "|---|---|---|---|"]
    ref, out = None, []
    for k in (1, 2, 4, 8, 16):
        secs, res = timed(lambda k=k: transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=1024, seed=1,
                                                     bounces=3, albedo=albedo, bounce_stride=k))
        s = shade(res.transport, light)
        ref = s if ref is None else ref
        err = estimate.relative_rms(s, ref)
        out.append((k, err, secs))
        rows_out.append(dict(study="bounce_budget", scene="cavity", stride=k, seconds=round(secs, 4), rel_error=err))
        lines.append(f"| {k} | {transport.bounce_rays(transport.gather_rays(1024, 'adaptive'), k)} | "
                     f"{100 * err:.2f}% | {secs:.2f} s |")
        print(f"bounce stride {k}: err {err:.4f} time {secs:.2f}", flush=True)
    return out


def cycles_sweep(scene, monkey, plane, rows_out, lines, spp_list):
    """Our bake vs Cycles DIFFUSE DIRECT under the same band-limited (L = 2) world: the plain
    reconstruction (no window: it would change the light itself), clamped at 0 where it rings
    below — Cycles emits nothing there — and our light that image's own projection."""
    import tempfile

    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    coeffs = envmap.project_equirect(envmap.load_image(folder / "forest.exr").pixels, 2)
    img = np.maximum(envmap.render_equirect(coeffs, 128, 256), 0.0).astype(np.float32)
    path = Path(tempfile.mkdtemp()) / "forest_L2.exr"
    envmap.save_image(path, img)
    image_world(scene, path, "Band-limited")
    light = envmap.project_equirect(img, 2)
    v, t, offsets = world_triangles([monkey, plane])
    nm = len(monkey.data.vertices)
    ours_ref = shade(transport.bake(v, t, mode="SHADOWED", degree=2, samples=REF_SAMPLES, seed=5).transport, light)[:nm]
    cyc_ref = cycles_vertex_bake(scene, monkey, {"DIRECT"}, max(spp_list) * 4)
    lines += ["", "## Our bake vs Cycles DIFFUSE (direct) bake, Suzanne on a plane, band-limited forest", "",
              "The World: forest's plain degree-2 reconstruction, clamped at 0 (no window).", "",
              f"References: ours at {REF_SAMPLES:,} samples; Cycles at {max(spp_list) * 4} spp. They differ by "
              f"{100 * estimate.relative_rms(ours_ref, cyc_ref):.2f}% RMS (geometry handling: "
              "docs/how-it-works.md).", "",
              "| engine | samples | seconds | error vs own reference |", "|---|---|---|---|"]
    pts = {"ours": [], "cycles": []}
    for S in (16, 64, 256, 1024, 4096):
        secs, res = timed(lambda S=S: transport.bake(v, t, mode="SHADOWED", degree=2, samples=S, seed=1))
        err = estimate.relative_rms(shade(res.transport, light)[:nm], ours_ref)
        pts["ours"].append((S, secs, err))
        lines.append(f"| PRT Bake | {S} | {secs:.3f} | {100 * err:.2f}% |")
    for spp in spp_list:
        t0 = time.perf_counter()
        got = cycles_vertex_bake(scene, monkey, {"DIRECT"}, spp)
        secs = time.perf_counter() - t0
        err = estimate.relative_rms(got, cyc_ref)
        pts["cycles"].append((spp, secs, err))
        lines.append(f"| Cycles | {spp} | {secs:.3f} | {100 * err:.2f}% |")
        print(f"cycles spp {spp}: {secs:.2f} s err {err:.4f}", flush=True)
    for eng, p in pts.items():
        for S, secs, err in p:
            rows_out.append(dict(study="cycles", scene="suzanne", sampler=eng, samples=S, seconds=round(secs, 4),
                                 rel_error=err))
    o = _at_error(np.array([p[1] for p in pts["ours"]]), np.array([p[2] for p in pts["ours"]]), 0.01)
    c = _at_error(np.array([p[1] for p in pts["cycles"]]), np.array([p[2] for p in pts["cycles"]]), 0.01)
    lines.append(f"\nTime to 1% error: PRT Bake {_fmt(o, '{:.3g}')} s, Cycles {_fmt(c, '{:.3g}')} s "
                 f"({_ratio(c, o)} longer). Note Cycles bakes only Suzanne's {nm} vertices; ours bakes Suzanne and "
                 f"the plane ({len(v)} vertices) in that time.")
    return pts


def plots(out, curves, degrees, bounces, cyc):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(curves), figsize=(5 * len(curves), 8), squeeze=False)
    for col, (name, per) in enumerate(curves.items()):
        for row, (x_of, xlabel) in enumerate(((lambda p: p[1], "rays per vertex (traced)"),
                                              (lambda p: p[2], "bake time (s)"))):
            ax = axes[row][col]
            for sampler, pts in per.items():
                ax.loglog([x_of(p) for p in pts], [max(p[3], 1e-7) for p in pts], "o-", label=LABELS[sampler])
            ax.axhline(0.01, color="grey", lw=0.8, ls="--")
            ax.axhline(EQUAL_ERROR, color="grey", lw=0.8, ls=":")
            ax.set_title(f"{name}: shadowed, L = 2")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("relative RMS error")
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "samples_error_vs_time.png", dpi=110)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    L, err, secs = zip(*degrees)
    axes[0].semilogy(L, [100 * e for e in err], "o-")
    axes[0].set(title="band limit (Suzanne, forest)", xlabel="degree L", ylabel="shading error vs L=12 (%)")
    ax2 = axes[0].twinx()
    ax2.plot(L, secs, "s--", color="C1")
    ax2.set_ylabel("bake time (s)", color="C1")
    k, energy, bsecs = zip(*bounces)
    axes[1].semilogy(k[1:], [100 * e for e in energy[1:]], "o-")
    axes[1].set(title="bounces (cavity, albedo 0.9)", xlabel="bounce", ylabel="energy added (%)")
    ax3 = axes[1].twinx()
    ax3.plot(k, bsecs, "s--", color="C1")
    ax3.set_ylabel("bake time (s)", color="C1")
    for eng, pts in cyc.items():
        axes[2].loglog([p[1] for p in pts], [max(p[2], 1e-7) for p in pts], "o-",
                       label="PRT Bake" if eng == "ours" else "Cycles bake")
    axes[2].axhline(0.01, color="grey", lw=0.8, ls="--")
    axes[2].set(title="vs Cycles (Suzanne on a plane)", xlabel="time (s)", ylabel="relative RMS error")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(out / "degree_bounces_cycles.png", dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="out/study")
    ap.add_argument("--quick", action="store_true", help="fewer samples (a smoke run, not the figures)")
    args = ap.parse_args(argv)
    global SAMPLES, REF_SAMPLES
    spp = [4, 16, 64, 256]
    if args.quick:
        SAMPLES, REF_SAMPLES, spp = [16, 64, 256], 4096, [4, 16]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    devext.enable_checkout(USER_DIR)
    scene, monkey, plane, scenes = build_scenes()
    rows, lines = [], ["# Accuracy vs time", "", __doc__.strip().split("\n\n", 1)[1], ""]
    t0 = time.perf_counter()
    curves = sample_sweep(scenes, rows, lines)
    degrees = degree_sweep(scenes, rows, lines)
    bounces = bounce_sweep(scenes, rows, lines)
    budget_sweep(scenes, rows, lines)
    cyc = cycles_sweep(scene, monkey, plane, rows, lines, spp)
    plots(out, curves, degrees, bounces, cyc)
    mv, mt, _ = world_triangles([monkey])
    texel_curves = study_texels.texel_sweep(mv[mt], scenes["suzanne"][2][:9], rows, lines, args.quick)
    study_texels.plot(out, texel_curves)
    lines += ["", "![texels](texels_error_vs_time.png)"]
    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    study_glossy.glossy_sweep(*scenes["courtyard"][:2], folder / "courtyard.exr", rows, lines)
    study_glossy.compression_sweep(*scenes["courtyard"][:2], folder / "courtyard.exr", rows, lines, timed)
    lines += ["", "![samples](samples_error_vs_time.png)", "", "![degree, bounces, Cycles](degree_bounces_cycles.png)",
              "", f"Study time: {time.perf_counter() - t0:.0f} s."]
    (out / "study.md").write_text("\n".join(lines) + "\n")
    keys = sorted({k for r in rows for k in r})
    with open(out / "study.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print("\n".join(lines))


if __name__ == "__main__":
    main()

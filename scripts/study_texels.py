"""`make study`'s texel part: resolution × samples vs error and time for a 4-vertex floor baked per
texel under Suzanne (forest light, shadowed, degree 2).

Error = relative RMS of the floor's shading against a reference bake (the highest resolution at
4× the most samples), every bake read bilinearly at the reference's texel centres — so it holds
both the noise and what a coarser resolution cannot show. Time = placement + rays + completion.
"""

from __future__ import annotations

import time

import numpy as np

from prt_addon import estimate, seams, shading, texels, transport
from prt_addon.bake_input import BakeInput

FLOOR = np.array([[-2.5, -2.5, 0.0], [2.5, -2.5, 0.0], [2.5, 2.5, 0.0], [-2.5, 2.5, 0.0]])
FLOOR_TRIS = np.array([[0, 1, 2], [0, 2, 3]])


def bake_floor(occluders, R: int, samples: int, seed: int = 1) -> tuple:
    """→ (the filled texel transport (R, R, K), its validity (R, R), seconds)."""
    t = time.perf_counter()
    tri_uv = (FLOOR[FLOOR_TRIS][..., :2] + 2.5) / 5.0
    up = np.tile([0.0, 0.0, 1.0], (2, 3, 1))
    pts = texels.rasterize(tri_uv, R, R)
    pos, normals = texels.surface(pts, FLOOR, FLOOR_TRIS, up)
    scale = texels.texel_size(pts, FLOOR, FLOOR_TRIS, tri_uv)
    corners_up = np.tile([0.0, 0.0, 1.0], (4, 1))
    inputs = BakeInput.build(np.vstack([FLOOR, pos]), FLOOR_TRIS, np.vstack([corners_up, normals]), occluders,
                             scale=np.r_[np.zeros(4), scale])
    rows = np.arange(4, 4 + pts.P)
    res = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=samples, seed=seed, vertices=rows)
    flat, known = texels.resolve(res.transport[rows], pts)
    img = texels.fill(flat.reshape(R, R, -1), known.reshape(R, R))
    one, two = seams.find(FLOOR_TRIS, tri_uv, up, R, R)
    img = seams.stitch(img, known.reshape(R, R), one, two)
    inputs.close()
    return img, known.reshape(R, R), time.perf_counter() - t


def texel_sweep(occluders, light, rows_out, lines, quick: bool = False):
    resolutions = [32, 64, 128] if quick else [32, 64, 128, 256]
    samples = [64, 256] if quick else [64, 256, 1024]
    R_ref, S_ref = resolutions[-1], 4 * samples[-1]
    ref, valid, _ = bake_floor(occluders, R_ref, S_ref, seed=7)
    c = (np.arange(R_ref) + 0.5) / R_ref
    u, v = np.meshgrid(c, c, indexing="xy")
    uv = np.column_stack([u.ravel(), v.ravel()])[valid.ravel()]
    truth = shading.shade(texels.sample(ref, uv), light)
    lines += ["", "## Per texel: resolution × samples (a 4-vertex floor under Suzanne, forest, shadowed, L = 2)", "",
              f"Reference: {R_ref}² texels at {S_ref:,} samples. Error at the reference's texel centres "
              "(noise and resolution together); time includes placement and completion.", "",
              "| resolution | samples | texels | seconds | error |", "|---|---|---|---|---|"]
    curves = {}
    for R in resolutions:
        for S in samples:
            img, _, secs = bake_floor(occluders, R, S)
            err = estimate.relative_rms(shading.shade(texels.sample(img, uv), light), truth)
            curves.setdefault(R, []).append((S, secs, err))
            lines.append(f"| {R}² | {S} | {R * R:,} | {secs:.2f} | {100 * err:.2f}% |")
            rows_out.append(dict(study="texels", scene="floor", sampler="qmc", samples=S, resolution=R,
                                 seconds=round(secs, 4), rel_error=err))
            print(f"texels {R}² × {S}: {secs:.2f} s, error {err:.4f}", flush=True)
    return curves


def plot(out, curves) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for R, pts in curves.items():
        ax.loglog([p[1] for p in pts], [max(p[2], 1e-7) for p in pts], "o-", label=f"{R}² texels")
    ax.axhline(0.01, color="grey", lw=0.8, ls="--")
    ax.set(title="4-vertex floor per texel: error vs time", xlabel="bake time (s)", ylabel="relative RMS error")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "texels_error_vs_time.png", dpi=110)

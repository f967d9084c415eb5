"""The glossy part of `make study`: degree × roughness against error, and what each degree costs.

Scene: the study's Suzanne on a plane under courtyard.exr. Reference: for 48 vertices that face
two eyes, a brute-force integral of the GGX lobe at that view × visibility × the *image itself* (no
SH anywhere): 192² stratified directions over each vertex's hemisphere, traced once, the HDRI
looked up per direction (nearest texel), reweighted per roughness. PRT: the glossy bake at
4,096 rays per vertex, the light projected at the bake's degree,
:func:`prt_addon.shading.shade_glossy` (the view lobe; a lobe sharper than the degree carries
is shown band-limited: marked ``*``). Error: relative RMS over the vertices and eyes. Costs: the
whole scene's glossy bake at 1,024 rays per vertex and one light change (``M·L`` for every vertex), medians in one run.
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from prt_addon import cpca, envmap, glossy, lobes, sh, shading, transport, view_lobes
from prt_addon.bake_input import BakeInput

DEGREES = (2, 3, 4, 6, 8)
ROUGHNESS = (0.4, 0.5, 0.6, 0.7, 0.8, 1.0)
EYES = (np.array([6.0, -8.0, 4.0]), np.array([-7.0, 3.0, 6.0]))


def _lookup(pixels, dirs):
    """Nearest-texel equirect lookup (Blender's convention, row 0 at the top)."""
    H, W, _ = pixels.shape
    u = 0.5 - np.arctan2(dirs[:, 1], dirs[:, 0]) / (2 * np.pi)
    v = 0.5 + np.arctan2(dirs[:, 2], np.hypot(dirs[:, 0], dirs[:, 1])) / np.pi
    col = np.clip((u * W).astype(int), 0, W - 1)
    row = np.clip(((1.0 - v) * H).astype(int), 0, H - 1)
    return pixels[row, col].astype(np.float64)


def _hemisphere(n, rng, n_side=192):
    a, b = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
    z = (a.ravel() + rng.random(a.size)) / n_side
    phi = 2 * np.pi * (b.ravel() + rng.random(a.size)) / n_side
    s = np.sqrt(1 - z * z)
    t = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    local = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    return local @ np.stack([t, np.cross(n, t), n])


def references(inp, rows, pixels, rng):
    """Per row: (directions, visible radiance (N, 3)) for the brute force, traced once."""
    out = []
    for i in rows:
        d = _hemisphere(inp.normals[i], rng)
        blocked = inp.tracer().occluded_here(np.repeat(inp.origins[i:i + 1], d.shape[0], 0), d.astype(np.float32))
        out.append((d, _lookup(pixels, d) * (~blocked)[:, None] * (2 * np.pi / d.shape[0])))
    return out


def brute(refs, inp, rows, views, rough):
    vals = []
    for (d, radiance), i, v in zip(refs, rows, views):
        vals.append(view_lobes.world_reflectance(d, inp.normals[i], v, rough) @ radiance)
    return np.array(vals)


def glossy_sweep(verts, tris, image_path, rows_out, lines):
    pixels = envmap.load_image(str(image_path)).pixels
    inp = BakeInput.build(verts, tris)
    rng = np.random.default_rng(5)
    facing = [np.einsum("vi,vi->v", inp.normals, eye - verts) > 0.1 * np.linalg.norm(eye - verts, axis=1)
              for eye in EYES]  # seen by both eyes: a vertex facing away is not on screen
    rows = rng.choice(np.flatnonzero(inp.valid & facing[0] & facing[1]), 48, replace=False)
    views = [(eye - verts[rows]) / np.linalg.norm(eye - verts[rows], axis=1, keepdims=True) for eye in EYES]
    refs = references(inp, rows, pixels, rng)
    truth = {r: np.vstack([brute(refs, inp, rows, v, r) for v in views]) for r in ROUGHNESS}
    lines += ["", "## Glossy PRT: degree × roughness", "", __doc__.strip().split("\n\n", 1)[1], "",
              "| degree | " + " | ".join(f"roughness {r}" for r in ROUGHNESS) + " | bake 1,024 rays/vertex | "
              "one light change |", "|---" * (len(ROUGHNESS) + 3) + "|"]
    for degree in DEGREES:
        light = envmap.project_equirect(pixels, degree)
        res = transport.bake(inputs=inp, mode="GLOSSY", degree=degree, samples=4096, vertices=rows)
        M = glossy.unpack_symmetric(res.glossy[rows], light.shape[0], np.float64)
        cells = []
        for r in ROUGHNESS:
            prt = np.vstack([shading.shade_glossy(M, light, inp.normals[rows], v, r) for v in views])
            err = float(np.sqrt(np.mean((prt - truth[r]) ** 2) / np.mean(truth[r] ** 2)))
            clamped = not lobes.representable(r, degree)
            cells.append(f"{100 * err:.1f}%{'*' if clamped else ''}")
            rows_out.append(dict(sweep="glossy", degree=degree, roughness=r, error=err, clamped=clamped))
        t = time.perf_counter()
        full = transport.bake(inputs=inp, mode="GLOSSY", degree=degree, samples=1024)
        bake_s = time.perf_counter() - t
        t = time.perf_counter()
        glossy.transferred(full.glossy, light)
        relight_ms = 1e3 * (time.perf_counter() - t)
        lines.append(f"| {degree} | " + " | ".join(cells) + f" | {bake_s:.2f} s | {relight_ms:.1f} ms |")
        rows_out.append(dict(sweep="glossy cost", degree=degree, seconds=bake_s, relight_ms=relight_ms))
    inp.close()
    lines += ["", f"{inp.V:,} vertices. `*`: the lobe is sharper than the degree carries "
              f"(λ_(L+1) > {lobes.CUT}: sharper than roughness "
              + ", ".join(f"{lobes.min_roughness(d):.2f} (degree {d})" for d in DEGREES)
              + "); it is shown band-limited."]


COMPRESSIONS = ((16, 4), (32, 8), (64, 8), (64, 16), (128, 16))  # (clusters, basis matrices)


def compression_sweep(verts, tris, image_path, rows_out, lines, timed):
    """Clustered PCA (:mod:`prt_addon.cpca`) of the scene's glossy bake at degrees 3 and 4 (1,024
    rays): per (clusters, basis) the floats per vertex, the stated error (the matrices'), the error
    of the incident light ``M·L`` under courtyard.exr against the raw matrices', the fit's time and
    one light change's (raw: one product over the packed triangles); ``timed(fn) → (seconds,
    result)`` is the study's timer."""
    pixels = envmap.load_image(str(image_path)).pixels
    inp = BakeInput.build(verts, tris)
    lines += ["", "## Glossy PRT: compressed transfer (clustered PCA)", "", compression_sweep.__doc__.split("\n\n")[0]
              .replace("\n    ", " ").strip(), "",
              "| degree | clusters × basis | floats / vertex | stated error | M·L error | fit | light change |",
              "|---|---|---|---|---|---|---|"]
    for degree in (3, 4):
        K = sh.sh_count(degree)
        light = envmap.project_equirect(pixels, degree)
        res = transport.bake(inputs=inp, mode="GLOSSY", degree=degree, samples=1024)
        raw_s, raw = timed(partial(glossy.transferred, res.glossy, light))
        lines.append(f"| {degree} | raw | {res.glossy.shape[1]} | — | — | — | {1e3 * raw_s:.2f} ms |")
        for clusters, basis in COMPRESSIONS:
            t = time.perf_counter()
            comp = cpca.compress(res.glossy, K, False, clusters, basis)
            fit_s = time.perf_counter() - t
            relight_s, shown = timed(partial(cpca.incident, comp, K, False, light))
            ms = 1e3 * relight_s
            err = float(np.sqrt(np.mean((shown - raw) ** 2) / np.mean(raw ** 2)))
            lines.append(f"| {degree} | {clusters} × {basis} | {comp.floats() / inp.V:.1f} | {100 * comp.error:.2f}% | "
                         f"{100 * err:.2f}% | {fit_s:.2f} s | {ms:.2f} ms |")
            rows_out.append(dict(sweep="glossy compression", degree=degree, clusters=clusters, basis=basis,
                                 floats=comp.floats() / inp.V, stated=comp.error, error=err, fit_s=fit_s,
                                 relight_ms=ms))
    inp.close()


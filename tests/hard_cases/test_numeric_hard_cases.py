"""Hard cases for the numeric core: each asserts finite output AND a stated tolerance.

The hard-case table (docs/hard-cases.md) lists these by the number in their docstring.
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshes import grid_plane, merge, uv_sphere
from quadrature import exact_sphere_quadrature, random_dirs

from prt_addon import adaptive, envmap, rotation, sh, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)
ROOT = Path(__file__).resolve().parents[2]


def white_shading(res):
    return shading.shade(res.transport, envmap.project_constant([1, 1, 1], res.degree))[:, 0]


# ----------------------------------------------------------------------------- SH / rotation
@pytest.mark.parametrize("L", [0, 1, 10, 25, 40])
def test_h01_orthonormal_to_degree_40(L):
    """H01: SH of degree 0…40 orthonormal under an exact quadrature (≤ 1e-9)."""
    dirs, w = exact_sphere_quadrature(2 * L)
    Y = sh.eval_sh(dirs, L)
    assert np.all(np.isfinite(Y))
    assert np.abs(Y.T @ (Y * w[:, None]) - np.eye(sh.sh_count(L))).max() <= 1e-9


def test_h02_poles_and_axes():
    """H02: exactly on the poles and axes, values are finite and the azimuthal terms vanish at the poles."""
    axes = np.vstack([np.eye(3), -np.eye(3)])
    Y = sh.eval_sh(axes, 30)
    assert np.all(np.isfinite(Y))
    poles = Y[[2, 5]]
    m = np.concatenate([np.arange(-l, l + 1) for l in range(31)])
    assert np.abs(poles[:, m != 0]).max() <= 1e-13


def test_h03_unnormalised_and_zero_directions():
    """H03: un-normalised input is normalised (≤ 1e-14); zero-length input is rejected."""
    d = random_dirs(100, seed=1)
    np.testing.assert_allclose(sh.eval_sh(d * 1e-150, 4), sh.eval_sh(d, 4), atol=1e-14)
    np.testing.assert_allclose(sh.eval_sh(d * 1e150, 4), sh.eval_sh(d, 4), atol=1e-14)
    with pytest.raises(ValueError, match="zero-length"):
        sh.eval_sh(np.vstack([d, [0, 0, 0]]), 2)


@pytest.mark.parametrize("eps", [1e-7, -1e-7, 0.0])
def test_h04_rotation_near_gimbal_lock(eps):
    """H04: Euler angles within 1e-7 of gimbal lock rotate exactly (≤ 1e-12 vs the rotated function)."""
    c, s = math.cos(math.pi / 2 + eps), math.sin(math.pi / 2 + eps)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    coeffs = np.random.default_rng(0).normal(size=sh.sh_count(6))
    d = random_dirs(200, seed=2)
    np.testing.assert_allclose(sh.eval_sh(d, 6) @ rotation.rotate_coeffs(coeffs, R), sh.eval_sh(d @ R, 6) @ coeffs,
                               atol=1e-12)


def test_h05_improper_and_non_orthogonal_rotations():
    """H05: reflections and scaled matrices are rejected; 1e-9 drift is re-orthonormalised (≤ 4e-15)."""
    with pytest.raises(ValueError, match="improper"):
        rotation.rotate_coeffs(np.ones(4), -np.eye(3))
    with pytest.raises(ValueError, match="not a rotation"):
        rotation.rotate_coeffs(np.ones(4), np.diag([1.0, 1.0, 1.01]))
    R = rotation.orthonormalize(np.eye(3) + 1e-9 * np.random.default_rng(3).normal(size=(3, 3)))
    assert np.abs(R @ R.T - np.eye(3)).max() <= 4e-15 and np.linalg.det(R) > 0


def test_h06_ten_thousand_composed_rotations():
    """H06: 10⁴ composed incremental rotations (a full turn about a tilted axis) drift ≤ 1e-9."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    a = 2 * math.pi / 10_000
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    step = np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K
    D = rotation.sh_rotation(step, 6)
    c0 = np.random.default_rng(4).normal(size=sh.sh_count(6))
    c = c0.copy()
    for _ in range(10_000):
        c = D @ c
    assert np.abs(c - c0).max() <= 1e-9


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3), st.integers(0, 8))
def test_h07_property_rotation_preserves_norm_and_matches_function(angles, L):
    """H07 (hypothesis): for random Euler angles and degrees, rotation preserves ‖c‖ (≤ 1e-12) and
    equals evaluating the rotated function (≤ 1e-10)."""
    a, b, g = angles
    Rz = lambda t: np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])  # noqa: E731
    Rx = lambda t: np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])  # noqa: E731
    R = Rz(a) @ Rx(b) @ Rz(g)
    c = np.random.default_rng(L).normal(size=sh.sh_count(L))
    r = rotation.rotate_coeffs(c, R)
    assert abs(np.linalg.norm(r) - np.linalg.norm(c)) <= 1e-12 * max(1, np.linalg.norm(c))
    d = random_dirs(50, seed=L + 1)
    np.testing.assert_allclose(sh.eval_sh(d, L) @ r, sh.eval_sh(d @ R, L) @ c, atol=1e-10)


# ----------------------------------------------------------------------------- lighting
def test_h08_bright_sun_nonneg_window_keeps_reconstruction_positive():
    """H08: a 1e5× sun on a dim sky: finite float64 projection; the non-negative window keeps the
    reconstruction ≥ 0 everywhere (while the plain one rings below −1% of the peak)."""
    H, W = 128, 256
    img = np.full((H, W, 3), 0.01, np.float32)
    img[30, 70] = 1e5 * 0.01
    for L in (2, 6):
        c = envmap.project_equirect(img, L)
        assert np.all(np.isfinite(c))
        d = random_dirs(20000, seed=5)
        plain = envmap.reconstruct(c, d)
        windowed = envmap.reconstruct(sh.apply_window(c, "nonneg"), d)
        assert windowed.min() >= -1e-9 * windowed.max()
        assert plain.min() < -1e-2 * plain.max()


def test_h09_nan_inf_negative_pixels(tmp_path):
    """H09: NaN/Inf/negative pixels are replaced, reported, and the projection equals the clean image's."""
    pytest.importorskip("OpenImageIO")
    img = np.full((16, 32, 3), 0.5, np.float32)
    dirty = img.copy()
    dirty[3, 4] = [np.nan, np.inf, -np.inf]
    dirty[5, 6, 1] = -3.0
    path = tmp_path / "dirty.exr"
    envmap.save_image(path, dirty)
    loaded = envmap.load_image(path)
    assert len(loaded.warnings) == 2
    clean = img.copy()
    clean[3, 4] = 0
    clean[5, 6, 1] = 0
    np.testing.assert_allclose(envmap.project_equirect(loaded.pixels, 3), envmap.project_equirect(clean, 3),
                               atol=1e-12)


@pytest.mark.parametrize("shape", [(1, 1), (2, 1), (1, 2)])
def test_h10_one_pixel_environments(shape):
    """H10: 1×1, 2×1 and 1×2 environments project finitely; a constant one gives exactly L00 (≤ 1e-12)."""
    c = envmap.project_equirect(np.full((*shape, 3), 0.7), 4)
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(c[0], 2 * math.sqrt(math.pi) * 0.7, rtol=1e-12)
    assert np.abs(c[1:]).max() <= 1e-12


def test_h11_mismatched_cubemap_faces():
    """H11: cubemap faces of different sizes, or not square, are an error naming the faces."""
    faces = {f: np.ones((8, 8, 3)) for f in envmap.FACE_NAMES}
    faces["posz"] = np.ones((8, 4, 3))
    with pytest.raises(ValueError, match="posz 8×4"):
        envmap.project_cubemap(faces, 2)


def test_h12_srgb_8bit_vs_linear(tmp_path):
    """H12: the same radiance as an 8-bit sRGB PNG and as a float EXR projects alike (≤ 1% of L00)."""
    pytest.importorskip("OpenImageIO")
    H, W = 32, 64
    d = envmap.equirect_directions(H, W)
    linear = (0.2 + 0.6 * np.clip(d[..., 2:3], 0, 1) * np.array([1.0, 0.8, 0.6])).astype(np.float32)
    srgb = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    png, exr = tmp_path / "env.png", tmp_path / "env.exr"
    envmap.save_image(png, (srgb * 255 + 0.5).astype(np.uint8))
    envmap.save_image(exr, linear)
    a = envmap.project_equirect(envmap.load_image(png).pixels, 2)
    b = envmap.project_equirect(envmap.load_image(exr).pixels, 2)
    assert np.abs(a - b).max() <= 0.01 * b[0].max()


# ----------------------------------------------------------------------------- geometry
def test_h13_degenerate_triangles_and_bad_normals():
    """H13: zero-area / repeated-index triangles and zero/NaN normals give finite transport; the good
    vertices of the valid triangle shade to 1 under a white sky (≤ 1e-6, unshadowed)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2], [3, 3, 3], [4, 4, 4.0]])
    t = np.array([[0, 1, 2], [3, 4, 5], [3, 3, 3]])  # collinear sliver, a point
    normals = np.array([[0, 0, 0], [np.nan] * 3, [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0.0]])
    for mode in transport.MODES:
        res = transport.bake(v, t, normals, mode=mode, degree=2, samples=8, albedo=0.5, bounces=1)
        assert np.all(np.isfinite(res.transport))
    res = transport.bake(v, t, normals, mode="UNSHADOWED", degree=2)
    np.testing.assert_allclose(white_shading(res)[:3], 1.0, atol=1e-6)


def test_h14_duplicate_and_loose_vertices():
    """H14: duplicate vertices bake like their twins (≤ 1e-6); loose vertices get exactly 0 and a warning."""
    v, t = grid_plane(2.0, 2)
    v = np.vstack([v, v[:1], [[9, 9, 9]]])  # a duplicate of vertex 0 (unused) and a loose vertex
    t = np.vstack([t, [[len(v) - 2, 1, 4]]])  # the duplicate used by one extra triangle
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64)
    s = white_shading(res)
    assert abs(s[len(v) - 2] - s[0]) <= 1e-6  # both unoccluded on the plane: float32 rounding only
    assert np.all(res.transport[-1] == 0) and res.invalid_vertices == 1 and res.warnings


def test_h15_non_manifold_edge():
    """H15: three triangles on one edge (a non-manifold fin) bake finitely, shading within [0, 1 + 1e-6]."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1.0]])
    t = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=256, albedo=0.7, bounces=3)
    s = white_shading(res)
    assert np.all(np.isfinite(s)) and s.min() >= 0 and s.max() <= 1 + 1e-6


def test_h16_inward_flipped_plane_under_uniform_sky():
    """H16: a plane with flipped normals still sees a uniform sky: shading 1 (≤ 1%)."""
    v, t = grid_plane(2.0, 4)
    res = transport.bake(v, t[:, ::-1], mode="SHADOWED", degree=2, samples=64)
    np.testing.assert_allclose(white_shading(res), 1.0, rtol=1e-2)
    T, _ = res.transport, None
    assert np.all(T[:, 2] < 0)  # it faces −Z


def test_h17_single_triangle():
    """H17: a single triangle shades to exactly its albedo under a white sky (interreflected, ≤ 1e-6)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    res = transport.bake(v, np.array([[0, 1, 2]]), mode="INTERREFLECTED", degree=1, samples=16, albedo=0.3)
    np.testing.assert_allclose(shading.shade(res.transport, envmap.project_constant([1, 1, 1], 1)), 0.3, atol=1e-6)


def test_h18_one_sided_thin_wall():
    """H18: two back-to-back faces 1e-5 apart (a thin wall): each side still sees its full half-space,
    shading 1 (≤ 1%), i.e. no leak or self-hit across the wall."""
    front = grid_plane(2.0, 4)
    back_v = front[0].copy()
    back_v[:, 2] -= 1e-5
    v, t = merge(front, (back_v, front[1][:, ::-1]))
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=256)
    np.testing.assert_allclose(white_shading(res), 1.0, rtol=1e-2)


def test_h19_coplanar_overlapping_faces():
    """H19: two coincident copies of a plane do not shadow each other: shading 1 (≤ 1%)."""
    v, t = merge(grid_plane(2.0, 4), grid_plane(2.0, 4))
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=128)
    np.testing.assert_allclose(white_shading(res), 1.0, rtol=1e-2)


@pytest.mark.parametrize("sampler", ["adaptive", "qmc"])
@pytest.mark.parametrize("scale", [1e-4, 1e4])
def test_h20_extreme_scene_scale_has_no_acne(scale, sampler):
    """H20: sphere over plane at scale 1e-4 and 1e4 shades like scale 1 with the same rays: no
    systematic darkening (|mean Δ| ≤ 1e-4, mean |Δ| ≤ 2e-4); ≤ 2% of vertices differ, each by at
    most 2 of 128 grazing rays (float32 rounding of edges) — for the adaptive sampler at 512, by
    at most 1.5 of its 205 pilot rays (a flipped pilot ray moves the inferred visibility of its
    fine directions) — where acne would darken most vertices."""
    v, t = merge(grid_plane(10.0, 20), uv_sphere(16, 32, radius=1.0, center=(0, 0, 2)))
    S = 512 if sampler == "adaptive" else 128
    ref = white_shading(transport.bake(v, t, mode="SHADOWED", degree=2, samples=S, sampler=sampler))
    got = white_shading(transport.bake(v * scale, t, mode="SHADOWED", degree=2, samples=S, sampler=sampler))
    d = got - ref
    unit = 1.5 / adaptive.pilot_size(S) if sampler == "adaptive" else 2 / S
    assert abs(d.mean()) <= 1e-4 and np.abs(d).mean() <= 2e-4
    assert (np.abs(d) > 1e-6).mean() <= 0.02 and np.abs(d).max() <= unit + 1e-6


def test_h21_million_triangle_mesh_memory_is_bounded():
    """H21: a 1 M-triangle mesh (shadowed, 16 samples) bakes in a subprocess whose working set,
    measured from a peak reset after the mesh is built, stays below the output + 450 MB
    (measured 360 MB + 17 MB output here: the BVH, the inputs and the ray batches; the bound
    leaves 20% for other machines and breaks if the working set grows by a third)."""
    code = r"""
import numpy as np
import memwatch
from meshes import grid_plane
from prt_addon import transport
v, t = grid_plane(10.0, 708)
base = memwatch.start()
res = transport.bake(v, t, mode='SHADOWED', degree=2, samples=16)
grew = memwatch.peak_above(base)
assert np.all(np.isfinite(res.transport))
print(len(t), grew, res.transport.nbytes / 2**20)
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr
    n_tris, grew_mb, out_mb = run.stdout.split()
    assert int(n_tris) >= 1_000_000
    assert float(grew_mb) <= float(out_mb) + 450, run.stdout


# ----------------------------------------------------------------------------- transport
def test_h22_albedo_zero():
    """H22: albedo 0 → interreflected transport exactly 0, no bounce pass."""
    v, t = uv_sphere(12, 24, inward=True, z_max=0.5)
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=32, albedo=0.0)
    assert np.abs(res.transport).max() == 0 and res.bounces == 0


def test_h23_albedo_one_series_stops():
    """H23: albedo 1 in a nearly closed cavity: the bounce series stops (cap) and stays finite and
    bounded by the closed-form limit ρf/(1−ρ(1−f)) = 1 (≤ 1 + 1e-3)."""
    v, t = uv_sphere(16, 32, inward=True, z_max=0.95)
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=64, albedo=1.0, max_bounces=40)
    s = white_shading(res)
    assert res.bounces <= 40 and np.all(np.isfinite(s)) and s.max() <= 1 + 1e-3


def test_h24_albedo_above_one_is_clamped():
    """H24: albedo 1.5 is clamped to 1 with a warning: result equal to the albedo-1 bake (≤ 1e-7)."""
    v, t = uv_sphere(12, 24, inward=True, z_max=0.5)
    over = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=32, albedo=1.5, bounces=3)
    one = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=32, albedo=1.0, bounces=3)
    assert any("clamped" in w for w in over.warnings)
    np.testing.assert_allclose(over.transport, one.transport, atol=1e-7)


@pytest.mark.parametrize("samples", [1, 3, 7, 1000])
def test_h25_one_and_odd_sample_counts(samples):
    """H25: 1 sample and non-powers of two: finite, and the unoccluded plane still shades to 1 (≤ 1e-5)."""
    v, t = grid_plane(2.0, 2)
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=samples)
    assert np.all(np.isfinite(res.transport))
    np.testing.assert_allclose(white_shading(res), 1.0, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 40), st.integers(0, 2**31 - 1))
def test_h26_property_random_meshes_are_finite_and_bounded(n_points, seed):
    """H26 (hypothesis): random triangle soups bake finitely; shadowed shading under a white sky is
    within [0, 1 + 1e-6] and interreflected within [0, albedo/(1−albedo)]."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n_points, 3))
    t = rng.integers(0, n_points, size=(max(1, n_points), 3))
    s = white_shading(transport.bake(v, t, mode="SHADOWED", degree=1, samples=16, seed=seed % 7))
    assert np.all(np.isfinite(s)) and s.min() >= -1e-6 and s.max() <= 1 + 1e-6
    ir = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=16, albedo=0.5, bounces=4)
    s = white_shading(ir)
    assert np.all(np.isfinite(s)) and s.min() >= -1e-6 and s.max() <= 1.0 + 1e-6

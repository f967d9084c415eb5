"""Texel placement, completion and the atlas layout (prt_addon.texels), against exact geometry."""

import numpy as np
import pytest

from prt_addon import texels


def _grid_uv(n: int, jitter: float = 0.0, seed: int = 0):
    """An n×n grid of quads over [0.05, 0.95]², two triangles each (optionally jittered)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.05, 0.95, n + 1)
    pts = np.stack(np.meshgrid(x, x, indexing="xy"), axis=2).reshape(-1, 2)
    inner = (pts[:, 0] > 0.06) & (pts[:, 0] < 0.94) & (pts[:, 1] > 0.06) & (pts[:, 1] < 0.94)
    pts[inner] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) / n
    tris = []
    for r in range(n):
        for c in range(n):
            a, b, d = r * (n + 1) + c, r * (n + 1) + c + 1, (r + 1) * (n + 1) + c
            tris += [(a, b, d + 1), (a, d + 1, d)]
    tris = np.array(tris)
    return pts, tris, pts[tris]


def test_points_lie_inside_their_triangles_and_cover_each_texel_once():
    _, _, tri_uv = _grid_uv(7, jitter=0.3)
    p = texels.rasterize(tri_uv, 32, 48)
    assert p.overlapping == 0
    assert np.all(p.bary >= -1e-9) and np.allclose(p.bary.sum(axis=1), 1.0)
    per_texel = np.bincount(p.texel, p.weight, minlength=32 * 48)
    # a texel whose sub-samples all lie inside the mesh's UV square is covered exactly once
    r, c = np.divmod(np.arange(32 * 48), 48)
    inside = ((c / 48 > 0.05) & ((c + 1) / 48 < 0.95) & (r / 32 > 0.05) & ((r + 1) / 32 < 0.95))
    assert np.allclose(per_texel[inside], 1.0)
    assert per_texel.max() <= 1.0 + 1e-12
    # texels cut by an edge hold several points (several triangles), weights still sum to 1
    assert np.bincount(p.texel).max() >= 2


def test_point_uv_is_the_centroid_of_its_sub_samples():
    tri_uv = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    p = texels.rasterize(tri_uv, 4, 4, sub=2)
    uv = np.einsum("pk,pkd->pd", p.bary, tri_uv[p.tri])
    # texel (0, 0): all 4 sub-samples inside, centroid = texel centre
    at = np.flatnonzero(p.texel == 0)[0]
    assert np.allclose(uv[at], [0.125, 0.125]) and p.weight[at] == 1.0
    # texel (0, 3): sub-samples at u = 0.8125/0.9375, v = 0.0625/0.1875; only (0.8125, 0.0625) has
    # u + v < 1 (two lie on the edge, and the sub-grid's nudge puts them just outside)
    at = np.flatnonzero(p.texel == 3)[0]
    assert np.allclose(uv[at], [0.8125, 0.0625]) and p.weight[at] == 0.25


def test_overlapping_islands_are_counted():
    _, _, tri_uv = _grid_uv(2)
    p = texels.rasterize(np.concatenate([tri_uv, tri_uv]), 16, 16)
    one = texels.rasterize(tri_uv, 16, 16)
    assert one.overlapping == 0
    assert p.overlapping >= one.weight.sum() - 2 * 16  # all but the outline's texels
    assert p.P == 2 * one.P


def test_surface_interpolates_positions_and_normals():
    pts, tris, tri_uv = _grid_uv(3)
    verts = np.column_stack([pts * 2.0, np.zeros(len(pts))])
    normals = np.tile([[0.0, 0.6, 0.8]], (len(tris), 3, 1))
    p = texels.rasterize(tri_uv, 16, 16)
    pos, n = texels.surface(p, verts, tris, normals)
    uv = np.einsum("pk,pkd->pd", p.bary, tri_uv[p.tri])
    assert np.allclose(pos[:, :2], 2.0 * uv) and np.allclose(pos[:, 2], 0.0)
    assert np.allclose(n, [0.0, 0.6, 0.8])
    # a texel of a 2-unit square mapped to UV side 1 over 16 texels is 2/16 long
    assert np.allclose(texels.texel_size(p, verts, tris, tri_uv), 2.0 / 16)


def test_fill_keeps_known_texels_and_fills_the_rest_from_neighbours():
    rng = np.random.default_rng(1)
    known = np.zeros((20, 30), bool)
    known[5:12, 8:20] = True
    img = np.where(known[..., None], rng.random((20, 30, 3)), np.nan)
    out = texels.fill(img, known)
    assert np.all(np.isfinite(out))
    assert np.array_equal(out[known], img[known])
    # first ring: the mean of its known 8-neighbours
    r, c = 4, 10
    nb = [(r + dy, c + dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy or dx) and known[r + dy, c + dx]]
    assert np.allclose(out[r, c], np.mean([img[y, x] for y, x in nb], axis=0))
    # a constant stays constant everywhere (no texel reads an unbaked value)
    flat = texels.fill(np.where(known[..., None], 0.25, np.nan), known)
    assert np.allclose(flat, 0.25)


def test_covered_texels_the_rings_do_not_reach_keep_their_own_value():
    known = np.zeros((16, 16), bool)
    known[:, :3] = True  # an island of usable texels on the left …
    own = np.zeros((16, 16), bool)
    own[6:10, 12:15] = True  # … and, far from it, an island whose points were all inside geometry
    img = np.where(known[..., None], 1.0, 0.0)
    out = texels.fill(img, known, fallback=(np.full((16, 16, 1), 0.3), own))
    assert np.allclose(out[own], 0.3)  # not the far island's 1.0
    assert np.allclose(out[:, 3:3 + texels.GUTTER], 1.0)


def test_fill_of_nothing_is_zero():
    assert not texels.fill(np.ones((4, 4, 2)), np.zeros((4, 4), bool)).any()


def test_bilinear_taps_inside_every_triangle_are_covered_or_in_the_gutter():
    """Property: for random points inside every UV triangle, the four bilinear taps are covered
    texels or texels of the first rings filled from them (never a push–pull guess)."""
    _, _, tri_uv = _grid_uv(9, jitter=0.35, seed=3)
    H, W = 40, 40
    p = texels.rasterize(tri_uv, H, W)
    near = p.covered.reshape(H, W)
    for _ in range(texels.GUTTER):
        near = near | np.pad(near, 1)[:-2, 1:-1] | np.pad(near, 1)[2:, 1:-1] | np.pad(near, 1)[1:-1, :-2] | \
            np.pad(near, 1)[1:-1, 2:]
    rng = np.random.default_rng(4)
    b = rng.dirichlet(np.ones(3), size=(tri_uv.shape[0], 50))
    uv = np.einsum("tnk,tkd->tnd", b, tri_uv).reshape(-1, 2)
    x, y = uv[:, 0] * W - 0.5, uv[:, 1] * H - 0.5
    for ox in (0, 1):
        for oy in (0, 1):
            cx = np.clip(np.floor(x).astype(int) + ox, 0, W - 1)
            cy = np.clip(np.floor(y).astype(int) + oy, 0, H - 1)
            assert near[cy, cx].all()


def test_resolve_weights_points_by_coverage():
    p = texels.TexelPoints(1, 2, np.array([0, 0, 1]), np.array([0, 1, 0]), np.ones((3, 3)) / 3,
                           np.array([0.75, 0.25, 0.5]))
    values, known = texels.resolve(np.array([[1.0], [5.0], [2.0]]), p)
    assert np.allclose(values[:, 0], [2.0, 2.0]) and known.all()
    values, known = texels.resolve(np.array([[1.0], [5.0], [2.0]]), p, usable=np.array([True, True, False]))
    assert not known[1]


@pytest.mark.parametrize("floats", [1, 4, 9, 27, 75, 243])
def test_atlas_round_trip_and_uv_transform(floats):
    atlas = texels.Atlas(12, 20, floats)
    rng = np.random.default_rng(floats)
    img = rng.random((12, 20, floats)).astype(np.float32)
    packed = atlas.pack(img)
    assert packed.shape == (*atlas.size, 4)
    assert np.array_equal(atlas.unpack(packed), img)
    h, w = atlas.size
    for tile in range(atlas.tiles):
        scale, offset = atlas.uv_transform(tile)
        # texel (r, c)'s centre maps to the centre of the atlas pixel holding it
        r, c = 7, 13
        u, v = np.array([(c + 0.5) / 20, (r + 0.5) / 12]) * scale + offset
        px, py = int(u * w), int(v * h)
        for ch in range(4):
            f = 4 * tile + ch
            if f < floats:
                assert packed[py, px, ch] == img[r, c, f]
        # the border repeats the tile's edge (bilinear reads at the tile's edge stay in it)
        row, col = atlas.origin(tile)
        assert np.array_equal(packed[row - texels.PAD, col:col + 20], packed[row, col:col + 20])


def test_atlas_refuses_an_image_too_large_for_a_gpu():
    assert texels.Atlas(256, 256, 243).problem() is None
    assert "lower the resolution" in texels.Atlas(4096, 4096, 243).problem()


def test_bilinear_sample_is_exact_on_texel_centres_and_linear_between():
    rng = np.random.default_rng(5)
    img = rng.random((6, 8, 2))
    r, c = 3, 5
    centre = np.array([[(c + 0.5) / 8, (r + 0.5) / 6]])
    assert np.allclose(texels.sample(img, centre), img[r, c])
    half = np.array([[(c + 1.0) / 8, (r + 0.5) / 6]])  # halfway to the right neighbour
    assert np.allclose(texels.sample(img, half), 0.5 * (img[r, c] + img[r, c + 1]))
    corner = np.array([[0.0, 0.0], [1.0, 1.0]])  # clamped at the edges
    assert np.allclose(texels.sample(img, corner), [img[0, 0], img[-1, -1]])


def test_seams_are_found_and_stitched_to_read_the_same_from_both_sides():
    """Two triangles of one flat quad, mapped to separate UV islands (the diagonal is a seam), a
    baked image that disagrees across it: after stitching both sides read alike, and texels far
    from the seam keep their values."""
    from prt_addon import seams

    tris = np.array([[0, 1, 2], [0, 2, 3]])
    tri_uv = np.array([[[0.1, 0.1], [0.4, 0.1], [0.4, 0.4]], [[0.6, 0.6], [0.9, 0.9], [0.6, 0.9]]])
    normals = np.tile([0.0, 0.0, 1.0], (2, 3, 1))
    H = W = 32
    one, two = seams.find(tris, tri_uv, normals, H, W)
    assert one.shape[0] >= 3 * 0.3 * 32 * np.sqrt(2) - 1  # DENSITY points per texel along the edge
    assert np.allclose(one, np.linspace([0.1, 0.1], [0.4, 0.4], one.shape[0] + 2)[1:-1], atol=0.02)
    rng = np.random.default_rng(7)
    img = rng.random((H, W, 3))
    baked = np.ones((H, W), bool)
    before = np.abs(texels.sample(img, one) - texels.sample(img, two)).max()
    out = seams.stitch(img, baked, one, two)
    after = np.abs(texels.sample(out, one) - texels.sample(out, two)).max()
    assert after < 0.02 * before
    far = np.ones((H, W), bool)
    for uv in (one, two):
        r, c = (uv[:, 1] * H).astype(int), (uv[:, 0] * W).astype(int)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                far[np.clip(r + dr, 0, H - 1), np.clip(c + dc, 0, W - 1)] = False
    assert np.array_equal(out[far], img[far])
    # a hard edge (normals differ across it) is not a seam
    hard = normals.copy()
    hard[1] = [0.0, 0.6, 0.8]
    assert seams.find(tris, tri_uv, hard, H, W)[0].shape[0] == 0

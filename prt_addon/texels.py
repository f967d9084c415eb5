"""Per-texel targets: where the texels of a UV-space float image sit on a mesh, and how the
values baked at those places become a complete image.

Image convention (Blender's pixel order): an image of H×W texels, row 0 at the **bottom**;
texel ``(r, c)`` has its centre at UV ``((c + 0.5) / W, (r + 0.5) / H)``; flat texel index
``r·W + c``. Arrays are (H, W, F) or (H·W, F).

Placement (:func:`rasterize`): every texel is split into ``SUB × SUB`` sub-samples at the
centres of a regular sub-grid, nudged by an irrational fraction so that no sample lies on a UV
edge; a sub-sample belongs to the UV triangle that contains it (texels covered more than once
are counted as UV overlaps). Each (texel, triangle) pair with at least one sub-sample becomes
one bake point at the centroid of its sub-samples — inside the triangle, since a triangle is
convex — weighted by the fraction of the texel it covers, so several triangles in one texel
are averaged, not overwritten. Points get positions and normals by barycentric interpolation
(:func:`surface`).

Completion (:func:`fill`): texels without a usable point (outside every triangle, or whose
points sit inside geometry: :func:`backfacing`) take the mean of their already known 8
neighbours, ring after ring, for :data:`GUTTER` rings (what bilinear filtering reads); covered
texels the rings do not reach keep their own value (an island seen only from inside, e.g. the
back of an eye in its socket); then a push–pull pyramid fills the rest, so mip levels never
read an unbaked texel.

Storage (:class:`Atlas`): the float stream of :mod:`.packing` (mono ``T[k]``, RGB ``T[k, c]``)
cut into groups of 4, each group one RGBA tile of H×W texels with a border of :data:`PAD`
texels repeated from its edge, tiles in a near-square grid of one image — one texture sampler
for any degree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import packing, raytrace, sampling

SUB = 4  # sub-samples per texel side
GUTTER = 4  # rings of texels around the covered ones filled from their neighbours
PAD = 2  # texels of border around each atlas tile
PROBES = 16  # closest-hit rays per point that test for back faces
BACKFACE_LIMIT = 0.5  # a point whose probes hit back faces more often than this is inside geometry
TEXEL_LAYOUT = "float4-atlas-v1"
MAX_IMAGE_SIZE = 16384  # the largest texture side GPUs guarantee
_PAIRS_PER_CHUNK = 1 << 16  # (triangle, texel) candidates tested at once


@dataclass
class TexelPoints:
    """The bake points of an H×W image over a mesh (see module doc)."""

    H: int
    W: int
    texel: np.ndarray  # (P,) int64 flat texel index
    tri: np.ndarray  # (P,) int64 triangle
    bary: np.ndarray  # (P, 3) float64 barycentrics in that triangle
    weight: np.ndarray  # (P,) float64 fraction of the texel covered
    overlapping: int = 0  # texels covered more than once (overlapping UV islands)

    @property
    def P(self) -> int:
        return int(self.texel.size)

    @property
    def covered(self) -> np.ndarray:
        """(H·W,) bool: texels with at least one point."""
        out = np.zeros(self.H * self.W, bool)
        out[self.texel] = True
        return out


def _affine(uv, H, W):
    """Per triangle, the matrix (T, 3, 3) taking texel coordinates ``(x, y, 1)`` (texel ``(r, c)``
    spans ``[c, c+1] × [r, r+1]``) to barycentrics, and which triangles have UV area."""
    x, y = uv[..., 0] * W, uv[..., 1] * H
    A = np.stack([x, y, np.ones_like(x)], axis=1)  # columns: the corners
    det = np.linalg.det(A)
    ok = np.abs(det) > 1e-12
    M = np.zeros_like(A)
    M[ok] = np.linalg.inv(A[ok])
    return M, ok, x, y


def _sub_offsets(sub):
    """Sub-sample positions in a texel, nudged off the sub-grid by an irrational fraction so that no
    sample lies exactly on a UV edge (a sample then belongs to one triangle of a UV mesh)."""
    a = (np.arange(sub) + 0.5) / sub
    ox, oy = np.meshgrid(a + 1.3e-7 * math.pi, a + 1.7e-7 * math.e, indexing="xy")
    return np.stack([ox.ravel(), oy.ravel()], axis=1)


def rasterize(tri_uv, H: int, W: int, sub: int = SUB) -> TexelPoints:
    """The bake points of an H×W image for UV triangles ``tri_uv`` (T, 3, 2) (module doc)."""
    uv = np.asarray(tri_uv, np.float64).reshape(-1, 3, 2)
    M, ok, x, y = _affine(uv, H, W)
    c0 = np.clip(np.floor(x.min(axis=1)), 0, W - 1).astype(np.int64)
    c1 = np.clip(np.floor(x.max(axis=1)), 0, W - 1).astype(np.int64)
    r0 = np.clip(np.floor(y.min(axis=1)), 0, H - 1).astype(np.int64)
    r1 = np.clip(np.floor(y.max(axis=1)), 0, H - 1).astype(np.int64)
    nx = c1 - c0 + 1
    count = np.where(ok & (x.max(axis=1) >= 0) & (x.min(axis=1) <= W) & (y.max(axis=1) >= 0) & (y.min(axis=1) <= H),
                     nx * (r1 - r0 + 1), 0)
    offsets = _sub_offsets(sub)
    tri = np.repeat(np.arange(uv.shape[0]), count)
    local = np.arange(tri.size) - np.repeat(np.cumsum(count) - count, count)
    col, row = c0[tri] + local % nx[tri], r0[tri] + local // nx[tri]
    parts = []
    for a in range(0, tri.size, _PAIRS_PER_CHUNK):  # (triangle, texel) pairs, a bounded number at once
        t, c, r = tri[a:a + _PAIRS_PER_CHUNK], col[a:a + _PAIRS_PER_CHUNK], row[a:a + _PAIRS_PER_CHUNK]
        m = M[t]
        base = m[:, :, 0] * c[:, None] + m[:, :, 1] * r[:, None] + m[:, :, 2]
        # (pairs, sub², 3): barycentrics are affine in the position (no einsum: it is 10× slower here)
        ox, oy = offsets[None, :, 0, None], offsets[None, :, 1, None]
        bary = base[:, None, :] + ox * m[:, None, :, 0] + oy * m[:, None, :, 1]
        inside = (bary > 0.0).all(axis=2)
        n = inside.sum(axis=1)
        keep = n > 0
        mean = (bary[keep] * inside[keep, :, None]).sum(axis=1) / n[keep, None]
        parts.append((r[keep] * W + c[keep], t[keep], mean, n[keep] / float(sub * sub)))
    if not parts:
        return TexelPoints(H, W, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
    texel, tri, bary, weight = (np.concatenate([p[i] for p in parts]) for i in range(4))
    coverage = np.bincount(texel, weight, minlength=H * W)
    return TexelPoints(H, W, texel, tri, bary, weight, int(np.count_nonzero(coverage > 1.0 + 1e-9)))


def surface(points: TexelPoints, verts, tris, corner_normals=None):
    """World positions (P, 3) and unit normals (P, 3) of the points: barycentric interpolation of
    the triangle's corners and of its corner normals (T, 3, 3) — the face normal where none."""
    v = np.asarray(verts, np.float64)[np.asarray(tris)[points.tri]]  # (P, 3, 3)
    pos = np.einsum("pk,pkd->pd", points.bary, v)
    face = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n = face if corner_normals is None else np.einsum("pk,pkd->pd", points.bary,
                                                      np.asarray(corner_normals, np.float64)[points.tri])
    length = np.linalg.norm(n, axis=1)
    bad = ~(length > 1e-12)
    n[bad], length[bad] = face[bad], np.linalg.norm(face[bad], axis=1)
    return pos, np.divide(n, length[:, None], out=np.zeros_like(n), where=length[:, None] > 0)


def texel_size(points: TexelPoints, verts, tris, tri_uv) -> np.ndarray:
    """World length (P,) of a texel's side at each point: √(triangle area / its area in texels)."""
    v = np.asarray(verts, np.float64)[np.asarray(tris)[points.tri]]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    uv = np.asarray(tri_uv, np.float64)[points.tri]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    texels = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) * points.H * points.W
    return np.sqrt(np.divide(area, texels, out=np.zeros_like(area), where=texels > 0))


def backfacing(inputs, rows, seed: int = 0, probes: int = PROBES) -> np.ndarray:
    """Per point of bake rows ``rows`` (P,) of ``inputs`` (:class:`.bake_input.BakeInput`): the
    fraction of ``probes`` cosine-distributed closest-hit rays about its normal that hit a back
    face. A point inside a wall or under an object sunk into the surface sees back faces only (a
    ray a contact blocks is a back face: it crosses to a surface's back at the point)."""
    local = sampling.cosine_fibonacci(probes)
    frames = sampling.random_frames(inputs.normals[rows], seed)
    dirs = np.einsum("sj,pij->psi", local, frames).reshape(-1, 3).astype(np.float32)
    ray_rows = np.repeat(np.asarray(rows, np.int64), probes)
    face_normals = inputs.scene_face_normals()

    def probe(span):
        prim, _, _, _, back = inputs.intersect(ray_rows[span], dirs[span])
        hit = prim >= 0
        back[hit] = np.einsum("ij,ij->i", face_normals[prim[hit]], dirs[span][hit]) > 0
        return back

    spans = [slice(a, a + raytrace.BATCH) for a in range(0, dirs.shape[0], raytrace.BATCH)]
    back = np.concatenate(list(inputs.tracer().map_ordered(probe, spans))) if spans else np.zeros(0, bool)
    return back.reshape(-1, probes).mean(axis=1)


def resolve(values, points: TexelPoints, usable=None):
    """Texel values (H·W, F) — the coverage-weighted mean of each texel's usable points — and the
    texels that have one ((H·W,) bool). ``values`` (P, F); ``usable`` (P,) bool, default all."""
    values = np.asarray(values, np.float64).reshape(points.P, -1)
    w = points.weight if usable is None else np.where(usable, points.weight, 0.0)
    n = points.H * points.W
    total = np.bincount(points.texel, w, minlength=n)
    sums = np.stack([np.bincount(points.texel, w * values[:, f], minlength=n) for f in range(values.shape[1])],
                    axis=1)
    known = total > 0
    sums[known] /= total[known, None]
    return sums, known


def _neighbour_sums(img, known):
    """Sums of the known 8-neighbours' values and their count, per texel."""
    H, W = known.shape
    vals = np.pad(img * known[..., None], ((1, 1), (1, 1), (0, 0)))
    mask = np.pad(known.astype(np.float64), 1)
    total, count = np.zeros_like(img), np.zeros((H, W))
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            if dy == 1 and dx == 1:
                continue
            total += vals[dy:dy + H, dx:dx + W]
            count += mask[dy:dy + H, dx:dx + W]
    return total, count


def _push_pull(img, known):
    """Unknown texels take the value of the coarsest-needed level of a weighted mean pyramid."""
    if known.all() or not known.any():
        return img
    H, W = known.shape
    h2, w2 = -(-H // 2), -(-W // 2)
    pad = ((0, 2 * h2 - H), (0, 2 * w2 - W))
    w = np.pad(known.astype(np.float64), pad).reshape(h2, 2, w2, 2).sum(axis=(1, 3))
    v = np.pad(img * known[..., None], pad + ((0, 0),)).reshape(h2, 2, w2, 2, -1).sum(axis=(1, 3))
    coarse_known = w > 0
    v[coarse_known] /= w[coarse_known, None]
    coarse = _push_pull(v, coarse_known)
    up = np.repeat(np.repeat(coarse, 2, axis=0), 2, axis=1)[:H, :W]
    out = img.copy()
    out[~known] = up[~known]
    return out


def fill(image, known, gutter: int = GUTTER, fallback=None):
    """``image`` (H, W, F) with every texel not ``known`` (H, W) filled (module doc).

    ``fallback``: ``(values (H, W, F), mask (H, W))`` for texels that the rings do not reach but
    have a value of their own all the same (covered texels whose points were all found inside
    geometry, on an island with no usable texel near): they keep it, rather than take a value
    the pyramid brings from another island."""
    known = np.array(known, bool)
    img = np.where(known[..., None], np.asarray(image, np.float64), 0.0)  # unknown values never read
    if fallback is not None:
        spare = np.asarray(fallback[1], bool) & ~known
    if not known.any() and fallback is None:
        return np.zeros_like(img)
    for _ in range(gutter):
        if known.all() or not known.any():
            break
        total, count = _neighbour_sums(img, known)
        new = ~known & (count > 0)
        img[new] = total[new] / count[new, None]
        known |= new
    if fallback is not None:
        spare &= ~known
        img[spare] = np.asarray(fallback[0], np.float64)[spare]
        known |= spare
    return _push_pull(img, known) if known.any() else np.zeros_like(img)


def sample(image, uv, nearest: bool = False) -> np.ndarray:
    """Bilinear lookup of ``image`` (H, W, F) at ``uv`` (N, 2) with clamped edges, as a GPU's
    Linear/Extend texture filter and Cycles' Linear interpolation read it → (N, F) float64;
    ``nearest``: the texel containing each ``uv`` (the Closest interpolation)."""
    img = np.asarray(image, np.float64)
    H, W = img.shape[:2]
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    if nearest:
        row = np.clip((uv[:, 1] * H).astype(np.int64), 0, H - 1)
        return img[row, np.clip((uv[:, 0] * W).astype(np.int64), 0, W - 1)]
    x, y = uv[:, 0] * W - 0.5, uv[:, 1] * H - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    cx = [np.clip(x0 + d, 0, W - 1).astype(np.int64) for d in (0, 1)]
    cy = [np.clip(y0 + d, 0, H - 1).astype(np.int64) for d in (0, 1)]
    return ((img[cy[0], cx[0]] * (1 - fx) + img[cy[0], cx[1]] * fx) * (1 - fy)
            + (img[cy[1], cx[0]] * (1 - fx) + img[cy[1], cx[1]] * fx) * fy)


def stream_floats(K: int, rgb: bool, extra: int = 0) -> int:
    """Floats per texel of a texel bake: the :mod:`.packing` stream, ``extra`` floats (a glossy bake's
    compressed matrices: :mod:`.cpca`, its cluster then its weights), then one validity float (1:
    baked from the surface, 0: gutter or filled)."""
    return packing.float_count(K, rgb) + extra + 1


@dataclass(frozen=True)
class Atlas:
    """The tile layout of one texel bake's image (module doc): ``floats`` values per texel."""

    H: int
    W: int
    floats: int

    @property
    def tiles(self) -> int:
        return math.ceil(self.floats / packing.GROUP)

    @property
    def grid(self) -> tuple:
        """(tile rows, tile columns)."""
        cols = math.ceil(math.sqrt(self.tiles))
        return math.ceil(self.tiles / cols), cols

    @property
    def size(self) -> tuple:
        """The image's (height, width) in pixels."""
        rows, cols = self.grid
        return rows * (self.H + 2 * PAD), cols * (self.W + 2 * PAD)

    def problem(self, max_size: int = MAX_IMAGE_SIZE) -> str | None:
        h, w = self.size
        if max(h, w) > max_size:
            return (f"{self.tiles} tiles of {self.W}×{self.H} texels make a {w}×{h} image, over the "
                    f"{max_size} pixels a GPU texture may have: lower the resolution or the degree")
        return None

    def origin(self, tile: int) -> tuple:
        """Pixel (row, column) of tile ``tile``'s first texel (bottom-left, inside its border)."""
        rows, cols = self.grid
        return (tile // cols) * (self.H + 2 * PAD) + PAD, (tile % cols) * (self.W + 2 * PAD) + PAD

    def uv_transform(self, tile: int) -> tuple:
        """``(scale (2,), offset (2,))``: the image UV of a texel bake's UV ``uv`` in tile
        ``tile`` is ``uv · scale + offset``."""
        h, w = self.size
        row, col = self.origin(tile)
        return np.array([self.W / w, self.H / h]), np.array([col / w, row / h])

    def pack(self, image) -> np.ndarray:
        """(H, W, floats) → the atlas (height, width, 4) float32, borders repeated from the edges."""
        img = np.asarray(image, np.float32).reshape(self.H, self.W, self.floats)
        padded = np.zeros((self.H, self.W, self.tiles * packing.GROUP), np.float32)
        padded[..., :self.floats] = img
        out = np.zeros((*self.size, packing.GROUP), np.float32)
        for t in range(self.tiles):
            row, col = self.origin(t)
            tile = np.pad(padded[..., 4 * t:4 * t + 4], ((PAD, PAD), (PAD, PAD), (0, 0)), mode="edge")
            out[row - PAD:row + self.H + PAD, col - PAD:col + self.W + PAD] = tile
        return out

    def unpack(self, atlas) -> np.ndarray:
        """Inverse of :meth:`pack`: (height, width, 4) → (H, W, floats) float32."""
        atlas = np.asarray(atlas, np.float32).reshape(*self.size, packing.GROUP)
        tiles = [atlas[r:r + self.H, c:c + self.W] for r, c in map(self.origin, range(self.tiles))]
        return np.concatenate(tiles, axis=2)[..., :self.floats]

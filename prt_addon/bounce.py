"""The bounce operator ``B`` of an interreflected bake: its canonical 8-bit rows, a compact encoding
for part files, and a fast product.

``B`` is V×V: row ``v`` holds the cosine-weighted share of vertex ``v``'s hemisphere that sees
each vertex (through the barycentrics of the closest hit), so ``T_k = ρ ⊙ (B · T_{k−1})``.

**Canonical rows** (:func:`quantise`): once the rays are traced, each row's values are kept as
8-bit codes times one scale per row. The scale is the row's total over ``M = ⌊254 · total /
largest⌋`` steps and the codes round the row's running sum (exact integer arithmetic, columns
ascending), so a row's codes add up to exactly ``M``: a row's total — the share of the hemisphere
it gathers — is kept to float precision, and no code exceeds 255. Rounding changes ``B · T`` by
about 0.04% RMS of the bounce light on Suzanne on a floor (``tests/core/test_bounce.py`` bounds
it at 0.2%), far below a bake's sampling noise. Both the one-process bake and a sharded bake's
merge bounce with these very values, so they agree bit for bit; a part file carries them in
about 0.6 KB per vertex (:meth:`Rows8.to_arrays`) instead of 12 B per entry.

**Product** (:meth:`SparseBounce.apply`): rows in blocks of :data:`BLOCK_ROWS`; a block whose
dense form over the columns it uses is at most :data:`BLOCK_FILL` × its entries becomes a small
dense float32 matrix (one BLAS product per bounce), the others stay coordinate lists. The dense
blocks use at most ``max(`` :data:`BLOCK_BYTES_FLOOR` ``, 15 B per entry)`` — within the
:data:`SparseBounce.PEAK_BYTES_PER_ENTRY` that ``finish`` already peaks at. Measured on that
scene (13,623 vertices, 5.5 M entries, RGB degree 2): 0.05 s per bounce, 15× the coordinate
product alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPARSE_BYTES_LIMIT = 6 << 30  # refuse interreflection bakes whose operator could exceed this
CODE_STEPS = 254  # a row's largest value spans ≤ 254 steps; carried rounding keeps codes ≤ 255
FIXED_BITS = 20  # fractional bits of the exact running sums
BLOCK_ROWS = 64
BLOCK_FILL = 16  # a block goes dense when rows × its columns ≤ 16 × its entries
BLOCK_BYTES_FLOOR = 256 << 20
QUANTISE_CHUNK = 1 << 17  # entries per quantisation pass (whole rows): bounded temporaries


@dataclass
class Rows8:
    """Bounce-operator rows in canonical form: ``row_ids`` (R,) int32 ascending, the rows with
    entries; ``counts`` (R,) int64 entries per row; ``cols`` (E,) int32 ascending within each
    row; ``codes`` (E,) uint8; ``scales`` (R,) float32. A value is ``codes · scale`` (float32)."""

    row_ids: np.ndarray
    counts: np.ndarray
    cols: np.ndarray
    codes: np.ndarray
    scales: np.ndarray

    @property
    def nnz(self) -> int:
        return int(self.codes.size)

    def rows(self) -> np.ndarray:
        return np.repeat(self.row_ids, self.counts).astype(np.int32)

    def values(self) -> np.ndarray:
        return self.codes.astype(np.float32) * np.repeat(self.scales, self.counts)

    @staticmethod
    def join(parts) -> Rows8:
        """Rows of several parts, concatenated in order (parts in row order: shard order)."""
        parts = list(parts)
        if not parts:
            return empty_rows()
        joined = Rows8(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                         ("row_ids", "counts", "cols", "codes", "scales")))
        return joined if np.all(np.diff(joined.row_ids.astype(np.int64)) > 0) else joined.by_row()

    def subset(self, rows) -> Rows8:
        """The rows among ``rows`` (a shard's own, without the anchors it traced for them)."""
        keep = np.isin(self.row_ids, np.asarray(rows))
        if keep.all():
            return self
        entry = np.repeat(keep, self.counts)
        return Rows8(self.row_ids[keep], self.counts[keep], self.cols[entry], self.codes[entry], self.scales[keep])

    def by_row(self) -> Rows8:
        """The same rows in ascending row order (parts given out of order; a row appears once)."""
        order = np.argsort(self.row_ids, kind="stable")
        starts = _row_starts(self.counts)
        counts = self.counts[order]
        entry = np.repeat(starts[order] - _row_starts(counts), counts) + np.arange(int(counts.sum()))
        return Rows8(self.row_ids[order], counts, self.cols[entry], self.codes[entry], self.scales[order])

    def to_arrays(self) -> dict:
        """Arrays for a part file: each row's first column, then the gaps to the next (≥ 1),
        as uint16 when every gap fits (zlib then packs them to ~0.5 B each)."""
        gaps = self.cols.astype(np.int64)
        starts = _row_starts(self.counts)
        gaps[1:] -= self.cols[:-1]
        gaps[starts] = self.cols[starts]
        dtype = np.uint16 if gaps.size == 0 or gaps.max() < 1 << 16 else np.uint32
        return {"bounce_rows": self.row_ids.astype(np.int32), "bounce_counts": self.counts.astype(np.uint32),
                "bounce_scales": self.scales.astype(np.float32), "bounce_gaps": gaps.astype(dtype),
                "bounce_codes": self.codes.astype(np.uint8)}

    @staticmethod
    def from_arrays(arrays: dict, V: int, allowed_rows: np.ndarray) -> Rows8:
        """The rows of a part file, checked as untrusted input (ValueError saying what is wrong):
        rows ascending among ``allowed_rows``, columns in ``[0, V)`` and ascending, finite scales."""
        rows, counts, scales, gaps, codes = (np.asarray(arrays[k]) for k in ARRAY_KEYS)
        if (rows.ndim, counts.shape, scales.shape, gaps.ndim) != (1, rows.shape, rows.shape, 1) \
                or gaps.shape != codes.shape or int(counts.astype(np.int64).sum()) != gaps.size:
            raise ValueError("its bounce rows, counts and entries do not match")
        if rows.dtype.kind not in "iu" or gaps.dtype.kind != "u" or codes.dtype != np.uint8 \
                or scales.dtype.kind != "f" or counts.dtype.kind != "u":
            raise ValueError("its bounce entries have the wrong number types")
        if rows.size and (np.any(np.diff(rows.astype(np.int64)) <= 0) or np.any(counts == 0)
                          or not np.all(np.isin(rows, allowed_rows))):
            raise ValueError("its bounce rows are not its own rows, ascending")
        if not np.all(np.isfinite(scales)) or np.any(scales < 0):
            raise ValueError("its bounce scales are not finite and ≥ 0")
        counts = counts.astype(np.int64)
        starts = _row_starts(counts)
        steps = gaps.astype(np.int64)
        inner = np.ones(steps.size, bool)
        inner[starts] = False
        if np.any(steps[inner] < 1):
            raise ValueError("its bounce columns are not ascending")
        cols = _running_sum_by_row(steps, starts, counts)
        if cols.size and (cols.min() < 0 or cols.max() >= V):
            raise ValueError(f"its bounce columns leave the {V:,} vertices")
        return Rows8(rows.astype(np.int32), counts, cols.astype(np.int32), codes, scales.astype(np.float32))


ARRAY_KEYS = ("bounce_rows", "bounce_counts", "bounce_scales", "bounce_gaps", "bounce_codes")


def empty_rows() -> Rows8:
    return Rows8(np.zeros(0, np.int32), np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros(0, np.uint8),
                 np.zeros(0, np.float32))


def _row_starts(counts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) if counts.size else np.zeros(0, np.int64)


def _running_sum_by_row(x: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Each row's own running sum of ``x`` (rows of ``counts`` entries from ``starts``)."""
    run = np.cumsum(x)
    return run - np.repeat(run[starts] - x[starts], counts) if x.size else run


def quantise(rows, cols, vals) -> Rows8:
    """The canonical rows (module doc) of coalesced entries sorted by row, then column. Each row
    is quantised alone, in passes of whole rows, so a shard's rows come out as one process's."""
    rows = np.asarray(rows)
    if rows.size == 0:
        return empty_rows()
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    counts = np.diff(np.r_[starts, rows.size]).astype(np.int64)
    codes, scales = np.empty(rows.size, np.uint8), np.empty(starts.size, np.float32)
    first = np.unique(np.searchsorted(starts, np.arange(0, rows.size, QUANTISE_CHUNK), side="right") - 1)
    for a, b in zip(first, np.r_[first[1:], starts.size]):
        lo, hi = starts[a], (starts[b] if b < starts.size else rows.size)
        codes[lo:hi], scales[a:b] = _quantise_pass(np.asarray(vals[lo:hi]), starts[a:b] - lo, counts[a:b])
    return Rows8(rows[starts].astype(np.int32), counts, np.asarray(cols, np.int32), codes, scales)


def _quantise_pass(vals, starts, counts):
    """Codes and scales of whole rows (``starts`` into ``vals``): the scale is ``total / M`` and
    the codes are the steps of the row's running sum rounded in 2^-20 fixed point (exact)."""
    w = np.maximum(vals.astype(np.float64), 0.0)
    total, peak = np.add.reduceat(w, starts), np.maximum.reduceat(w, starts)
    steps = np.floor(CODE_STEPS * total / np.where(peak > 0, peak, 1.0))
    scale = np.where(steps > 0, total / np.maximum(steps, 1.0), 0.0)
    inv = np.repeat(np.where(scale > 0, 1.0 / np.where(scale > 0, scale, 1.0), 0.0), counts)
    fixed = np.rint(w * inv * (1 << FIXED_BITS)).astype(np.int64)
    run = _running_sum_by_row(fixed, starts, counts)
    rounded = (run + (1 << (FIXED_BITS - 1))) >> FIXED_BITS
    q = np.diff(np.r_[0, rounded])
    q[starts] = rounded[starts]
    return np.clip(q, 0, 255).astype(np.uint8), scale.astype(np.float32)


class SparseBounce:
    """B as canonical coordinate rows (:class:`Rows8`: int32 rows and columns, uint8 codes; any
    mesh size, numpy only) and the block product of the module doc.

    Memory: the work items' parts hold 12 bytes per entry (int64 key, float32 value); ``finish``
    quantises them part by part into 9 bytes per entry and frees each part as it goes; the dense
    blocks of the product add at most 15 B per entry, so the peak is :data:`PEAK_BYTES_PER_ENTRY`
    — the figure the size check (:meth:`worst_bytes`) uses; an operator too small for the check
    to matter may take up to :data:`BLOCK_BYTES_FLOOR` for its blocks instead.
    """

    PEAK_BYTES_PER_ENTRY = 24

    def __init__(self, V: int):
        if V >= 2**31:
            raise ValueError(f"{V:,} vertices: the bounce operator indexes rows with 32 bits")
        self.V = V
        self.has_entries = False
        self._parts = []
        self._blocks = None

    def add(self, keys, sums):
        """Merge one work item's coalesced entries (its rows appear in no other item)."""
        if keys.size:
            self.has_entries = True
        self._parts.append((keys, np.asarray(sums, np.float32)))

    def finish(self):
        coded = []
        self._parts.reverse()
        while self._parts:  # oldest first (row order); each part is freed once quantised
            keys, sums = self._parts.pop()
            rows, cols = np.divmod(keys, self.V)
            coded.append(quantise(rows, cols, sums))
            del keys, sums, rows, cols
        joined = Rows8.join(coded)
        del coded  # the parts' copies go before the rows are expanded
        self.set_rows(joined)

    def set_rows(self, coded: Rows8) -> None:
        """The finished operator of canonical rows (of shards, joined in row order)."""
        self.coded, self.rows = coded, coded.rows()
        self.has_entries, self._blocks = bool(coded.nnz), None
        self._parts = []

    @property
    def nnz(self) -> int:
        return self.coded.nnz

    @staticmethod
    def worst_bytes(V: int, samples: int) -> int:
        """Peak bytes of a fully populated operator (each row: up to 3 entries per ray)."""
        return V * min(3 * samples, V) * SparseBounce.PEAK_BYTES_PER_ENTRY  # (+ the blocks' floor when small)

    def apply(self, X: np.ndarray) -> np.ndarray:
        """``B @ X`` for X (V, ...), block by block (module doc)."""
        flat = np.ascontiguousarray(X.reshape(self.V, -1), dtype=np.float32)
        out = np.zeros(flat.shape, np.float64)
        for first, cols, W in self.blocks():
            if cols is not None:
                out[first:first + W.shape[0]] = W @ flat[cols]
            else:
                r, c, w = W
                starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
                out[r[starts]] += np.add.reduceat(flat[c] * w[:, None], starts, axis=0)
        return out.reshape(X.shape)

    def blocks(self) -> list:
        """``(first row, columns, dense W)`` or ``(first row, None, (rows, cols, vals))`` per block
        of :data:`BLOCK_ROWS` rows, built once."""
        if self._blocks is None:
            self._blocks = _build_blocks(self.rows, self.coded, self.V)
        return self._blocks


def _build_blocks(rows, coded: Rows8, V: int) -> list:
    budget = max(BLOCK_BYTES_FLOOR, 15 * coded.nnz)
    cols, scale_of_row = coded.cols, np.zeros(V, np.float32)
    scale_of_row[coded.row_ids] = coded.scales
    edges = np.searchsorted(rows, np.arange(0, V + BLOCK_ROWS, BLOCK_ROWS))
    seen = np.full(V, -1, np.int64) if V <= 64 * max(1, coded.nnz // max(1, edges.size)) else None
    blocks = []
    for first, a, b in zip(range(0, V, BLOCK_ROWS), edges[:-1], edges[1:]):
        if a == b:
            continue
        vals = coded.codes[a:b].astype(np.float32) * scale_of_row[rows[a:b]]  # Rows8.values, per block
        used, inverse = _columns_used(cols[a:b], seen)
        height = min(BLOCK_ROWS, V - first)
        size = height * used.size * 4
        if size <= BLOCK_FILL * 4 * (b - a) and size <= budget:
            W = np.zeros((height, used.size), np.float32)
            W[rows[a:b] - first, inverse] = vals
            blocks.append((first, used, W))
            budget -= size
        else:
            blocks.append((first, None, (rows[a:b], cols[a:b], vals)))
    return blocks


def _columns_used(cols, seen):
    """The sorted distinct ``cols`` and each entry's index among them — ``np.unique`` with
    ``return_inverse``, through a V-long scratch ``seen`` (all −1, left so) where a block's
    entries are many against V, which skips the sort."""
    if seen is None:
        return np.unique(cols, return_inverse=True)
    seen[cols] = 0
    used = np.flatnonzero(seen == 0)
    seen[used] = np.arange(used.size)
    inverse = seen[cols]
    seen[used] = -1
    return used, inverse


class DenseBounce:
    """B as a dense float32 V×V matrix: for small meshes a BLAS product beats any gather. Its
    values are the canonical ones too (``finish``), so its parts merge like the sparse ones."""

    MAX_VERTICES = 10_000  # 400 MB at the limit

    def __init__(self, V: int):
        self.V = V
        self.has_entries = False
        self.matrix = np.zeros((V, V), np.float32)
        self.scales = np.zeros(V, np.float32)

    def add(self, keys, sums):
        if keys.size == 0:
            return
        self.has_entries = True
        self.matrix.reshape(-1)[keys] += sums.astype(np.float32)  # keys are unique: plain indexing

    def finish(self):
        rows, cols = np.nonzero(self.matrix)
        coded = quantise(rows, cols, self.matrix[rows, cols])
        self.matrix[rows, cols] = coded.values()
        self.scales[coded.row_ids] = coded.scales

    @property
    def nnz(self) -> int:
        return int(np.count_nonzero(self.matrix))

    @property
    def coded(self) -> Rows8:
        """The canonical rows again: each value over its row's scale is its code exactly (an
        8-bit code times a float32 scale rounds by < 2^-23; zero codes leave no entry)."""
        rows, cols = np.nonzero(self.matrix)
        row_ids, counts = np.unique(rows, return_counts=True)
        codes = np.rint(self.matrix[rows, cols] / self.scales[rows]).astype(np.uint8)
        return Rows8(row_ids.astype(np.int32), counts.astype(np.int64), cols.astype(np.int32), codes,
                     self.scales[row_ids])

    def set_rows(self, coded: Rows8) -> None:
        self.matrix[coded.rows().astype(np.int64), coded.cols.astype(np.int64)] = coded.values()
        self.scales[coded.row_ids] = coded.scales
        self.has_entries = bool(coded.nnz)

    @staticmethod
    def worst_bytes(V: int, samples: int) -> int:
        return V * V * 4

    def apply(self, X: np.ndarray) -> np.ndarray:
        flat = np.ascontiguousarray(X.reshape(self.V, -1), dtype=np.float32)
        return (self.matrix @ flat).astype(np.float64).reshape(X.shape)


def bounce_operator(V: int, samples: int = 1, min_stride: int = 1):
    """A fresh bounce operator for V vertices — dense when small, sparse otherwise — and the
    stride of the rays that record bounce hits: every ray (1), or every k-th ray of each vertex,
    when all of them could make the sparse operator outgrow :data:`SPARSE_BYTES_LIMIT`. Indirect
    light is smooth, so the gather gets its own, smaller ray budget; the direct visibility keeps
    every ray. Memory is then bounded by the limit at any mesh size. ``min_stride`` asks for a
    smaller gather budget still (the study's budget curve)."""
    if V <= DenseBounce.MAX_VERTICES:
        return DenseBounce(V), min_stride
    stride = min_stride
    limit = SPARSE_BYTES_LIMIT
    while SparseBounce.worst_bytes(V, bounce_rays(samples, stride)) > limit and stride < samples:
        stride += 1
    if SparseBounce.worst_bytes(V, bounce_rays(samples, stride)) > limit:
        raise ValueError(f"interreflection of {V:,} vertices needs more than "
                         f"{limit / 2**30:.0f} GB for the bounce operator even with one gather "
                         "ray per vertex: bake the shadowed mode, or in parts")
    return SparseBounce(V), stride


def bounce_rays(samples: int, stride: int) -> int:
    """Rays per vertex that record bounce hits: indices 0, stride, 2·stride, … of its set."""
    return -(-samples // stride)

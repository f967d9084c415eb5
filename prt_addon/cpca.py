"""Clustered PCA of glossy transfer matrices (Sloan, Hall, Hart and Snyder 2003): a few clusters
of a few basis matrices, and the relight that computes per cluster, not per point.

Each row's matrix is a vector ``x`` of D floats whose Euclidean norm is the matrix's Frobenius
norm (:func:`matrix_vectors`: a shadowed bake's packed upper triangle with its off-diagonal
entries × √2; a bounced bake's per-channel matrices as they are). A row of cluster ``k`` is
approximated by the cluster's mean and ``n`` orthonormal basis vectors::

    x ≈ μ_k + Σ_i w_i b_k,i          (w_i = b_k,i · (x − μ_k))

Fit: k-means++ seeds (deterministic: a seeded generator), then CPCA rounds — refit the mean and
the ``n`` leading principal directions (float64, from the smaller Gram matrix's eigenvectors) of
each cluster whose rows changed, reassign each row to the cluster whose affine subspace
reconstructs it best — until no row moves (at most :data:`ROUNDS`); an emptied cluster is
re-seeded at the worst-reconstructed row. Beyond :data:`FIT_ROWS` rows the rounds run on rows
spread over the data, then every row is assigned once. The error the
bake states is the relative RMS of the reconstruction, ``sqrt(Σ‖x − x̂‖² / Σ‖x‖²)``
(:attr:`Compressed.error`).

Relight (:func:`incident`): the light applied once to each cluster's mean and basis matrices —
``C (n + 1)`` matrix products — then per row a weighted sum of ``n + 1`` vectors of 3K: ``3K(n+1)``
multiply-adds a row instead of ``3K²`` (a bounced bake: ``9K²``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import glossy, glossy_bounce

ROUNDS = 12  # CPCA rounds at most (each: refit, reassign)
SEED = 0
FIT_ROWS = 1 << 15  # the rounds run on this many rows spread over the data; every row is then assigned


@dataclass(frozen=True)
class Compressed:
    """Rows in clusters: ``cluster`` (N,) int32, ``weights`` (N, n) float32, ``means`` (C, D) and
    ``bases`` (C, n, D) float32 (orthonormal rows), ``error`` the relative RMS reconstruction."""

    cluster: np.ndarray
    weights: np.ndarray
    means: np.ndarray
    bases: np.ndarray
    error: float

    @property
    def clusters(self) -> int:
        return self.means.shape[0]

    @property
    def basis(self) -> int:
        return self.bases.shape[1]

    def reconstruct(self) -> np.ndarray:
        """The rows' vectors (N, D) float32 as the compression keeps them (cluster by cluster)."""
        out = np.empty((self.cluster.shape[0], self.means.shape[1]), np.float32)
        order, bounds, weights = self.groups
        for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
            out[order[a:b]] = self.means[k] + weights[a:b] @ self.bases[k]
        return out

    @cached_property
    def groups(self) -> tuple:
        """``(order, bounds, weights in that order)``: the rows sorted by cluster (stable), cluster
        ``k`` at ``order[bounds[k]:bounds[k + 1]]`` — the relight's contiguous blocks, made once."""
        order = np.argsort(self.cluster, kind="stable")
        bounds = np.searchsorted(self.cluster[order], np.arange(self.clusters + 1))
        return order, bounds, np.ascontiguousarray(self.weights[order])

    def floats(self, rows: int | None = None) -> int:
        """Floats stored: per row ``n`` weights and the cluster index, and the clusters' ``C(n+1)D``."""
        N = self.cluster.shape[0] if rows is None else rows
        return N * (self.basis + 1) + self.means.size + self.bases.size


def to_stream(comp: Compressed) -> np.ndarray:
    """The rows' stored stream (N, n + 1) float32: the cluster index, then the weights."""
    return np.hstack([comp.cluster[:, None].astype(np.float32), comp.weights])


def to_table(comp: Compressed) -> np.ndarray:
    """The clusters' stored table (C (n + 1) D,) float32: per cluster its mean, then its basis."""
    return np.concatenate([comp.means[:, None], comp.bases], axis=1).ravel()


def from_stored(stream, table, clusters: int, basis: int, error: float) -> Compressed:
    """The :class:`Compressed` rows of a stored stream (N, ≥ n + 1) and table (C (n + 1) D,), read as
    untrusted data: ValueError for a table of the wrong size; a cluster index that is not a whole
    number in ``[0, C)`` or a weight that is not finite (damaged data) is clipped, never an index
    error."""
    table = np.asarray(table, np.float32).ravel()
    if clusters < 1 or table.size == 0 or table.size % (clusters * (basis + 1)):
        raise ValueError(f"its cluster table holds {table.size:,} numbers, not {clusters} × {basis + 1} matrices")
    blocks = np.nan_to_num(table.reshape(clusters, basis + 1, -1), nan=0.0, posinf=0.0, neginf=0.0)
    stream = np.asarray(stream, np.float32)
    index = np.nan_to_num(stream[:, 0], nan=0.0, posinf=0.0, neginf=0.0)
    cluster = np.clip(np.rint(index), 0, clusters - 1).astype(np.int32)
    weights = np.nan_to_num(stream[:, 1:basis + 1], nan=0.0, posinf=0.0, neginf=0.0)
    return Compressed(cluster, np.ascontiguousarray(weights), np.ascontiguousarray(blocks[:, 0]),
                      np.ascontiguousarray(blocks[:, 1:]), float(error))


def _fit_cluster(X: np.ndarray, basis: int) -> tuple:
    """Mean (D,) and ``basis`` leading principal directions (basis, D) of rows X (float64), from
    the eigenvectors of the smaller of the two Gram matrices (3–5× faster than an SVD here);
    directions the rows do not span are left zero."""
    mean = X.mean(axis=0)
    B = np.zeros((basis, X.shape[1]))
    A = X - mean
    if X.shape[0] < 2 or basis == 0:
        return mean, B
    rows_side = A.shape[0] <= A.shape[1]
    values, vectors = np.linalg.eigh(A @ A.T if rows_side else A.T @ A)
    keep = np.argsort(values)[::-1][:basis]
    keep = keep[values[keep] > 1e-12 * max(float(values.max()), 1e-300)]
    if rows_side:  # right singular vectors from the left ones: v = Aᵀu / σ
        V = (A.T @ vectors[:, keep]) / np.sqrt(values[keep])
        B[:keep.size] = V.T
    else:
        B[:keep.size] = vectors[:, keep].T
    return mean, B


def _residuals(X, sq, means, bases) -> np.ndarray:
    """``‖x − μ_k‖² − ‖B_k (x − μ_k)‖²`` (N, C): each row's squared error in each cluster."""
    C, n, D = bases.shape
    to_mean = sq[:, None] - 2.0 * X @ means.T + np.einsum("cd,cd->c", means, means)[None]
    if n == 0:
        return np.maximum(to_mean, 0.0)
    projected = (X @ bases.reshape(C * n, D).T).reshape(-1, C, n) - np.einsum("cid,cd->ci", bases, means)[None]
    return np.maximum(to_mean - np.einsum("nci,nci->nc", projected, projected), 0.0)


def _seeds(X, sq, clusters: int, rng) -> np.ndarray:
    """k-means++: each next seed drawn in proportion to the squared distance to the nearest one."""
    first = int(np.argmax(sq))
    chosen = [first]
    nearest = np.maximum(sq - 2.0 * X @ X[first] + sq[first], 0.0)
    for _ in range(1, clusters):
        total = nearest.sum()
        pick = int(rng.choice(X.shape[0], p=nearest / total)) if total > 0 else int(rng.integers(X.shape[0]))
        chosen.append(pick)
        nearest = np.minimum(nearest, np.maximum(sq - 2.0 * X @ X[pick] + sq[pick], 0.0))
    return np.asarray(chosen)


def fit(vectors: np.ndarray, clusters: int, basis: int, rounds: int = ROUNDS, seed: int = SEED,
        fit_rows: int = FIT_ROWS) -> Compressed:
    """The CPCA of rows ``vectors`` (N, D) (module doc): ``clusters`` ≤ N, ``basis`` ≥ 0. Beyond
    ``fit_rows`` rows (a texel atlas: 262k at 512²) the rounds run on that many rows spread evenly
    over the data, then every row is assigned to its best cluster once and weighted there."""
    X = np.asarray(vectors)
    N, D = X.shape
    if not 1 <= clusters <= N:
        raise ValueError(f"{clusters} clusters for {N} rows: between 1 and the row count")
    if N > fit_rows:  # the rows stay as given (float32: a 512² atlas's are 0.8 GB); blocks are read in float64
        fitted = fit(X[np.linspace(0, N - 1, fit_rows).round().astype(np.int64)], clusters, basis, rounds, seed,
                     fit_rows)
        return _assigned(X, fitted.means.astype(np.float64), fitted.bases.astype(np.float64))
    X = X.astype(np.float64)
    rng = np.random.default_rng(seed)
    sq = np.einsum("nd,nd->n", X, X)
    means, bases = X[_seeds(X, sq, clusters, rng)].copy(), np.zeros((clusters, basis, D))
    assign = np.full(N, -1)
    for _ in range(rounds):
        error = _residuals(X, sq, means, bases)
        moved = np.argmin(error, axis=1)
        empty = np.setdiff1d(np.arange(clusters), moved)
        worst = np.argsort(-error[np.arange(N), moved])[:empty.size]
        moved[worst] = empty  # an emptied cluster restarts at a row it reconstructs exactly
        if np.array_equal(moved, assign):
            break
        changed = np.unique(np.r_[moved[moved != assign], assign[(moved != assign) & (assign >= 0)]])
        assign = moved
        for k in changed:  # a cluster no row left or joined keeps its fit
            means[k], bases[k] = _fit_cluster(X[assign == k], basis)
    return _weighted(X, assign, means, bases)


def _assigned(X, means, bases) -> Compressed:
    """Every row of ``X`` in the cluster that reconstructs it best, weighted there (8,192 rows at a time)."""
    assign = []
    for a in range(0, X.shape[0], 8192):
        block = np.asarray(X[a:a + 8192], np.float64)
        assign.append(np.argmin(_residuals(block, np.einsum("nd,nd->n", block, block), means, bases), axis=1))
    return _weighted(X, np.concatenate(assign), means, bases)


def _weighted(X, assign, means, bases) -> Compressed:
    """The rows' weights in their clusters and the stated error (module doc), cluster by cluster
    (no (N, n, D) temporary: 2 GB for a 512² atlas)."""
    weights = np.zeros((X.shape[0], bases.shape[1]))
    missed = 0.0
    for k in range(means.shape[0]):
        rows = np.flatnonzero(assign == k)
        centred = np.asarray(X[rows], np.float64) - means[k]
        weights[rows] = centred @ bases[k].T
        missed += float(np.sum((centred - weights[rows] @ bases[k]) ** 2))
    total = sum(float(np.sum(np.asarray(X[a:a + 8192], np.float64) ** 2)) for a in range(0, X.shape[0], 8192))
    error = float(np.sqrt(missed / total)) if total > 0 else 0.0
    return Compressed(assign.astype(np.int32), weights.astype(np.float32), means.astype(np.float32),
                      bases.astype(np.float32), error)


def _off_diagonal_scale(K: int) -> np.ndarray:
    i, j = np.triu_indices(K)
    return np.where(i == j, 1.0, np.sqrt(2.0))


def matrix_vectors(packed: np.ndarray, K: int, rgb: bool) -> np.ndarray:
    """A glossy bake's stored matrices (V, P) — per channel (V, 3K²) — as vectors whose norm is the
    matrices' Frobenius norm (module doc), in their own precision (float32 as stored)."""
    packed = np.asarray(packed)
    return packed if rgb else packed * _off_diagonal_scale(K).astype(packed.dtype)


def vector_matrices(vectors: np.ndarray, K: int, rgb: bool) -> np.ndarray:
    """The inverse of :func:`matrix_vectors`: the stored (packed) form."""
    vectors = np.asarray(vectors, np.float64)
    return vectors if rgb else vectors / _off_diagonal_scale(K)


def compress(packed: np.ndarray, K: int, rgb: bool, clusters: int, basis: int) -> Compressed:
    """The CPCA of a glossy bake's stored matrices (V, P) or (V, 3K²)."""
    return fit(matrix_vectors(packed, K, rgb), clusters, basis)


def basis_light(comp: Compressed, K: int, rgb: bool, light: np.ndarray) -> np.ndarray:
    """The light through each cluster's mean and basis matrices: (C, n + 1, K, 3) float32."""
    stack = np.concatenate([comp.means[:, None], comp.bases], axis=1).reshape(-1, comp.means.shape[1])
    packed = vector_matrices(stack, K, rgb).astype(np.float32)
    L = np.asarray(light, np.float32)[:K]
    if rgb:
        out = glossy_bounce.apply(glossy_bounce.unpack_rgb(packed, K), L)
    else:
        out = glossy.transferred(packed, L)
    return out.reshape(comp.clusters, comp.basis + 1, K, 3)


def incident(comp: Compressed, K: int, rgb: bool, light: np.ndarray) -> np.ndarray:
    """``M·L`` of every row (N, K, 3) float32 from the compressed matrices (module doc): one small
    product per cluster over its rows' weights, in cluster order, then back to row order."""
    per_basis = basis_light(comp, K, rgb, light).reshape(comp.clusters, comp.basis + 1, 3 * K)
    order, bounds, weights = comp.groups
    out = np.empty((order.size, 3 * K), np.float32)
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if b > a:
            np.matmul(weights[a:b], per_basis[k, 1:], out=out[a:b])
            out[a:b] += per_basis[k, 0]
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    return out[inverse].reshape(-1, K, 3)

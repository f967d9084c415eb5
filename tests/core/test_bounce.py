"""The bounce operator's canonical rows, their part-file encoding and the block product
(:mod:`prt_addon.bounce`)."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import bounce, estimate, shards, transport


def _raw_operator(monkeypatch):
    """The bounce operator of a sphere resting on a floor with its raw float values (``finish``
    skipped) and the direct transport it bounces."""
    v, t = merge(uv_sphere(16, 32, radius=0.5, center=(0, 0, 0.5)), grid_plane(3.0, 24))
    monkeypatch.setattr(bounce.DenseBounce, "finish", lambda self: None)
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=600, seed=2, albedo=0.8,
                         keep_operator=True, bounces=1)
    rows, cols = np.nonzero(res.bounce_operator.matrix)
    return len(v), rows, cols, res.bounce_operator.matrix[rows, cols], res


def test_canonical_rows_keep_each_row_total_and_change_the_bounce_by_little(monkeypatch):
    """8-bit codes with the rounding carried along the row: every row's total (the share of its
    hemisphere the vertex gathers) is kept to float32 precision, no code overflows, and one
    bounce of this contact scene's transport moves by ≤ 0.2% RMS (the codes' rounding, ≤ half a
    step of 1/254 of a row's largest value, averages out over a row's entries: measured 0.11% here,
    where rows have ~100 entries, 0.04% on Suzanne on a floor at 2,048 samples) — while the bounce
    light is a fraction of the shading and the direct light's own noise is ~0.5% at 600 samples."""
    V, rows, cols, vals, res = _raw_operator(monkeypatch)
    coded = bounce.quantise(rows, cols, vals)
    assert coded.nnz == vals.size and coded.codes.max() <= 255
    raw_total = np.add.reduceat(vals.astype(np.float64), np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]]))
    kept_total = np.add.reduceat(coded.values().astype(np.float64), np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]]))
    np.testing.assert_allclose(kept_total, raw_total, rtol=1e-6)
    raw = np.zeros((V, V), np.float32)
    raw[rows, cols] = vals
    kept = np.zeros((V, V), np.float32)
    kept[rows, cols] = coded.values()
    X = np.asarray(res.transport[:, :, 0], np.float64)  # the bake's transport: what B multiplies
    change = estimate.relative_rms(kept @ X, raw @ X)
    assert 0 < change <= 2e-3, change


def test_quantising_in_passes_gives_the_same_codes(monkeypatch):
    """Rows are quantised on their own in exact integer running sums: passes of any size (a shard's
    rows, one process's) give the same codes and scales."""
    V, rows, cols, vals, _ = _raw_operator(monkeypatch)
    whole = bounce.quantise(rows, cols, vals)
    monkeypatch.setattr(bounce, "QUANTISE_CHUNK", 97)
    small = bounce.quantise(rows, cols, vals)
    for field in ("row_ids", "counts", "cols", "codes", "scales"):
        assert np.array_equal(getattr(whole, field), getattr(small, field)), field
    half = rows >= V // 2  # the second half's rows alone, as a shard quantises them
    lower = bounce.quantise(rows[half], cols[half], vals[half])
    assert np.array_equal(lower.codes, whole.codes[-lower.nnz:])


def _coded(V=50, seed=0):
    rng = np.random.default_rng(seed)
    rows = np.sort(rng.choice(V, 30, replace=False))
    parts = [(np.full(n, r), np.sort(rng.choice(V, n, replace=False))) for r, n in zip(rows, rng.integers(1, 20, 30))]
    r, c = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    return bounce.quantise(r, c, rng.random(r.size).astype(np.float32))


def test_part_encoding_round_trips_and_damage_is_named():
    """The part arrays read back exactly; each kind of damage is one ValueError saying what."""
    coded = _coded()
    arrays = coded.to_arrays()
    back = bounce.Rows8.from_arrays(arrays, 50, np.arange(50))
    for field in ("row_ids", "counts", "cols", "codes", "scales"):
        assert np.array_equal(getattr(back, field), getattr(coded, field)), field
    damages = {
        "leave the": dict(bounce_gaps=np.where(np.arange(coded.nnz) == 0, 60, arrays["bounce_gaps"]).astype(np.uint16)),
        "not ascending": dict(bounce_gaps=np.zeros(coded.nnz, np.uint16)),
        "not its own rows": dict(bounce_rows=arrays["bounce_rows"][::-1].copy()),
        "do not match": dict(bounce_counts=arrays["bounce_counts"] + 1),
        "scales": dict(bounce_scales=np.full(coded.row_ids.size, np.nan, np.float32)),
        "number types": dict(bounce_codes=arrays["bounce_codes"].astype(np.float32)),
    }
    for says, change in damages.items():
        with pytest.raises(ValueError, match=says):
            bounce.Rows8.from_arrays(dict(arrays, **change), 50, np.arange(50))
    with pytest.raises(ValueError, match="not its own rows"):
        bounce.Rows8.from_arrays(arrays, 50, np.arange(10))  # another shard's rows


def test_rows_joined_out_of_order_come_back_in_row_order():
    coded = _coded()
    cut = coded.row_ids.size // 2
    at = int(coded.counts[:cut].sum())
    first = bounce.Rows8(coded.row_ids[:cut], coded.counts[:cut], coded.cols[:at], coded.codes[:at], coded.scales[:cut])
    second = bounce.Rows8(coded.row_ids[cut:], coded.counts[cut:], coded.cols[at:], coded.codes[at:],
                          coded.scales[cut:])
    joined = bounce.Rows8.join([second, first])
    for field in ("row_ids", "counts", "cols", "codes", "scales"):
        assert np.array_equal(getattr(joined, field), getattr(coded, field)), field


def test_block_product_equals_the_coordinate_product(monkeypatch):
    """Dense blocks, coordinate blocks (past the budget or too sparse) and both mixed give ``B @ X``
    to float32 rounding (the same sums in another order)."""
    V, rows, cols, vals, res = _raw_operator(monkeypatch)
    coded = bounce.quantise(rows, cols, vals)
    X = np.random.default_rng(1).random((V, 9, 3))
    reference = np.zeros((V, V), np.float64)
    reference[rows, cols] = coded.values()
    expected = (reference @ X.reshape(V, -1)).reshape(X.shape)
    kinds = set()
    for floor, fill in ((256 << 20, 16), (0, 16), (256 << 20, 0)):
        monkeypatch.setattr(bounce, "BLOCK_BYTES_FLOOR", floor)
        monkeypatch.setattr(bounce, "BLOCK_FILL", fill)
        op = bounce.SparseBounce(V)
        op.set_rows(coded)
        kinds |= {cols_ is None for _, cols_, _ in op.blocks()}
        np.testing.assert_allclose(op.apply(X), expected, rtol=2e-6, atol=1e-7)
    assert kinds == {True, False}  # both kinds of block were exercised


def test_a_part_with_damaged_bounce_rows_is_refused_in_one_line(tmp_path):
    coded = _coded()
    meta = dict(settings={}, objects=["A"], vertices=50, traced=50, digest="x", count=1, shard=0, rays=1)
    path = tmp_path / "p.npz"
    shards.write_part(path, np.arange(50), np.zeros((50, 9)), meta, bounce=coded)
    assert shards.read_parts([path]).bounce.nnz == coded.nnz
    arrays = dict(np.load(path))
    arrays["bounce_gaps"] = arrays["bounce_gaps"] * 0
    np.savez_compressed(path, **arrays)
    with pytest.raises(ValueError, match=r"damaged PRT Bake part file \(its bounce columns are not ascending"):
        shards.read_parts([path])


def test_columns_used_is_unique_with_its_inverse():
    """The block builder's scratch-array path gives np.unique's answer and leaves the scratch clean."""
    cols = np.random.default_rng(3).integers(0, 500, 2000)
    seen = np.full(500, -1, np.int64)
    used, inverse = bounce._columns_used(cols, seen)
    expected, expected_inverse = np.unique(cols, return_inverse=True)
    assert np.array_equal(used, expected) and np.array_equal(inverse, expected_inverse)
    assert np.all(seen == -1)

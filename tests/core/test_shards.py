"""Shards (:mod:`prt_addon.shards`): a deterministic split, exact joins, and bad parts refused."""

import numpy as np
import pytest
from meshes import uv_sphere

from prt_addon import shards, transport


def test_split_covers_every_traced_vertex_once_whatever_n():
    traced = np.arange(3, 1000, 3)
    for n in (1, 2, 7, 400):
        parts = [shards.split(traced, i, n) for i in range(n)]
        assert np.array_equal(np.concatenate(parts), traced)
        assert max(p.size for p in parts) - min(p.size for p in parts) <= 1


def test_a_vertex_bakes_the_same_bits_in_any_work_item():
    """What sharding relies on: baking a subset of the vertices gives those rows bit for bit."""
    v, t = uv_sphere(16, 32, inward=True, z_max=0.4)
    whole = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64, seed=3)
    rows = np.arange(5, len(v), 7)
    part = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64, seed=3, vertices=rows,
                          rays_per_chunk=64 * 3)  # other work items, other neighbours
    assert np.array_equal(part.transport[rows], whole.transport[rows])


@pytest.mark.parametrize("dense_limit", [10_000, 100])  # dense and sparse bounce operators
@pytest.mark.parametrize("samples", [64, 600])  # uniform QMC, the adaptive sampler's pilot gather
def test_interreflected_shards_merge_bitwise(monkeypatch, tmp_path, dense_limit, samples):
    """Interreflection in shards: each shard's direct pass and bounce-operator rows, written to
    part files, read back in any order and bounced after the merge, equal the one-process
    interreflected bake bit for bit — with the dense and with the sparse operator."""
    monkeypatch.setattr(transport.DenseBounce, "MAX_VERTICES", dense_limit)
    v, t = uv_sphere(12, 24, inward=True, z_max=0.5)
    kw = dict(mode="INTERREFLECTED", degree=2, samples=samples, seed=4, albedo=0.7, bounces=0)
    whole = transport.bake(v, t, **kw)
    meta = {"settings": {}, "objects": ["Bowl"], "vertices": len(v), "traced": len(v), "digest": "x", "count": 3}
    for i in range(3):
        rows = shards.split(np.arange(len(v)), i, 3)
        part = transport.bake(v, t, vertices=rows, bounce_pass=False, **kw)
        assert part.transport.dtype == np.float32 and part.bounce_operator is not None
        shards.write_part(tmp_path / f"p{i}.npz", rows, part.transport[rows], dict(meta, shard=i, rays=part.rays),
                          bounce=part.bounce_operator.coded)
    merged = shards.read_parts([tmp_path / f"p{i}.npz" for i in (2, 0, 1)])
    direct = transport.bake(v, t, vertices=np.zeros(0, np.int64), bounce_pass=False, **kw)
    direct.transport[merged.rows] = merged.transport
    result = transport.bounce_result(direct, merged.bounce, 0.7, bounces=0)
    assert np.array_equal(result.transport, whole.transport) and result.bounces == whole.bounces > 1


def test_parts_join_and_bad_sets_are_named(tmp_path):
    meta = {"settings": {"samples": 32}, "objects": ["A"], "vertices": 10, "traced": 10, "digest": "x", "count": 2}
    for i in range(2):
        rows = np.arange(i * 5, i * 5 + 5)
        shards.write_part(tmp_path / f"p{i}.npz", rows, np.full((5, 9), i, np.float32), dict(meta, shard=i, rays=7))
    merged = shards.read_parts([tmp_path / "p1.npz", tmp_path / "p0.npz"])
    assert merged.rays == 14 and sorted(merged.rows) == list(range(10)) and merged.transport.shape == (10, 9)
    with pytest.raises(ValueError, match="missing"):
        shards.read_parts([tmp_path / "p0.npz"])
    shards.write_part(tmp_path / "q1.npz", np.arange(5, 10), np.zeros((5, 9)),
                      dict(meta, settings={"samples": 64}, shard=1, rays=7))
    with pytest.raises(ValueError, match="another bake"):
        shards.read_parts([tmp_path / "p0.npz", tmp_path / "q1.npz"])
    (tmp_path / "junk.npz").write_bytes(b"not a part")
    with pytest.raises(ValueError, match="not a PRT Bake part"):
        shards.read_parts([tmp_path / "junk.npz"])
    with pytest.raises(ValueError):
        shards.parse_shard("2/2")


def test_a_part_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """A write that fails half-way (a full disk) leaves neither a half part at the final path nor a
    temporary file (it left a 48 KiB half part that the merge then choked on); a good write reads back."""
    path = tmp_path / "p.npz"
    meta = dict(shard=0, count=1, rays=0, settings={}, objects=["A"])

    def full_disk(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(shards.np, "savez_compressed", full_disk)
    try:
        shards.write_part(path, np.arange(3), np.ones((3, 4), np.float32), meta)
    except OSError:
        pass
    assert not path.exists() and list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    shards.write_part(path, np.arange(3), np.ones((3, 4), np.float32), meta)
    assert shards.read_parts([path]).rows.tolist() == [0, 1, 2]


def test_cost_bounds_give_shards_of_equal_work():
    """Shards split by predicted cost (issue 39): each shard's total is within one vertex's cost
    of the mean (contiguous cuts can do no better), the ranges cover every vertex once, and
    equal costs give the equal-count split."""
    rng = np.random.default_rng(5)
    cost = np.where(rng.random(10_000) < 0.3, 40.0, 1.0) * rng.uniform(0.5, 1.5, 10_000)
    cost[:3000] *= 8  # an expensive object first, as Suzanne before her floor
    for n in (1, 2, 7, 64):
        b = shards.cost_bounds(cost, n)
        assert b[0] == 0 and b[-1] == cost.size and np.all(np.diff(b) >= 0)
        sums = np.array([cost[b[k]:b[k + 1]].sum() for k in range(n)])
        assert np.abs(sums - cost.sum() / n).max() <= cost.max()
    equal = shards.cost_bounds(np.ones(10), 3)
    assert np.diff(equal).tolist() == [3, 3, 4]
    with pytest.raises(ValueError, match="positive"):
        shards.cost_bounds(np.array([1.0, 0.0]), 2)


def test_a_part_with_a_damaged_noise_pilot_is_refused_in_one_line(tmp_path):
    """The noise pilot a part carries is read as untrusted input too: its rows must be the part's,
    its transport the part's width and finite."""
    meta = dict(settings={}, objects=["A"], vertices=10, traced=10, digest="x", count=1, shard=0, rays=1)
    rows, T = np.arange(10), np.ones((10, 9), np.float32)
    good = (np.array([2, 7]), np.ones((2, 9)), np.ones((2, 9), np.float32))
    shards.write_part(tmp_path / "good.npz", rows, T, meta, pilot=good)
    assert np.array_equal(shards.read_parts([tmp_path / "good.npz"]).pilot[0], [2, 7])
    bad = {"not among its rows": (np.array([2, 70]), *good[1:]),
           "do not match": (good[0], np.ones((2, 4)), good[2]),
           "not all finite": (good[0], np.full((2, 9), np.nan), good[2])}
    for says, pilot in bad.items():
        shards.write_part(tmp_path / "bad.npz", rows, T, meta, pilot=pilot)
        with pytest.raises(ValueError, match=f"damaged PRT Bake part file .*{says}"):
            shards.read_parts([tmp_path / "bad.npz"])


def test_the_parts_reuse_records_add_up_and_a_damaged_one_is_refused(tmp_path):
    """Each part carries what spatial reuse did over its own rows: the merge adds the counts (every
    row is one part's) and keeps the gate's global figures, so a merged bake's log says what the
    one-process log says; a record that is not one is refused in one line, naming what is wrong."""
    meta = dict(settings={}, objects=["A"], vertices=10, traced=10, digest="x", count=2, rays=1)
    records = [dict(rows=5, predicted=3, refused=1, check_rays=96, tolerance=0.004, noise=0.001, sample_share=0.8),
               dict(rows=5, predicted=2, refused=0, check_rays=64, tolerance=0.004, noise=0.001, sample_share=0.8)]
    for i, record in enumerate(records):
        rows = np.arange(i * 5, i * 5 + 5)
        shards.write_part(tmp_path / f"p{i}.npz", rows, np.ones((5, 9), np.float32), dict(meta, shard=i, reuse=record),
                          predicted=rows[:record["predicted"]])
    merged = shards.read_parts([tmp_path / "p0.npz", tmp_path / "p1.npz"])
    joined = merged.reuse
    assert (joined.rows, joined.predicted, joined.refused, joined.check_rays) == (10, 5, 1, 160)
    assert (joined.tolerance, joined.sample_share) == (0.004, 0.8) and list(joined.accepted) == [0, 1, 2, 5, 6]
    assert "5 of 10 vertices (50%) predicted" in joined.describe()
    bad = {"not one": dict(records[1], extra=1), "whole numbers": dict(records[1], rows=-5),
           "not a number": dict(records[1], noise=float("nan")), "more rows": dict(records[1], predicted=9)}
    for says, record in bad.items():
        shards.write_part(tmp_path / "p1.npz", np.arange(5, 10), np.ones((5, 9), np.float32),
                          dict(meta, shard=1, reuse=record))
        with pytest.raises(ValueError, match=f"damaged PRT Bake part file .*{says}"):
            shards.read_parts([tmp_path / "p0.npz", tmp_path / "p1.npz"])

"""Spatial reuse (prt_addon/spatial.py, prt_addon/reuse.py): a box resting on a fine floor — sharp
contact shadows — baked with predictions against a reference and against the same bake traced in
full; the prediction stencil's exactness; the same bits however the bake is cut up."""

import numpy as np
import pytest
from meshes import grid_plane, merge

from prt_addon import bounce, envmap, estimate, ray_budgets, reuse, sh, shading, spatial, transport
from prt_addon.bake_input import BakeInput

SAMPLES = 512
LIGHT = envmap.project_constant([1.0, 1.0, 1.0], 2) + 1.5 * sh.eval_sh(np.array([[0.6, 0.3, 0.74]]), 2)[0][:, None]


def _cube(n: int):
    """A unit cube of n×n quads per face (faces not welded), resting on z = 0."""
    v, t = grid_plane(size=1.0, n=n, z=0.5)
    turns = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float),
             np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float), np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float),
             np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)]
    return merge(*[(v @ r.T + [0.05, 0.05, 0.5], t) for r in turns])


@pytest.fixture(scope="module")
def box_on_floor():
    """A box resting on a 110×110 floor (two objects: the floor's foot row touches the box)."""
    floor = grid_plane(size=4.0, n=110)
    v, t = merge(floor, _cube(12))
    parts = np.r_[np.zeros(floor[0].shape[0], np.int64), np.ones(v.shape[0] - floor[0].shape[0], np.int64)]
    inputs = BakeInput.build(v, t, parts=parts)
    rows = np.flatnonzero(inputs.valid)
    reference = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=4096, seed=11).transport
    full = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=SAMPLES, seed=0)
    reused = transport.drain(reuse.bake_steps(inputs, rows, rows, samples=SAMPLES, degree=2, seed=0))
    return inputs, rows, reference, full, reused


def _shaded(T, rows):
    return shading.shade(np.asarray(T, np.float64)[rows], LIGHT)


def _predicted(inputs, rows, reused_T, full_T):
    """Rows whose values are not the full bake's (predicted ones: a traced row is the same bits)."""
    return rows[np.any(reused_T[rows] != full_T[rows], axis=1)]


def test_predictions_on_a_box_resting_on_a_floor_are_as_accurate_as_tracing(box_on_floor):
    """More than half the rows predicted, for less than half the rays (47% here); over the predicted
    rows the error against a 4,096-sample reference is no larger than the full bake's (5% slack:
    the RMS of ~10⁴ rows' noise), and so over the whole bake — whose stated noise is within 2× of
    its true error (the noise estimate re-traces predicted rows too)."""
    inputs, rows, reference, full, reused = box_on_floor
    predicted = _predicted(inputs, rows, reused.transport, full.transport)
    assert predicted.size == reused.reuse.predicted and predicted.size > 0.5 * rows.size
    assert reused.rays < 0.5 * full.rays, (reused.rays, full.rays)
    ref_p = _shaded(reference, predicted)
    err_reused = estimate.relative_rms(_shaded(reused.transport, predicted), ref_p)
    err_full = estimate.relative_rms(_shaded(full.transport, predicted), ref_p)
    assert err_reused <= 1.05 * err_full, (err_reused, err_full)
    ref = _shaded(reference, rows)
    true_error = estimate.relative_rms(_shaded(reused.transport, rows), ref)
    assert true_error <= 1.05 * estimate.relative_rms(_shaded(full.transport, rows), ref)
    # the stored noise estimate re-traces rows predicted and traced alike: it sees the predictions' error
    stated = estimate.estimate_error(reused, inputs=inputs, light=LIGHT)
    assert 0.5 < stated / true_error < 2.0, (stated, true_error)


def test_no_prediction_exceeds_its_stated_bound_and_contacts_are_traced(box_on_floor):
    """Each predicted row is within the stated bound of the reference: the tolerance τ plus four
    of the bake's own per-row noise σ (its anchors' noise reaches the prediction, averaged), and
    the reference's noise (an eighth of the bake's: 8× the samples, the adaptive error falls as
    1/S) — measured 0.64% against 1.14%, where the full bake's worst row is 0.57% off. Every floor
    row at the box's foot — the contact shadow — is traced, as in the full bake."""
    inputs, rows, reference, full, reused = box_on_floor
    stats = reused.reuse
    predicted = _predicted(inputs, rows, reused.transport, full.transport)
    unorm = reuse.open_norm(2)
    err = np.linalg.norm(reused.transport[predicted] - reference[predicted], axis=1) / unorm
    bound = stats.tolerance + 4.0 * stats.noise * (1 + 1 / 8)
    assert err.max() <= bound, (err.max(), bound)
    foot = inputs.contacts().has
    assert foot.sum() > 100 and not np.isin(np.flatnonzero(foot), predicted).any()
    np.testing.assert_array_equal(reused.transport[foot], full.transport[foot])


def test_a_bake_with_reuse_is_the_same_however_it_is_cut_up(box_on_floor):
    """Other work items, and two 'shards' each asking for half the rows of the same bake: the same
    bits, row for row, as one bake (each shard traces the anchors its rows read)."""
    inputs, rows, _, _, reused = box_on_floor
    other = transport.drain(reuse.bake_steps(inputs, rows, rows, samples=SAMPLES, degree=2, seed=0,
                                             rays_per_chunk=SAMPLES * 37))
    np.testing.assert_array_equal(other.transport, reused.transport)
    for half in (rows[::2], rows[1::2]):
        part, _ = transport.drain(ray_budgets.traced_steps(inputs, half, None, samples=SAMPLES, mode="SHADOWED",
                                                           universe=rows, spatial_reuse=True, degree=2, seed=0))
        np.testing.assert_array_equal(part.transport[half], reused.transport[half])


def test_with_no_tolerance_nothing_is_predicted_and_the_bake_is_the_full_one(box_on_floor, monkeypatch):
    """τ = 0: every prediction is refused and traced — the full bake, bit for bit."""
    inputs, rows, _, full, _ = box_on_floor
    monkeypatch.setattr(reuse, "TOLERANCE_NOISE", 0.0)
    strict = transport.drain(reuse.bake_steps(inputs, rows, rows, samples=SAMPLES, degree=2, seed=0))
    assert strict.reuse.predicted == 0
    np.testing.assert_array_equal(strict.transport[rows], full.transport[rows])


def _bumpy_grid(n=24):
    v, t = grid_plane(size=2.0, n=n)
    v[:, 2] = 0.05 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    return v, t


def test_the_stencil_is_exact_for_linear_values_and_its_misfit_sees_curvature():
    """Across a grid: the prediction of a linear function of position is exact, its leave-one-out
    misfit zero; a quadratic one bends, and the misfit grows with it."""
    v, t = grid_plane(size=2.0, n=24)
    inputs = BakeInput.build(v, t)
    rows = np.arange(v.shape[0])
    graph = spatial.edge_graph(t, v.shape[0])
    is_anchor = spatial.anchors(graph, rows, spatial.boundary_rows(t, v.shape[0]))
    st = spatial.stencil(graph, v, inputs.normals, is_anchor, rows[~is_anchor])
    assert st.rows.size > 0.5 * (~is_anchor).sum()
    linear = (v @ [0.3, -0.7, 0.2] + 0.5)[:, None]
    np.testing.assert_allclose(st.mean(linear), linear[st.rows], atol=1e-12)
    assert st.misfit(linear).max() < 1e-10
    bent = (v[:, 0] ** 2)[:, None]
    assert np.abs(st.mean(bent) - bent[st.rows]).max() > 1e-4
    assert np.all(st.misfit(4 * bent) > 3.9 * st.misfit(bent))


def test_anchors_are_a_maximal_independent_set_with_the_forced_rows():
    """No two anchors share an edge (forced rows aside); every other row has an anchor neighbour."""
    v, t = _bumpy_grid(30)
    graph = spatial.edge_graph(t, v.shape[0])
    forced = spatial.boundary_rows(t, v.shape[0])
    is_anchor = spatial.anchors(graph, np.arange(v.shape[0]), forced)
    indptr, indices = graph
    owner = np.repeat(np.arange(v.shape[0]), np.diff(indptr))
    free = is_anchor & ~forced
    assert not np.any(free[owner] & is_anchor[indices])
    has_anchor = np.bincount(owner, is_anchor[indices], minlength=v.shape[0]) > 0
    assert np.all(is_anchor | has_anchor) and np.all(is_anchor[forced])
    again = spatial.anchors(graph, np.arange(v.shape[0])[::-1], forced)
    np.testing.assert_array_equal(again, is_anchor)


@pytest.fixture(scope="module")
def interreflected(box_on_floor):
    """The box on the floor, albedo 0.7, three bounces: traced in full, with reuse, and a reference."""
    inputs, rows, _, _, _ = box_on_floor
    albedo = np.full((inputs.V, 3), 0.7)
    kw = dict(mode="INTERREFLECTED", albedo=albedo, bounces=3, degree=2)
    def bake(samples, seed, reuse_on):
        return transport.drain(ray_budgets.bake_steps(inputs, rows, None, samples=samples, seed=seed,
                                                      spatial_reuse=reuse_on, **kw))
    return bake(SAMPLES, 0, False), bake(SAMPLES, 0, True), bake(4096, 5, False), kw


def test_interreflected_predictions_get_their_anchors_bounced_light(box_on_floor, interreflected):
    """Predicted rows gather no bounce light of their own; each bounce gives them their anchors'
    (the same plane fit): the whole bake's error against a 4,096-sample reference stays within 10%
    of the full bake's (measured 0.85×), for fewer than half its rays (47%). Without that fill the
    bake is 3.7% off (its predicted rows get no bounced light); with contact rows among the anchors
    0.90% (a contact's gather misses the floor it stands on: they are traced, never read)."""
    inputs, rows, _, _, _ = box_on_floor
    full, reused, reference, _ = interreflected
    assert reused.reuse.predicted > 0.5 * rows.size and reused.rays < 0.5 * full.rays
    ref = _shaded(reference.transport, rows)
    err_reused = estimate.relative_rms(_shaded(reused.transport, rows), ref)
    err_full = estimate.relative_rms(_shaded(full.transport, rows), ref)
    assert err_reused <= 1.1 * err_full, (err_reused, err_full)


def test_an_interreflected_bake_with_reuse_merges_from_shards_bit_for_bit(box_on_floor, interreflected):
    """Two shards' direct passes (each tracing the anchors its rows read, keeping its own bounce
    rows), joined and bounced with the predicted rows they list: the one-process bake's bits — and
    their reuse records joined, its figures (what the merge's log says)."""
    inputs, rows, _, _, _ = box_on_floor
    _, reused, _, kw = interreflected
    parts = [transport.drain(ray_budgets.traced_steps(inputs, half, None, samples=SAMPLES, universe=rows,
                                                      spatial_reuse=True, seed=0, **kw))
             for half in (rows[: rows.size // 3], rows[rows.size // 3:])]
    direct = parts[0][0]
    direct.transport[rows.size // 3:] = parts[1][0].transport[rows.size // 3:]
    predicted = np.union1d(parts[0][0].reuse.accepted[parts[0][0].reuse.accepted < rows.size // 3],
                           parts[1][0].reuse.accepted[parts[1][0].reuse.accepted >= rows.size // 3])
    coded = bounce.Rows8.join([parts[0][1], parts[1][1]])
    fill = ray_budgets.reuse_fill(inputs, rows, None, SAMPLES, "INTERREFLECTED", predicted)
    merged = transport.bounce_result(direct, coded, kw["albedo"], bounces=3, fill=fill)
    np.testing.assert_array_equal(merged.transport, reused.transport)
    joined, one = reuse.Reuse.from_records([p[0].reuse.record() for p in parts], predicted), reused.reuse
    assert (joined.rows, joined.predicted, joined.refused, joined.tolerance, joined.sample_share) == \
        (one.rows, one.predicted, one.refused, one.tolerance, one.sample_share)  # what the merge's log says
    assert joined.describe() == one.describe()


def test_where_predictions_would_not_pay_every_vertex_is_traced_and_the_log_says_why():
    """Bumps four edges wide: neighbouring vertices see different shadows, so no fit of a sample of
    the finest round passes — the bake traces every vertex (the full bake's bits; the calibration's
    re-trace the only extra rays, 2.5%) and says why it predicted none."""
    v, t = grid_plane(size=2.0, n=70)
    v[:, 2] = 0.04 * np.sin(2 * np.pi * v[:, 0] / 0.12) * np.cos(2 * np.pi * v[:, 1] / 0.12)
    inputs = BakeInput.build(v, t)
    rows = np.arange(v.shape[0])
    full = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=SAMPLES, seed=0)
    gated = transport.drain(reuse.bake_steps(inputs, rows, rows, samples=SAMPLES, degree=2, seed=0))
    assert gated.reuse.sample_share < reuse.WORTH_IT and gated.reuse.predicted == 0
    np.testing.assert_array_equal(gated.transport, full.transport)
    assert gated.rays < 1.05 * full.rays and "every vertex traced" in gated.reuse.describe()


def test_rows_without_a_mesh_texel_points_are_traced():
    """Rows no triangle joins (texel points) have no neighbours: the gate finds nothing to predict
    and the bake is the full one."""
    floor = grid_plane(size=1.0, n=4)
    points = np.random.default_rng(3).uniform(-0.5, 0.5, (5000, 3)) * [1, 1, 0] + [0, 0, 0.001]
    verts = np.vstack([floor[0], points])
    inputs = BakeInput.build(verts, floor[1], normals=np.tile([0.0, 0.0, 1.0], (verts.shape[0], 1)))
    rows = np.arange(floor[0].shape[0], verts.shape[0])
    full = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=SAMPLES, seed=0, vertices=rows)
    gated = transport.drain(reuse.bake_steps(inputs, rows, rows, samples=SAMPLES, degree=2, seed=0))
    assert gated.reuse.predicted == 0
    np.testing.assert_array_equal(gated.transport[rows], full.transport[rows])

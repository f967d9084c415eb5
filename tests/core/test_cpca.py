"""Clustered PCA of glossy transfer matrices (issue 40): exact where the data allows, the stated
error is the reconstruction's, and the per-cluster relight is the matrices' own."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere
from quadrature import project_sky, sky

from prt_addon import cpca, glossy, glossy_bounce, ray_budgets, sh, transport
from prt_addon.bake_input import BakeInput


def _subspace_rows(C=5, n=3, D=40, per=60, seed=1):
    """Rows lying exactly on C well-separated affine subspaces of dimension n."""
    rng = np.random.default_rng(seed)
    rows, labels = [], []
    for k in range(C):
        mean = rng.normal(size=D) * 10
        basis = np.linalg.qr(rng.normal(size=(D, n)))[0].T
        rows.append(mean + rng.normal(size=(per, n)) @ basis)
        labels.append(np.full(per, k))
    return np.vstack(rows), np.concatenate(labels)


def test_rows_on_a_few_affine_subspaces_are_found_and_kept_exactly():
    X, labels = _subspace_rows()
    comp = cpca.fit(X, 5, 3)
    assert comp.error < 1e-5
    np.testing.assert_allclose(comp.reconstruct(), X, atol=1e-3)
    pairs = set(zip(labels.tolist(), comp.cluster.tolist()))
    assert len(pairs) == 5  # each subspace is one cluster
    fewer = cpca.fit(X, 5, 2)
    assert fewer.error > 0.01  # one direction short of the data: the stated error says so
    with pytest.raises(ValueError, match="between 1 and the row count"):
        cpca.fit(X[:3], 4, 2)


def _sphere_over_plane_bake(L=2, bounced=False):
    """The sphere's and the plane's glossy bake; ``bounced``: the plane red (albedo), the sphere black."""
    plane = grid_plane(6.0, 12)
    v, t = merge(plane, uv_sphere(12, 24, radius=1.0, center=(0, 0, 1.3)))
    albedo = None
    if bounced:
        albedo = np.zeros((v.shape[0], 3))
        albedo[:plane[0].shape[0]] = (0.8, 0.2, 0.1)
    inp = BakeInput.build(v, t)
    rows = np.arange(v.shape[0])
    res = transport.drain(ray_budgets.bake_steps(inp, rows, None, samples=256, mode="GLOSSY", degree=L,
                                                 albedo=albedo, bounces=1))
    inp.close()
    return res


@pytest.mark.parametrize("bounced", [False, True])
def test_the_stated_error_is_the_reconstructions_and_the_relight_is_the_matrices_own(bounced):
    """A glossy bake of a sphere over a plane (degree 2; with the plane's bounced light: per
    channel): the stated error is the relative RMS of the matrices it keeps (Frobenius), the
    per-cluster relight equals ``M̂·L`` of those matrices, and the shown light's error under the
    analytic sky is within the stated error (measured 0.56–0.88× it here); the fit is the same bits
    again; more basis matrices never raise the error, and as many as the data's rank keep it whole."""
    L, K = 2, 9
    res = _sphere_over_plane_bake(L, bounced)
    assert res.rgb_matrices == bounced
    light = project_sky(sky, L)
    exact = glossy_bounce.apply(glossy_bounce.unpack_rgb(res.glossy, K), light) if bounced else \
        glossy.transferred(res.glossy, light)
    errors = []
    for n in (2, 4, 8):
        comp = cpca.compress(res.glossy, K, bounced, 16, n)
        X = cpca.matrix_vectors(res.glossy, K, bounced)
        kept = comp.reconstruct().astype(np.float64)
        assert comp.error == pytest.approx(np.sqrt(np.sum((X - kept) ** 2) / np.sum(X ** 2)), rel=1e-3)
        packed = cpca.vector_matrices(kept, K, bounced).astype(np.float32)
        of_kept = glossy_bounce.apply(glossy_bounce.unpack_rgb(packed, K), light) if bounced else \
            glossy.transferred(packed, light)
        shown = cpca.incident(comp, K, bounced, light)
        np.testing.assert_allclose(shown, of_kept, atol=2e-5 * np.abs(of_kept).max())
        shown_error = np.sqrt(np.mean((shown - exact) ** 2) / np.mean(exact ** 2))
        print(f"bounced {bounced}, 16 clusters × {n}: stated {100 * comp.error:.2f}%, shown {100 * shown_error:.2f}%")
        assert shown_error <= comp.error
        errors.append(comp.error)
    assert errors[0] >= errors[1] >= errors[2]
    again = cpca.compress(res.glossy, K, bounced, 16, 8)
    np.testing.assert_array_equal(again.weights, comp.weights)
    whole = cpca.compress(res.glossy, K, bounced, 1, min(res.glossy.shape))
    assert whole.error < 1e-5


def test_a_cluster_per_row_needs_no_basis():
    X, _ = _subspace_rows(C=2, per=5)
    comp = cpca.fit(X, X.shape[0], 0)
    assert comp.error < 1e-6 and comp.basis == 0
    light = np.ones((sh.sh_count(1), 3))
    packed = np.random.default_rng(0).normal(size=(6, glossy.pair_count(4))).astype(np.float32)
    comp = cpca.compress(packed, 4, False, 6, 0)
    np.testing.assert_allclose(cpca.incident(comp, 4, False, light), glossy.transferred(packed, light), atol=1e-5)


def test_many_rows_are_fitted_on_a_spread_of_them_and_every_row_assigned():
    """Beyond ``fit_rows`` the rounds run on rows spread over the data; every row is then in its
    best cluster: on exact subspace data the error stays ~0, and a sparse fit assigns as a full one."""
    X, labels = _subspace_rows(C=4, n=2, D=20, per=400)
    whole = cpca.fit(X, 4, 2)
    sparse = cpca.fit(X, 4, 2, fit_rows=200)
    assert sparse.error < 1e-5 and whole.error < 1e-5
    assert len(set(zip(labels.tolist(), sparse.cluster.tolist()))) == 4

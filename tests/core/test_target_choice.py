"""Store In: Auto — texels exactly where faces are larger than the shadow detail cast on them."""

import numpy as np

from prt_addon import target_choice


def _grid(n: int, size: float = 6.0):
    x = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(x, x)
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    tris = []
    for r in range(n):
        for c in range(n):
            a, b, d = r * (n + 1) + c, r * (n + 1) + c + 1, (r + 1) * (n + 1) + c
            tris += [(a, b, d + 1), (a, d + 1, d)]
    return verts, np.array(tris)


def _ball(centre, radius=0.5, n=2000):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    return np.asarray(centre) + radius * d / np.linalg.norm(d, axis=1, keepdims=True)


def test_a_coarse_floor_under_an_object_gets_texels_a_fine_one_vertices():
    ball = _ball((0.3, -0.2, 1.0))  # its lowest point 0.5 above the floor
    coarse = target_choice.choose(*_grid(1), ball)
    assert coarse.texels and abs(coarse.distance - 0.5) < 0.05 and coarse.face > 8.0
    assert "texels" in coarse.reason("'Floor'")
    fine = target_choice.choose(*_grid(40), ball)  # 0.21 m cells (0.3 m diagonals) < 2 × 0.5
    assert not fine.texels and "vertices" in fine.reason("'Floor'")
    # the boundary is the documented rule: faces longer than RESOLVE_FACTOR × the distance
    middle = target_choice.choose(*_grid(6), ball)  # 1 m cells, 1.41 m diagonals > 2 × 0.5
    assert middle.texels == (middle.face > target_choice.RESOLVE_FACTOR * middle.distance) and middle.texels


def test_nothing_else_means_vertices():
    choice = target_choice.choose(*_grid(1), np.zeros((0, 3)))
    assert not choice.texels and "nothing else" in choice.reason("'Floor'")


def test_surface_samples_cover_the_triangles_by_area():
    verts, tris = _grid(3)
    points, tri = target_choice.surface_samples(verts, tris, 1800)
    assert np.all(np.abs(points[:, :2]) <= 3.0 + 1e-9) and np.allclose(points[:, 2], 0.0)
    counts = np.bincount(tri, minlength=len(tris))
    assert counts.min() >= 90 and counts.max() <= 110  # equal areas: ~100 each

"""SH rotation: exactness against rotated functions, orthogonality, composition, stability."""

import numpy as np
import pytest
from quadrature import exact_sphere_quadrature, random_dirs

from prt_addon import rotation, sh


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


R_GENERIC = rz(0.3) @ rx(1.1) @ rz(-0.7)


def test_matches_reprojection_of_rotated_function():
    L = 8
    c = np.random.default_rng(0).normal(size=sh.sh_count(L))
    dirs, w = exact_sphere_quadrature(2 * L + 2)
    f_rotated = sh.eval_sh(dirs @ R_GENERIC, L) @ c  # f(Rᵀ ω)
    reprojected = sh.eval_sh(dirs, L).T @ (f_rotated * w)
    assert np.abs(rotation.rotate_coeffs(c, R_GENERIC) - reprojected).max() <= 1e-10


@pytest.mark.parametrize("L", [1, 5, 20])
def test_orthogonal(L):
    D = rotation.sh_rotation(R_GENERIC, L)
    assert np.abs(D @ D.T - np.eye(sh.sh_count(L))).max() <= 1e-12


def test_composition():
    R1, R2 = R_GENERIC, ry(0.8) @ rx(-2.1)
    D12 = rotation.sh_rotation(R1 @ R2, 6)
    assert np.abs(D12 - rotation.sh_rotation(R1, 6) @ rotation.sh_rotation(R2, 6)).max() <= 1e-12


@pytest.mark.parametrize("eps", [0.0, 1e-7, -1e-7])
def test_near_gimbal_lock(eps):
    R = rz(0.4) @ ry(np.pi / 2 + eps) @ rz(1.3)
    c = np.random.default_rng(1).normal(size=sh.sh_count(4))
    d = random_dirs(300, seed=9)
    expect = sh.eval_sh(d @ R, 4) @ c
    np.testing.assert_allclose(sh.eval_sh(d, 4) @ rotation.rotate_coeffs(c, R), expect, atol=1e-12)


def test_band1_is_the_rotation_itself_in_yzx_order():
    # Band 1 is ∝ (−y, z, −x): D_1 = P R Pᵀ with that signed permutation.
    P = np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0.0]])
    np.testing.assert_allclose(rotation.rotation_blocks(R_GENERIC, 1)[1], P @ R_GENERIC @ P.T,
                               atol=1e-14)


def test_ten_thousand_composed_rotations_do_not_drift():
    step = rotation.sh_rotation(rz(2 * np.pi / 10_000), 4)
    c = np.random.default_rng(2).normal(size=sh.sh_count(4))
    acc = c.copy()
    for _ in range(10_000):
        acc = step @ acc
    assert np.abs(acc - c).max() <= 1e-9  # a full turn


def test_rejects_reflections_and_non_rotations():
    with pytest.raises(ValueError, match="improper"):
        rotation.sh_rotation(np.diag([1.0, 1.0, -1.0]), 2)
    with pytest.raises(ValueError, match="not a rotation"):
        rotation.sh_rotation(2 * np.eye(3), 2)
    with pytest.raises(ValueError):
        rotation.sh_rotation(np.full((3, 3), np.nan), 2)
    slightly_off = R_GENERIC + 1e-9
    fixed = rotation.orthonormalize(slightly_off)
    assert np.abs(fixed @ fixed.T - np.eye(3)).max() < 1e-15


def test_batch_matches_single():
    rng = np.random.default_rng(3)
    Rs = np.stack([rz(a) @ rx(b) for a, b in rng.uniform(-3, 3, size=(50, 2))])
    c = rng.normal(size=(50, sh.sh_count(3)))
    batch = rotation.rotate_batch(c, Rs)
    for v in (0, 17, 49):
        np.testing.assert_allclose(batch[v], rotation.rotate_coeffs(c[v], Rs[v]), atol=1e-13)


def _blobs(dirs):
    """A smooth, not band-limited environment: a sun-like lobe, a broad lobe, a sky gradient."""
    sun = np.array([0.3, -0.5, 0.81])
    sun /= np.linalg.norm(sun)
    broad = np.array([-0.7, 0.2, -0.3])
    broad /= np.linalg.norm(broad)
    return (20 * np.exp(40 * (dirs @ sun - 1)) + 2 * np.exp(3 * (dirs @ broad - 1))
            + 0.5 + 0.3 * dirs[:, 2])[:, None] * np.array([1.0, 0.8, 0.6])


def test_rotate_then_project_equals_project_then_rotate():
    from prt_addon import envmap

    H, W = 256, 512
    d = envmap.equirect_directions(H, W).reshape(-1, 3)
    R = rz(0.7) @ rx(-0.4) @ ry(1.9)
    original = _blobs(d).reshape(H, W, 3)
    mapped = _blobs(d @ R.T).reshape(H, W, 3)  # a POINT Mapping R shows L(R d)
    L = 6
    direct = envmap.project_equirect(mapped, L)
    via_rotation = rotation.rotate_coeffs(envmap.project_equirect(original, L), R.T)
    scale = np.abs(direct).max()
    assert np.abs(direct - via_rotation).max() <= 2e-3 * scale
    # and the projection's own Mapping path agrees
    np.testing.assert_allclose(envmap.project_equirect(original, L, rotation=R), via_rotation, atol=1e-12 * scale)

"""Real SH basis: convention, orthonormality at high degree, zonal cosine, windows."""

import math

import numpy as np
import pytest
from quadrature import exact_sphere_quadrature, random_dirs

from prt_addon import sh


def test_counts_and_index():
    assert [sh.sh_count(L) for L in range(4)] == [1, 4, 9, 16]
    assert sh.sh_index(2, -2) == 4 and sh.sh_index(2, 2) == 8
    assert list(sh.band_of(2)) == [0, 1, 1, 1, 2, 2, 2, 2, 2]
    with pytest.raises(ValueError):
        sh.degree_of_count(10)


def test_matches_google_spherical_harmonics_closed_forms():
    """The hard-coded low-order forms of google/spherical-harmonics (Condon–Shortley phase)."""
    d = random_dirs(200, seed=3)
    x, y, z = d.T
    Y = sh.eval_sh(d, 2)
    expect = np.stack([
        np.full_like(x, 0.282095),
        -0.488603 * y, 0.488603 * z, -0.488603 * x,
        1.092548 * x * y, -1.092548 * y * z, 0.315392 * (3 * z * z - 1),
        -1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=1)
    np.testing.assert_allclose(Y, expect, atol=2e-6)


@pytest.mark.parametrize("L", [4, 30])
def test_orthonormal_under_exact_quadrature(L):
    dirs, w = exact_sphere_quadrature(2 * L)
    Y = sh.eval_sh(dirs, L)
    gram = Y.T @ (Y * w[:, None])
    assert np.abs(gram - np.eye(sh.sh_count(L))).max() < 1e-10


def test_poles_and_axes_are_finite_and_exact():
    axes = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0]], float)
    Y = sh.eval_sh(axes, 20)
    assert np.all(np.isfinite(Y))
    # At the poles only m = 0 survives: Y_l0(±z) = ±^l √((2l+1)/4π).
    for l in range(21):
        k = sh.sh_index(l, 0)
        assert Y[0, k] == pytest.approx(math.sqrt((2 * l + 1) / (4 * math.pi)), rel=1e-12)
        assert Y[1, k] == pytest.approx((-1) ** l * math.sqrt((2 * l + 1) / (4 * math.pi)), rel=1e-12)
        off = [sh.sh_index(l, m) for m in range(-l, l + 1) if m]
        if off:
            assert np.abs(Y[:2, off]).max() < 1e-14


def test_unnormalised_input_is_normalised_and_zero_is_rejected():
    d = random_dirs(50, seed=4)
    np.testing.assert_allclose(sh.eval_sh(d * 7.5, 3), sh.eval_sh(d, 3), atol=1e-14)
    with pytest.raises(ValueError, match="zero-length"):
        sh.eval_sh([[0.0, 0.0, 0.0]], 2)
    with pytest.raises(ValueError):
        sh.eval_sh([[np.nan, 0.0, 1.0]], 2)


def test_clamped_cosine_zonal_is_the_projection_of_max_cos():
    L = 16
    c = sh.clamped_cosine_zonal(L)
    assert c[0] == pytest.approx(math.sqrt(math.pi) / 2, rel=1e-14)
    assert c[1] == pytest.approx(math.sqrt(math.pi / 3), rel=1e-14)
    assert c[2] == pytest.approx(math.sqrt(5 * math.pi) / 8, rel=1e-14)
    assert np.all(c[3::2] == 0)
    # Numerical check: 2π ∫_0^1 t Y_l0(t) dt by Gauss–Legendre on [0, 1] (exact for polynomials).
    t, w = np.polynomial.legendre.leggauss(40)
    t, w = 0.5 * (t + 1), 0.5 * w
    dirs = np.stack([np.sqrt(1 - t * t), np.zeros_like(t), t], axis=1)
    Y = sh.eval_sh(dirs, L)
    numeric = 2 * np.pi * (w * t) @ Y[:, [sh.sh_index(l, 0) for l in range(L + 1)]]
    np.testing.assert_allclose(c, numeric, atol=1e-13)


def test_clamped_cosine_large_degree_no_overflow():
    c = sh.clamped_cosine_zonal(200)
    assert np.all(np.isfinite(c)) and abs(c[200]) < 1e-3


def test_diffuse_transfer_gives_unit_response_to_unit_sky():
    A = sh.diffuse_transfer_zonal(4)
    assert A[0] == pytest.approx(1.0, rel=1e-14)
    assert A[1] == pytest.approx(2.0 / 3.0, rel=1e-14)
    assert A[2] == pytest.approx(0.25, rel=1e-14)


@pytest.mark.parametrize("L", [1, 2, 4, 8, 15])
def test_nonnegative_window_keeps_delta_reconstruction_nonnegative(L):
    # A delta light at +Z reconstructs to Σ_l w_l (2l+1)/(4π) P_l(cos γ).
    gamma = np.linspace(0, np.pi, 4001)
    dirs = np.stack([np.sin(gamma), np.zeros_like(gamma), np.cos(gamma)], axis=1)
    delta = sh.eval_sh([[0, 0, 1.0]], L)[0]
    plain = sh.eval_sh(dirs, L) @ delta
    windowed = sh.eval_sh(dirs, L) @ sh.apply_window(delta, "nonneg")
    assert windowed.min() >= -1e-12
    assert plain.min() < -1e-3  # the unwindowed delta rings negative: the test can fail
    # and the kernel is ∝ ((1+cos γ)/2)^L, as claimed
    expected = ((1 + np.cos(gamma)) / 2) ** L
    np.testing.assert_allclose(windowed / windowed[0], expected, atol=1e-10)


def test_windows_shapes_and_endpoints():
    for kind in ("none", "hann", "lanczos", "nonneg"):
        w = sh.window(6, kind)
        assert w.shape == (7,) and w[0] == pytest.approx(1.0)
        assert np.all(np.diff(w) <= 1e-15)
    with pytest.raises(ValueError):
        sh.window(3, "gauss?")

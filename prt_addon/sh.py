"""Real spherical harmonics of any degree.

Conventions (used by every module of the core):

* Basis: real, orthonormal on the unit sphere (``∫ Y_i Y_j dω = δ_ij``), with the
  Condon–Shortley phase, i.e. the convention of google/spherical-harmonics used by the
  GAMES202 assignment::

      Y_l^m  = √2 · N_l^|m| · P_l^|m|(cos θ) · cos(m φ)      m > 0
      Y_l^0  =      N_l^0   · P_l^0(cos θ)
      Y_l^m  = √2 · N_l^|m| · P_l^|m|(cos θ) · sin(|m| φ)    m < 0

  so ``Y_1^-1 = -√(3/4π)·y``, ``Y_1^0 = √(3/4π)·z``, ``Y_1^1 = -√(3/4π)·x``.
* Frame: θ is measured from +Z, φ = atan2(y, x): Blender world space, Z up.
* Ordering: coefficient index ``k = l(l+1) + m``; degree ``L`` has ``(L+1)²`` coefficients.

The associated Legendre functions are computed with the fully normalised three-term
recurrence (no factorials), and the azimuthal factor as ``Re/Im (x + iy)^m`` so nothing
divides by sin θ; this is stable to at least degree 60 in float64.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "apply_window",
    "azimuthal",
    "band_of",
    "clamped_cosine_zonal",
    "diffuse_transfer_zonal",
    "eval_sh",
    "legendre_q",
    "normalize_dirs",
    "sh_count",
    "sh_index",
    "window",
]


def sh_count(L: int) -> int:
    """Number of coefficients of degree ``L``: ``(L+1)²``."""
    if L < 0:
        raise ValueError(f"SH degree must be >= 0, got {L}")
    return (L + 1) ** 2


def sh_index(l: int, m: int) -> int:
    """Flat index of ``(l, m)``: ``l(l+1) + m``."""
    return l * (l + 1) + m


def degree_of_count(K: int) -> int:
    """Inverse of :func:`sh_count`; raises if ``K`` is not a square."""
    L = math.isqrt(K) - 1
    if (L + 1) ** 2 != K or L < 0:
        raise ValueError(f"{K} is not an SH coefficient count (L+1)²")
    return L


def band_of(L: int) -> np.ndarray:
    """The band ``l`` of every coefficient index, shape ``((L+1)²,)``."""
    return np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1)


def normalize_dirs(dirs) -> np.ndarray:
    """Return ``dirs`` (N,3) as float64 unit vectors.

    Raises ``ValueError`` for zero-length or non-finite directions: a direction that
    cannot be normalised has no defined SH value and must not become NaN silently.
    """
    d = np.asarray(dirs, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"directions must have shape (N, 3), got {d.shape}")
    n = np.sqrt(np.einsum("ij,ij->i", d, d))
    bad = ~np.isfinite(n) | (n < 1e-300)
    if bad.any():
        raise ValueError(f"{int(bad.sum())} direction(s) are zero-length or not finite")
    return d / n[:, None]


def _legendre_coeffs(L: int):
    """Recurrence coefficients a_lm, b_lm of the normalised Legendre recurrence."""
    a = np.zeros((L + 1, L + 1))
    b = np.zeros((L + 1, L + 1))
    for m in range(L + 1):
        for l in range(m + 2, L + 1):
            a[l, m] = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
            b[l, m] = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
    return a, b


def legendre_q(z, L: int) -> dict:
    """Normalised Legendre factors without the ``sin^m θ`` term.

    Returns a dict ``(l, m) -> array`` (m ≥ 0) with
    ``Q_l^m(z) = N_l^m P_l^m(z) / sin^m θ`` (Condon–Shortley phase included), so that
    ``Y_l^{±m} = √2 Q_l^m · Re/Im (x+iy)^m`` and ``Y_l^0 = Q_l^0``.
    """
    z = np.asarray(z, dtype=np.float64)
    a, b = _legendre_coeffs(L)
    q = {}
    qmm = np.full_like(z, 1.0 / math.sqrt(4.0 * math.pi))
    for m in range(L + 1):
        if m > 0:
            qmm = -math.sqrt((2.0 * m + 1.0) / (2.0 * m)) * qmm
        q[(m, m)] = qmm
        if m + 1 <= L:
            q[(m + 1, m)] = math.sqrt(2.0 * m + 3.0) * z * qmm
        for l in range(m + 2, L + 1):
            q[(l, m)] = a[l, m] * (z * q[(l - 1, m)] - b[l, m] * q[(l - 2, m)])
    return q


def azimuthal(x, y, L: int):
    """``C_m = Re (x+iy)^m`` and ``S_m = Im (x+iy)^m`` for m = 0..L (lists of arrays)."""
    c = [np.ones_like(x, dtype=np.float64)]
    s = [np.zeros_like(x, dtype=np.float64)]
    for _ in range(L):
        c_prev, s_prev = c[-1], s[-1]
        c.append(c_prev * x - s_prev * y)
        s.append(c_prev * y + s_prev * x)
    return c, s


def eval_sh(dirs, L: int) -> np.ndarray:
    """Evaluate all real SH up to degree ``L`` at ``dirs`` (N,3).

    Directions are normalised first (zero-length ones raise ``ValueError``).
    Returns float64 ``(N, (L+1)²)`` in the ordering ``k = l(l+1)+m``.
    """
    d = normalize_dirs(dirs)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    # Rows of a (K, N) buffer are contiguous; the (N, K) result is its transpose.
    out = np.empty((sh_count(L), d.shape[0]), dtype=np.float64)
    q = legendre_q(z, L)
    c, s = azimuthal(x, y, L)
    root2 = math.sqrt(2.0)
    for l in range(L + 1):
        base = l * (l + 1)
        out[base] = q[(l, 0)]
        for m in range(1, l + 1):
            f = root2 * q[(l, m)]
            np.multiply(f, c[m], out=out[base + m])
            np.multiply(f, s[m], out=out[base - m])
    return out.T


def _log_abs_int_t_pl(l: int) -> float:
    """log |∫_0^1 t P_l(t) dt| for even l ≥ 2 (lgamma form, no overflow)."""
    return (math.lgamma(l - 1) - l * math.log(2.0)
            - math.lgamma(l // 2) - math.lgamma(l // 2 + 2))


def clamped_cosine_zonal(L: int) -> np.ndarray:
    """Zonal SH coefficients ``c_l`` of ``max(cos θ, 0)`` about +Z, shape (L+1,).

    ``c_l = 2π N_l^0 ∫_0^1 t P_l(t) dt`` with ``∫_0^1 t P_l = 1/2, 1/3`` for l = 0, 1,
    0 for odd l > 1, and ``(-1)^{l/2+1} (l-2)! / (2^l (l/2-1)! (l/2+1)!)`` for even
    l ≥ 2. So ``c_0 = √π/2``, ``c_1 = √(π/3)``, ``c_2 = √(5π)/8``.
    """
    c = np.zeros(L + 1)
    for l in range(L + 1):
        norm = math.sqrt((2 * l + 1) / (4 * math.pi))
        if l == 0:
            integral = 0.5
        elif l == 1:
            integral = 1.0 / 3.0
        elif l % 2:
            integral = 0.0
        else:
            sign = 1.0 if (l // 2 + 1) % 2 == 0 else -1.0
            integral = sign * math.exp(_log_abs_int_t_pl(l))
        c[l] = 2.0 * math.pi * norm * integral
    return c


def diffuse_transfer_zonal(L: int) -> np.ndarray:
    """Per-band factor ``A_l`` of the unshadowed diffuse transfer, shape (L+1,).

    By Funk–Hecke, ``(1/π) ∫ max(n·ω, 0) Y_lm(ω) dω = A_l · Y_lm(n)`` with
    ``A_l = √(4π/(2l+1)) · c_l / π``. ``A_0 = 1`` so a uniform sky of radiance 1
    shades an unoccluded vertex to exactly 1 (times albedo).
    """
    l = np.arange(L + 1)
    return np.sqrt(4.0 * np.pi / (2 * l + 1)) * clamped_cosine_zonal(L) / np.pi


def window(L: int, kind: str = "none") -> np.ndarray:
    """De-ringing window ``w_l`` for bands 0..L, shape (L+1,).

    * ``"none"``: all ones.
    * ``"hann"``: ``(1 + cos(π l/(L+1)))/2``.
    * ``"lanczos"``: ``sinc(l/(L+1))`` (σ-factors).
    * ``"nonneg"``: ``L!(L+1)! / ((L-l)!(L+l+1)!)``; the reconstruction of any non-negative
      function (a delta light included) stays ≥ 0: its kernel is ∝ ((1+cos γ)/2)^L.
    """
    l = np.arange(L + 1, dtype=np.float64)
    if kind == "none":
        return np.ones(L + 1)
    if kind == "hann":
        return 0.5 * (1.0 + np.cos(np.pi * l / (L + 1)))
    if kind == "lanczos":
        return np.sinc(l / (L + 1))
    if kind == "nonneg":
        lg = math.lgamma
        return np.array([math.exp(lg(L + 1) + lg(L + 2) - lg(L - k + 1) - lg(L + k + 2))
                         for k in range(L + 1)])
    raise ValueError(f"unknown window {kind!r}; use none, hann, lanczos or nonneg")


def apply_window(coeffs, kind: str = "none") -> np.ndarray:
    """Multiply SH coefficients (K, ...) band-wise by :func:`window`."""
    c = np.asarray(coeffs, dtype=np.float64)
    L = degree_of_count(c.shape[0])
    w = window(L, kind)[band_of(L)]
    return c * w.reshape((-1,) + (1,) * (c.ndim - 1))


def fit_coeffs(coeffs, K: int, dtype=np.float64) -> np.ndarray:
    """The first ``K`` coefficients of ``coeffs`` (K', C): cut, or zero-padded when there are
    fewer (the missing bands carry nothing) — how every display takes a light to a bake's layout."""
    c = np.asarray(coeffs)
    out = np.zeros((K,) + c.shape[1:], dtype)
    n = min(K, c.shape[0])
    out[:n] = c[:n]
    return out

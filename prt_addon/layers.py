"""How much a glossy material reflects toward the eye: Fresnel, multiscatter energy and layering.

A material slot's *finish* is two GGX layers of one roughness over a diffuse base, as Blender's
Principled BSDF builds it (Cycles 4.x; measured against Cycles' white furnace within 3.5%):

* a **conductor** of normal-incidence reflectance ``conductor_f0`` (RGB; Schlick's Fresnel, which
  is Principled's F82-tint model at its default white tint) weighted by ``conductor_tint`` (RGB;
  Principled: ``metallic`` in every channel, so its colour is the base colour's F0);
  a Glossy BSDF is a conductor of F0 = 1 (no Fresnel) tinted by its colour;
* a **dielectric** coat weighted by ``dielectric_weight`` (Principled: ``1 − metallic``) of
  normal-incidence reflectance ``dielectric_f0`` (real Fresnel at the IOR that gives it); the
  diffuse base under it is weighted by ``dielectric_weight · (1 − A_d(x))``.

Each layer's directional albedo at ``x = n·v`` is its single-scattering albedo with Fresnel,
``E_F(x) = ∫ f_ss F cos``, times Cycles' multiscatter energy compensation (Turquin 2019, with the
Kulla–Conty coloured multi-bounce term): ``A(x) = E_F(x) (1 + F_ms (1 − E(x)) / E(x))``, ``E`` the
white single-scattering albedo, ``F_ms = F̄ E / (1 − F̄ (1 − E))``, ``F̄`` the Fresnel's
hemispherical average. The lobe's *shape* is :mod:`.view_lobes`' (normalised, white): the
glossy radiance is ``W(x) · lobe radiance`` with ``W = tint · A_conductor + dielectric_weight ·
A_d``, the diffuse part ``D(x) · (stored diffuse)`` with ``D = 1 − A_d`` — both polynomials in
``x`` (:data:`.view_lobes.TERMS` coefficients, power basis) that every reconstruction shares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import lobes, view_lobes


@dataclass(frozen=True)
class Finish:
    roughness: float
    conductor_tint: tuple = (0.0, 0.0, 0.0)
    conductor_f0: tuple = (1.0, 1.0, 1.0)
    dielectric_weight: float = 1.0
    dielectric_f0: float = 0.04

    @property
    def normal_weight(self) -> tuple:
        """The glossy weight (RGB) at normal incidence, Fresnel's F0 of each layer: what plans state."""
        return tuple(t * f + self.dielectric_weight * self.dielectric_f0
                     for t, f in zip(self.conductor_tint, self.conductor_f0))


def principled(roughness: float, metallic: float, base, dielectric_f0: float) -> Finish:
    m = min(max(float(metallic), 0.0), 1.0)
    return Finish(float(roughness), (m, m, m), tuple(float(b) for b in base), 1.0 - m, float(dielectric_f0))


def glossy_bsdf(roughness: float, color) -> Finish:
    return Finish(float(roughness), tuple(float(c) for c in color), (1.0, 1.0, 1.0), 0.0, 0.0)


def dielectric_fresnel(cos_h, f0: float) -> np.ndarray:
    """Unpolarised Fresnel reflectance from outside of the IOR whose normal-incidence value is ``f0``."""
    if f0 <= 0.0:
        return np.zeros_like(np.asarray(cos_h, np.float64))
    root = math.sqrt(min(f0, 0.999))
    eta = (1.0 + root) / (1.0 - root)
    c = np.clip(np.asarray(cos_h, np.float64), 0.0, 1.0)
    g = np.sqrt(eta * eta - 1.0 + c * c)
    a = (g - c) / (g + c)
    b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return 0.5 * a * a * (1.0 + b * b)


def _hemispherical_average(fresnel) -> float:
    c, w = np.polynomial.legendre.leggauss(64)
    c, w = 0.5 * (c + 1.0), 0.5 * w
    return float(2.0 * np.sum(fresnel(c) * c * w))


@lru_cache(maxsize=256)
def _moments(roughness: float, f0_dielectric: float) -> tuple:
    """Per Chebyshev node x: E(x), ∫ f_ss (1 − v·h)⁵ cos, ∫ f_ss F_d(v·h) cos."""
    alpha = max(roughness, lobes.MIN_ROUGHNESS) ** 2
    grid, _ = view_lobes._hemisphere_grid()  # noqa: SLF001 — the one quadrature of the lobes
    rows = []
    for x in view_lobes.fit_nodes():
        v = view_lobes.local_view(x)
        f = view_lobes.lobe_on_grid(float(x), alpha)
        h = grid + v
        cos_h = np.clip((h / np.linalg.norm(h, axis=1, keepdims=True)) @ v, 0.0, 1.0)
        rows.append((f.sum(), f @ (1.0 - cos_h) ** 5, f @ dielectric_fresnel(cos_h, f0_dielectric)))
    return tuple(map(tuple, np.array(rows).T))


def _compensated(E_F, E, mean_fresnel) -> np.ndarray:
    F_ms = mean_fresnel * E / (1.0 - mean_fresnel * (1.0 - E))
    return E_F * (1.0 + F_ms * (1.0 - E) / E)


def albedos(finish: Finish) -> tuple:
    """``(W (X, 3), A_d (X,))`` at :func:`.view_lobes.fit_nodes`: the glossy weight and the
    dielectric layer's albedo."""
    E, E5, E_d = map(np.asarray, _moments(round(float(finish.roughness), 6), round(float(finish.dielectric_f0), 6)))
    f0 = np.asarray(finish.conductor_f0, np.float64)
    mean_conductor = f0 + (1.0 - f0) / 21.0  # 2∫(1 − μ)⁵ μ dμ = 1/21
    A_c = _compensated(f0[None] * E[:, None] + (1.0 - f0[None]) * E5[:, None], E[:, None], mean_conductor[None])
    mean_d = _hemispherical_average(lambda c: dielectric_fresnel(c, finish.dielectric_f0))
    A_d = _compensated(E_d, E, mean_d) if finish.dielectric_f0 > 0.0 else np.zeros_like(E)
    W = np.asarray(finish.conductor_tint, np.float64)[None] * A_c + finish.dielectric_weight * A_d[:, None]
    return W, A_d


@lru_cache(maxsize=256)
def _polynomials(finish: Finish) -> tuple:
    W, A_d = albedos(finish)
    x = view_lobes.fit_nodes()
    fit = np.polynomial.polynomial.polyfit(x, np.column_stack([W, 1.0 - A_d]), view_lobes.TERMS - 1)
    return fit[:, :3].T.copy(), fit[:, 3].copy()


def polynomials(finish: Finish) -> tuple:
    """``(glossy weight (3, TERMS), diffuse layer (TERMS,))``, power basis in ``x = n·v``."""
    return _polynomials(finish)


def evaluate(coeffs, x) -> np.ndarray:
    """Power-basis polynomial(s) ``coeffs`` (..., TERMS) at ``x`` (N,) clamped to [0, 1] → (N, ...)."""
    x = np.clip(np.atleast_1d(np.asarray(x, np.float64)), 0.0, 1.0)
    powers = x[:, None] ** np.arange(view_lobes.TERMS)[None]
    return np.einsum("nt,...t->n...", powers, np.asarray(coeffs, np.float64))


@dataclass(frozen=True)
class Terms:
    """Everything a display shades one material slot with at degree L: the lobe axes' fractions
    (A,), band weights (A, L+1, TERMS) (A = :func:`.view_lobes.axis_count`), glossy weight (3,
    TERMS) and diffuse layer (TERMS,)."""

    fractions: np.ndarray
    bands: np.ndarray
    weight: np.ndarray
    layer: np.ndarray


def terms(finish: Finish, L: int) -> Terms:
    lobe = view_lobes.fit(finish.roughness, L)
    weight, layer = polynomials(finish)
    return Terms(lobe.fractions, lobe.weights, weight, layer)

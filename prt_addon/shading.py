"""CPU reference of the PRT shading; the GLSL and the node group compute the same thing.

``shade(T, light)``: mono transport (V, K) → ``albedo · Σ_k L_k T_k``; RGB transport
(V, K, 3) → ``Σ_k L_k T_k`` per channel (albedo is already inside). ``light`` is (K, 3)
linear RGB radiance coefficients (:mod:`.envmap`). Output (V, 3) float64, times ``exposure``.
"""

from __future__ import annotations

import numpy as np


def shade(T, light, albedo=None, exposure: float = 1.0) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    light = np.asarray(light, dtype=np.float64)
    K = T.shape[1]
    if light.shape[0] < K:
        raise ValueError(f"light has {light.shape[0]} coefficients, transport needs {K}")
    light = light[:K]
    if T.ndim == 2:
        out = T @ light
        if albedo is not None:
            out = out * np.broadcast_to(np.asarray(albedo, np.float64), out.shape)
    elif T.ndim == 3:
        out = np.einsum("vkc,kc->vc", T, light)
    else:
        raise ValueError(f"transport must be (V, K) or (V, K, 3), got {T.shape}")
    return out * exposure

"""The one attribute packing layout, shared by the bake, the GLSL, the node group and the CPU.

A vertex's transport is flattened to a stream of floats — mono: ``T[k]`` for k = 0..K−1;
RGB: ``T[k, c]`` in the order k-major, then channel (r, g, b) — and that stream is cut into
consecutive groups of 4 stored as point-domain ``FLOAT_COLOR`` attributes named
``_prt_0, _prt_1, …`` (the last group zero-padded). Float ``i`` of the stream is component
``i % 4`` of attribute ``_prt_{i // 4}``. The leading underscore makes Blender's glTF
exporter keep them as custom attributes.

Examples: degree 2 mono = 9 floats = 3 attributes; degree 2 RGB = 27 floats = 7
attributes; degree 3 RGB = 48 floats = 12 attributes.

Glossy bakes add their transfer matrices (:mod:`.glossy`: the upper triangle, P = K(K+1)/2
floats) as a second stream cut the same way into ``_prt_m0, _prt_m1, …`` (degree 2: 12,
degree 3: 34); a glossy bake with bounced light (:mod:`.glossy_bounce`) stores its diffuse stream
RGB and its full matrices per channel, 3K² floats (degree 2: 61 attributes, degree 3: 192).
The glossy *display* stream — the per-vertex incident radiance ``M·L`` the light handler writes
for the renders — is an RGB stream (K × 3) named ``_prt_l0, _prt_l1, …``.
"""

from __future__ import annotations

import math

import numpy as np

PREFIX = "_prt_"
GROUP = 4
LAYOUT = "float4-stream-v2"  # v2: names with a leading underscore


def float_count(K: int, rgb: bool) -> int:
    return K * (3 if rgb else 1)


def attribute_count(K: int, rgb: bool) -> int:
    return math.ceil(float_count(K, rgb) / GROUP)


def attribute_names(K: int, rgb: bool) -> list:
    return [f"{PREFIX}{i}" for i in range(attribute_count(K, rgb))]


MATRIX_PREFIX = PREFIX + "m"
INCIDENT_PREFIX = PREFIX + "l"


def matrix_float_count(K: int, rgb: bool = False) -> int:
    """Floats per row of a glossy bake's matrices: the upper triangle P = K(K+1)/2, or for a bake
    with bounced light (``rgb``) the full matrix per channel, 3K² (:mod:`.glossy_bounce`)."""
    return 3 * K * K if rgb else K * (K + 1) // 2


def matrix_attribute_names(K: int, rgb: bool = False) -> list:
    """The glossy transfer matrices' attributes: :func:`matrix_float_count` floats in groups of 4."""
    return [f"{MATRIX_PREFIX}{i}" for i in range(math.ceil(matrix_float_count(K, rgb) / GROUP))]


def compressed_attribute_names(basis: int) -> list:
    """A compressed glossy bake's matrix stream (:mod:`.cpca`): per row its cluster's index (a
    whole number, exact in float32) then its ``basis`` weights, in groups of 4 as ``_prt_m0 …``."""
    return [f"{MATRIX_PREFIX}{i}" for i in range(math.ceil((basis + 1) / GROUP))]


def display_float_count(K: int) -> int:
    """Floats a row (a vertex, a corner or a texel) of the glossy display stream: ``M·L`` (K × 3,
    RGB layout) then ``T·L`` (3)."""
    return 3 * K + 3


def incident_attribute_names(K: int) -> list:
    """The glossy display's attributes: the incident radiance ``M·L`` (K × 3, RGB stream)."""
    return [f"{INCIDENT_PREFIX}{i}" for i in range(attribute_count(K, True))]


def float_index(k: int, channel: int, rgb: bool) -> int:
    """Position in the float stream of coefficient ``k`` (and ``channel`` if RGB): the layout."""
    return k * 3 + channel if rgb else k


def stream_index(k: int, channel: int, rgb: bool) -> tuple:
    """(attribute index, component) holding coefficient ``k`` (and ``channel`` if RGB)."""
    i = float_index(k, channel, rgb)
    return i // GROUP, i % GROUP


def pack(T: np.ndarray) -> np.ndarray:
    """Transport (V, K) or (V, K, 3) → (n_attributes, V, 4) float32."""
    T = np.asarray(T, dtype=np.float32)
    V = T.shape[0]
    flat = T.reshape(V, -1)
    n = math.ceil(flat.shape[1] / GROUP)
    padded = np.zeros((V, n * GROUP), np.float32)
    padded[:, :flat.shape[1]] = flat
    return np.ascontiguousarray(padded.reshape(V, n, GROUP).transpose(1, 0, 2))


def unpack(groups: np.ndarray, K: int, rgb: bool) -> np.ndarray:
    """Inverse of :func:`pack`: (n_attributes, V, 4) → (V, K) or (V, K, 3) float32."""
    g = np.asarray(groups, dtype=np.float32)
    V = g.shape[1]
    flat = g.transpose(1, 0, 2).reshape(V, -1)[:, :float_count(K, rgb)]
    return flat.reshape(V, K, 3) if rgb else flat.reshape(V, K)

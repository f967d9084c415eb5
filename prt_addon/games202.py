"""The GAMES202 PRT assignment's text formats, so its WebGL viewer shows our bakes.

* ``light.txt``: ``(L+1)²`` lines, one coefficient each, ``r g b``.
* ``transport.txt``: a first line with the row count, then one row of ``K`` floats per
  triangle corner (the unwelded vertex order of the exported ``mesh.obj``).

Frame: the assignment works in a Y-up (OpenGL) frame. A Blender direction ``(x, y, z)`` is
GL ``(x, z, −y)`` — the rotation ``M`` below, the inverse of the cube-map mapping in
:mod:`.envmap` — so exported coefficients are ``D(M) c`` and imported ones ``D(Mᵀ) c``.
Shading ``Σ L_k T_k`` is unchanged by a common rotation.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import rotation

BLENDER_TO_GL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


class FormatError(ValueError):
    """A GAMES202 file that does not follow the format; the message names file and line."""


def to_gl(coeffs) -> np.ndarray:
    return rotation.rotate_coeffs(coeffs, BLENDER_TO_GL)


def from_gl(coeffs) -> np.ndarray:
    return rotation.rotate_coeffs(coeffs, BLENDER_TO_GL.T)


def write_light(path, light_blender) -> None:
    c = to_gl(np.asarray(light_blender, np.float64))
    Path(path).write_text("".join(f"{r:.9g} {g:.9g} {b:.9g}\n" for r, g, b in c))


def _rows(path, what):
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{what} {path.name}: cannot read ({exc})") from None
    return [ln for ln in text.splitlines() if ln.strip()], path.name


def _floats(line, name, number, count=None):
    try:
        values = [float(v) for v in line.split()]
    except ValueError:
        raise FormatError(f"{name} line {number}: not numbers: {line[:60]!r}") from None
    if count is not None and len(values) != count:
        raise FormatError(f"{name} line {number}: expected {count} numbers, found {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise FormatError(f"{name} line {number}: NaN or infinite value")
    return values


def read_light(path) -> np.ndarray:
    """``light.txt`` → Blender-frame coefficients (K, 3); raises :class:`FormatError`."""
    lines, name = _rows(path, "light file")
    if not lines:
        raise FormatError(f"{name}: empty")
    K = len(lines)
    if math.isqrt(K) ** 2 != K:
        raise FormatError(f"{name}: {K} rows is not an SH coefficient count (L+1)²")
    c = np.array([_floats(ln, name, i + 1, 3) for i, ln in enumerate(lines)])
    return from_gl(c)


def write_transport(path, transport_per_corner_blender) -> None:
    """``transport`` (N corners, K) in Blender's frame → ``transport.txt`` (GL frame)."""
    T = np.asarray(transport_per_corner_blender, np.float64)
    T_gl = rotation.rotate_coeffs(T.T, BLENDER_TO_GL).T
    with open(path, "w") as f:
        f.write(f"{T_gl.shape[0]}\n")
        for row in T_gl:
            f.write(" ".join(f"{v:.9g}" for v in row) + "\n")


def read_transport(path) -> np.ndarray:
    """``transport.txt`` → Blender-frame transport (N, K); raises :class:`FormatError`."""
    lines, name = _rows(path, "transport file")
    if not lines:
        raise FormatError(f"{name}: empty")
    try:
        n = int(lines[0].strip())
    except ValueError:
        raise FormatError(f"{name} line 1: expected the row count, found {lines[0][:40]!r}") from None
    if n != len(lines) - 1:
        raise FormatError(f"{name}: header says {n} rows, the file has {len(lines) - 1}")
    if n == 0:
        return np.zeros((0, 1))
    first = _floats(lines[1], name, 2)
    K = len(first)
    if math.isqrt(K) ** 2 != K:
        raise FormatError(f"{name} line 2: {K} values is not an SH coefficient count (L+1)²")
    T_gl = np.array([first] + [_floats(ln, name, i + 3, K) for i, ln in enumerate(lines[2:])])
    return rotation.rotate_coeffs(T_gl.T, BLENDER_TO_GL.T).T


def mono_transport(T: np.ndarray) -> np.ndarray:
    """GAMES202 stores one transport per vertex: RGB transport becomes its channel mean."""
    T = np.asarray(T, np.float64)
    return T.mean(axis=2) if T.ndim == 3 else T


def corners(verts, tris, per_vertex):
    """Unweld to triangle corners: positions (3T, 3) and values (3T, …) in corner order."""
    flat = np.asarray(tris).reshape(-1)
    return np.asarray(verts)[flat], np.asarray(per_vertex)[flat]


def write_obj(path, positions_blender) -> None:
    """An unwelded triangle OBJ (GL frame), one face per three consecutive corners."""
    p = np.asarray(positions_blender, np.float64) @ BLENDER_TO_GL.T
    with open(path, "w") as f:
        f.write("# PRT Bake export: corners in transport.txt order, Y up\n")
        for x, y, z in p:
            f.write(f"v {x:.9g} {y:.9g} {z:.9g}\n")
        for i in range(0, len(p), 3):
            f.write(f"f {i + 1} {i + 2} {i + 3}\n")


"""The GAMES202 PRT assignment's text formats, read and written as its precompute and viewer do.

* ``light.txt``: ``(L+1)²`` lines, one coefficient each, ``r g b``.
* ``transport.txt``: a first line with the mesh's **vertex count** (the assignment's viewer
  ignores it), then one row of ``K`` floats per **triangle corner**, in the order of the
  faces of ``mesh.obj``. Files whose first line is the row count (PRT Bake 0.1) read too.
* ``mesh.obj``: shared vertices ``v``, normals ``vn``, triangles ``f a//na b//nb c//nc``; the
  corners of face ``f`` are transport rows ``3f, 3f+1, 3f+2``.

Normalisation: the assignment's transport omits the ``1/π`` of the cosine-weighted
irradiance, so it is exactly ``π ×`` ours (:data:`ASSIGNMENT_SCALE`). Files are read and
written in the assignment's normalisation by default (``normalisation="games202"``), so a
bake moves between the two tools with no visible change; ``"prt_bake"`` keeps ours.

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
from .settings import MAX_BAKE_DEGREE

BLENDER_TO_GL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
ASSIGNMENT_SCALE = math.pi  # the assignment's transport = π × PRT Bake's
NORMALISATIONS = {"games202": ASSIGNMENT_SCALE, "prt_bake": 1.0}


def _scale(normalisation: str) -> float:
    if normalisation not in NORMALISATIONS:
        raise ValueError(f"normalisation must be one of {', '.join(NORMALISATIONS)}, got {normalisation!r}")
    return NORMALISATIONS[normalisation]


class FormatError(ValueError):
    """A GAMES202 file that does not follow the format; the message names file and line."""


def to_gl(coeffs) -> np.ndarray:
    return rotation.rotate_coeffs(coeffs, BLENDER_TO_GL)


def from_gl(coeffs) -> np.ndarray:
    return rotation.rotate_coeffs(coeffs, BLENDER_TO_GL.T)


def write_light(path, light_blender) -> None:
    c = to_gl(np.asarray(light_blender, np.float64))
    Path(path).write_text("".join(f"{r:.9g} {g:.9g} {b:.9g}\n" for r, g, b in c))


MAX_LIGHT_DEGREE = 12  # the largest environment degree the add-on projects (scene.prt.degree's maximum)
MAX_TRANSPORT_DEGREE = MAX_BAKE_DEGREE
FLOAT32_MAX = float(np.finfo(np.float32).max)


def _rows(path, what, max_rows=None):
    """The non-empty lines of a text file, read as a stream: a file with more than ``max_rows``
    of them is refused once that many are read, not after reading it whole."""
    path = Path(path)
    lines = []
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.strip():
                    lines.append(line)
                    if max_rows is not None and len(lines) > max_rows:
                        raise FormatError(f"{what} {path.name}: more than {max_rows - 1:,} rows, more than the "
                                          "mesh or the add-on can hold")
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"{what} {path.name}: cannot read ({exc})") from None
    return lines, path.name


def _floats(line, name, number, count=None):
    try:
        values = [float(v) for v in line.split()]
    except ValueError:
        raise FormatError(f"{name} line {number}: not numbers: {line[:60]!r}") from None
    if count is not None and len(values) != count:
        raise FormatError(f"{name} line {number}: expected {count} numbers, found {len(values)}")
    if not all(math.isfinite(v) and abs(v) <= FLOAT32_MAX for v in values):
        raise FormatError(f"{name} line {number}: a NaN, infinite or out-of-range value (beyond float32)")
    return values


def read_light(path) -> np.ndarray:
    """``light.txt`` → Blender-frame coefficients (K, 3); raises :class:`FormatError`."""
    lines, name = _rows(path, "light file", max_rows=(MAX_LIGHT_DEGREE + 1) ** 2)
    if not lines:
        raise FormatError(f"{name}: empty")
    K = len(lines)
    if math.isqrt(K) ** 2 != K:
        raise FormatError(f"{name}: {K} rows is not an SH coefficient count (L+1)²")
    c = np.array([_floats(ln, name, i + 1, 3) for i, ln in enumerate(lines)])
    return from_gl(c)


def write_transport(path, transport_per_corner_blender, vertex_count: int | None = None,
                    normalisation: str = "games202") -> None:
    """``transport`` (N corners, K) in Blender's frame and PRT Bake's normalisation →
    ``transport.txt`` (GL frame, the chosen normalisation; header: ``vertex_count``, else N)."""
    T = np.asarray(transport_per_corner_blender, np.float64) * _scale(normalisation)
    T_gl = rotation.rotate_coeffs(T.T, BLENDER_TO_GL).T
    with open(path, "w") as f:
        f.write(f"{T_gl.shape[0] if vertex_count is None else vertex_count}\n")
        for row in T_gl.tolist():  # repr: the shortest text that reads back as the same float64
            f.write(" ".join(map(repr, row)) + "\n")


def read_transport_file(path, normalisation: str = "games202", max_rows: int | None = None):
    """``transport.txt`` → ``(T, header)``: Blender-frame transport per row (N, K) in PRT Bake's
    normalisation, and the first line (the assignment's vertex count, or the row count).
    ``max_rows``: the most rows the target can take (the file is refused once it has more)."""
    scale = _scale(normalisation)
    lines, name = _rows(path, "transport file", None if max_rows is None else max_rows + 1)
    if not lines:
        raise FormatError(f"{name}: empty")
    try:
        n = int(lines[0].strip())
    except ValueError:
        raise FormatError(f"{name} line 1: expected the vertex or row count, found {lines[0][:40]!r}") from None
    rows = len(lines) - 1
    if n > rows or n < 0:
        raise FormatError(f"{name}: header says {n} rows, the file has {rows}")
    if rows == 0:
        return np.zeros((0, 1)), n
    first = _floats(lines[1], name, 2)
    K = len(first)
    if math.isqrt(K) ** 2 != K:
        raise FormatError(f"{name} line 2: {K} values is not an SH coefficient count (L+1)²")
    if K > (MAX_TRANSPORT_DEGREE + 1) ** 2:
        raise FormatError(f"{name} line 2: degree {math.isqrt(K) - 1}, above the largest bake degree "
                          f"{MAX_TRANSPORT_DEGREE}")
    T_gl = np.array([first] + [_floats(ln, name, i + 3, K) for i, ln in enumerate(lines[2:])])
    return rotation.rotate_coeffs(T_gl.T, BLENDER_TO_GL.T).T / scale, n


def read_transport(path, normalisation: str = "games202") -> np.ndarray:
    """``transport.txt`` → Blender-frame transport (N, K); raises :class:`FormatError`."""
    return read_transport_file(path, normalisation)[0]


def to_vertices(per_corner, faces, vertex_count: int):
    """Per-corner rows (3F, K) of triangles ``faces`` (F, 3) → per-vertex means (V, K) and the
    largest difference between a vertex's corners and their mean (what averaging hid)."""
    T = np.asarray(per_corner, np.float64)
    corner_vertex = np.asarray(faces, np.int64).reshape(-1)
    if corner_vertex.size != T.shape[0]:
        raise FormatError(f"{T.shape[0]} transport rows for {corner_vertex.size} triangle corners")
    if corner_vertex.size and (corner_vertex.min() < 0 or corner_vertex.max() >= vertex_count):
        raise FormatError("a face names a vertex the mesh does not have")
    count = np.bincount(corner_vertex, minlength=vertex_count).astype(np.float64)
    total = np.zeros((vertex_count, T.shape[1]))
    np.add.at(total, corner_vertex, T)
    mean = np.divide(total, count[:, None], out=np.zeros_like(total), where=count[:, None] > 0)
    spread = float(np.abs(T - mean[corner_vertex]).max()) if T.size else 0.0
    return mean, spread


def mono_transport(T: np.ndarray) -> np.ndarray:
    """GAMES202 stores one transport per vertex: RGB transport becomes its channel mean."""
    T = np.asarray(T, np.float64)
    return T.mean(axis=2) if T.ndim == 3 else T


def corners(verts, tris, per_vertex):
    """Unweld to triangle corners: positions (3T, 3) and values (3T, …) in corner order."""
    flat = np.asarray(tris).reshape(-1)
    return np.asarray(verts)[flat], np.asarray(per_vertex)[flat]


def write_obj(path, verts_blender, tris, normals_blender, corner_normals: bool = False) -> None:
    """``mesh.obj`` (GL frame) as the assignment's precompute reads it: one ``v`` per vertex,
    ``vn`` normals — per vertex, or per triangle corner (``corner_normals``: ``normals`` is then
    (3T, 3) in corner order) — and faces whose corners follow the transport rows."""
    v = np.asarray(verts_blender, np.float64) @ BLENDER_TO_GL.T
    n = np.asarray(normals_blender, np.float64) @ BLENDER_TO_GL.T
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    normal_index = np.arange(3 * len(tris)).reshape(-1, 3) if corner_normals else tris
    with open(path, "w") as f:
        f.write("# PRT Bake export, Y up: face corners in transport.txt row order\n")
        f.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in v)
        f.writelines(f"vn {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in n)
        for (a, b, c), (na, nb, nc) in zip(tris + 1, normal_index + 1):
            f.write(f"f {a}//{na} {b}//{nb} {c}//{nc}\n")


def read_obj(path):
    """A triangle ``mesh.obj`` → ``(verts (V, 3) Blender frame, faces (F, 3) 0-based)``."""
    lines, name = _rows(path, "mesh file")
    verts, faces = [], []
    for number, line in enumerate(lines, 1):
        parts = line.split()
        if parts[0] == "v":
            verts.append(_floats(" ".join(parts[1:4]), name, number, 3))
        elif parts[0] == "f":
            if len(parts) != 4:
                raise FormatError(f"{name} line {number}: only triangles are supported")
            try:
                faces.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
            except ValueError:
                raise FormatError(f"{name} line {number}: bad face {line[:60]!r}") from None
    return np.asarray(verts).reshape(-1, 3) @ BLENDER_TO_GL, np.asarray(faces, np.int64).reshape(-1, 3)

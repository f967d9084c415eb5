"""Is a bake still true to the scene? What it depended on, recorded and compared.

At bake time each receiver records (``BakeMeta.depends``) its world matrix, a digest of its
evaluated object-space positions (deformers and edits change it) and, for every object that
could shadow it (occluders, instancers, the other receivers), a digest of that object's
matrix and evaluated positions. :func:`stale_reasons` compares them with the
scene now; the panel and the batch script show the result ("bake is out of date: …").
"""

from __future__ import annotations

import zlib

import numpy as np

MATRIX_TOLERANCE = 1e-6  # float32 round-off of a re-read matrix_world, not a real move


def _positions(obj_eval) -> np.ndarray:
    me = obj_eval.data
    if me is None or not hasattr(me, "vertices"):
        return np.zeros((0, 3), np.float32)
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    return co


def geometry_digest(obj_eval) -> str:
    """CRC-32 of the evaluated object-space vertex positions (and their count)."""
    co = _positions(obj_eval)
    return f"{co.size // 3}:{zlib.crc32(co.tobytes()):08x}"


def matrix_list(obj) -> list:
    return [float(v) for row in obj.matrix_world for v in row]


def object_digest(obj, depsgraph) -> str:
    """One digest of an object's world matrix and evaluated geometry."""
    crc = zlib.crc32(np.asarray(matrix_list(obj), np.float32).tobytes())
    if obj.type == "MESH":
        crc = zlib.crc32(_positions(obj.evaluated_get(depsgraph)).tobytes(), crc)
    return f"{crc:08x}"


def stale_reasons(obj, depends: dict, depsgraph, objects_by_name) -> list:
    """What changed since the bake (empty: up to date, or nothing was recorded)."""
    if not depends:
        return []
    reasons = []
    if np.max(np.abs(np.subtract(matrix_list(obj), depends["matrix"]))) > MATRIX_TOLERANCE:
        reasons.append("moved, rotated or scaled")
    if geometry_digest(obj.evaluated_get(depsgraph)) != depends["geometry"]:
        reasons.append("its geometry changed (edit, modifier or deformation)")
    for name, digest in zip(depends.get("casting_names", []), depends.get("casting_digests", [])):
        if name == obj.name_full:
            continue
        other = objects_by_name.get(name)
        if other is None or object_digest(other, depsgraph) != digest:
            reasons.append("an object that shadows it moved or changed")
            break
    return reasons

"""Is a bake still true to the scene? What it depended on, recorded and compared.

At bake time each receiver records (``BakeMeta.depends``) its world matrix, a digest of its
evaluated object-space positions (deformers and edits change it) and, for every object that
could shadow it (occluders, instancers, the other receivers), a digest of that object's
matrix and evaluated positions. :func:`stale_reasons` compares them with the
scene now; the panel and the batch script show the result ("bake is out of date: …").
"""

from __future__ import annotations

import zlib
from collections import Counter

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


WORLD_TOLERANCE = 1e-5  # of the object's size: float32 round-off of re-expressed coordinates, not a change


def world_moments(obj, depsgraph) -> list:
    """The evaluated geometry's world-space count, mean, covariance (upper triangle) and box:
    what the bake saw, whatever matrix and object-space coordinates express it."""
    co = _positions(obj.evaluated_get(depsgraph)).reshape(-1, 3).astype(np.float64)
    if co.shape[0] == 0:
        return [0.0]
    m = np.array(obj.matrix_world, np.float64)
    p = co @ m[:3, :3].T + m[:3, 3]
    c = np.cov(p.T, bias=True) if p.shape[0] > 1 else np.zeros((3, 3))
    return [float(p.shape[0]), *p.mean(axis=0), *c[np.triu_indices(3)], *p.min(axis=0), *p.max(axis=0)]


def _same_world(recorded, current) -> bool:
    if not recorded or len(recorded) != len(current) or recorded[0] != current[0]:
        return False
    size = max(float(np.max(np.subtract(current[-3:], current[-6:-3]))), 1e-12) if len(current) > 1 else 1.0
    scale = np.array([1.0] * 4 + [size] * 6 + [1.0] * 6)[:len(current)]  # covariances are size²
    return bool(np.all(np.abs(np.subtract(recorded, current)) <= WORLD_TOLERANCE * size * scale))


def _own_name(obj, depends) -> str:
    """The name the record lists the object itself under: the one it was baked with (an object that
    has that name since a rename is another one); records from before it: its name now."""
    return depends.get("own", obj.name_full)


def _other_casters(obj, depends) -> set:
    """The names the record lists but for the object's own."""
    return set(depends.get("casting_names", [])) - {_own_name(obj, depends)}


def _new_casters(obj, depends, objects_by_name) -> list:
    """Objects that block light now but were not recorded (added, or switched back on), when the
    record listed every one; named for the message."""
    if not depends.get("casting_complete"):
        return []
    import bpy

    from ..scene.occluders import MESH_LIKE
    from ..scene.visibility import blocks_light, rendered_objects

    recorded = _other_casters(obj, depends)
    rendered = rendered_objects(bpy.context.view_layer)
    return sorted(n for n in rendered - recorded - {obj.name_full}
                  if (o := objects_by_name.get(n)) is not None and o.type in MESH_LIKE and blocks_light(o))


def _recorded_casters(obj, depends, depsgraph, objects_by_name) -> tuple:
    """The recorded casters' digests missing from the scene (deleted or renamed; one entry each:
    two identical casters are two), and whether one present under its name changed."""
    missing, changed, own = Counter(), False, _own_name(obj, depends)  # its own entry: not a caster
    for name, digest in zip(depends.get("casting_names", []), depends.get("casting_digests", [])):
        if name == own:
            continue
        other = objects_by_name.get(name)
        if other is None:
            missing[digest] += 1
        elif object_digest(other, depsgraph) != digest:
            changed = True
    return missing, changed


def _renamed(obj, missing: Counter, depends, depsgraph, objects_by_name) -> set:
    """Objects not recorded by name whose digest is a missing caster's: renamed since the bake —
    one object for each missing caster. A copy of a caster has its digest too (duplicated in
    place, then both renamed): the first of them by name is taken as the renamed one, the others
    appeared."""
    if not missing:
        return set()
    recorded, left, renamed = _other_casters(obj, depends), Counter(missing), set()
    for name in sorted(n for n in objects_by_name if n not in recorded and n != obj.name_full):
        digest = object_digest(objects_by_name[name], depsgraph)
        if left[digest] > 0:
            left[digest] -= 1
            renamed.add(name)
    return renamed


def stale_reasons(obj, depends: dict, depsgraph, objects_by_name) -> list:
    """What changed since the bake (empty: up to date, or nothing was recorded). A transform
    applied into the mesh changes its matrix and coordinates but not its world geometry: not stale."""
    if not depends:
        return []
    reasons = []
    moved = np.max(np.abs(np.subtract(matrix_list(obj), depends["matrix"]))) > MATRIX_TOLERANCE
    edited = geometry_digest(obj.evaluated_get(depsgraph)) != depends["geometry"]
    if (moved or edited) and _same_world(depends.get("world"), world_moments(obj, depsgraph)):
        moved = edited = False
    if moved:
        reasons.append("moved, rotated or scaled")
    if edited:
        reasons.append("its geometry changed (edit, modifier or deformation)")
    missing, changed = _recorded_casters(obj, depends, depsgraph, objects_by_name)
    renamed = _renamed(obj, missing, depends, depsgraph, objects_by_name)
    if changed or missing.total() > len(renamed):
        reasons.append("an object that shadows it moved or changed")
    new = [n for n in _new_casters(obj, depends, objects_by_name) if n not in renamed]
    new = new[max(0, missing.total() - len(renamed)):]  # as many as went missing: renamed and changed, said above
    if new:
        reasons.append(f"{'an object' if len(new) == 1 else f'{len(new)} objects'} that may shadow it "
                       f"appeared ({', '.join(new[:3])}{' …' if len(new) > 3 else ''})")
    return reasons

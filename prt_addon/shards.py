"""Sharded bakes: split the traced vertices into ``n`` deterministic parts, bake each anywhere,
and put the parts back together exactly (``operators/batch.py --shard i/n`` / ``--merge``).

Part file (``.npz``, :data:`PART_VERSION`): ``rows`` (R,) int64 global vertex indices of the
bake (receivers in order), ``transport`` (R, K) or (R, K, 3) float32 — those rows of the
bake — and ``meta``, a JSON string: ``version``, ``shard`` and ``count`` (i of n), ``settings``
(every bake setting), ``objects`` (receiver names), ``vertices`` (V), ``traced`` (how many
vertices the plan traces), ``digest`` (SHA-256 of the baked geometry and normals) and ``rays``.
The sampling is per vertex (a vertex's rays and reduction never depend on the other vertices
of its work item), so the merged transport is bitwise the one-process bake whatever ``n``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

PART_VERSION = 1


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` → ``(i, n)`` with 0 ≤ i < n; ValueError otherwise."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard takes i/n (e.g. 0/4), got {text!r}") from None
    if not 0 <= i < n:
        raise ValueError(f"--shard {text}: i must be 0 … n−1")
    return i, n


def split(traced: np.ndarray, i: int, n: int) -> np.ndarray:
    """Shard ``i`` of ``n`` of the traced vertex indices: contiguous, sizes differing by ≤ 1."""
    return np.array_split(np.asarray(traced, np.int64), n)[i]


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_part(path, rows, transport, meta: dict) -> None:
    with open(path, "wb") as f:  # an open file: numpy adds no ".npz" to the name
        np.savez(f, rows=np.asarray(rows, np.int64), transport=np.asarray(transport, np.float32),
                 meta=np.array(json.dumps(dict(meta, version=PART_VERSION))))


@dataclass
class Merged:
    rows: np.ndarray
    transport: np.ndarray
    meta: dict  # the parts' common metadata (shard index dropped)
    rays: int


def read_parts(paths) -> Merged:
    """Check that ``paths`` are every shard of one bake, once each, and join them; ValueError
    (naming the part) otherwise."""
    parts = []
    for path in paths:
        try:
            with np.load(path, allow_pickle=False) as data:
                parts.append((str(path), data["rows"], data["transport"], json.loads(str(data["meta"]))))
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"{path}: not a PRT Bake part file ({exc})") from None
    if not parts:
        raise ValueError("--merge needs the part files")
    common = {k: v for k, v in parts[0][3].items() if k not in ("shard", "rays")}
    for path, _, _, meta in parts:
        if meta.get("version") != PART_VERSION:
            raise ValueError(f"{path}: part format {meta.get('version')}, this version reads {PART_VERSION}")
        other = {k: v for k, v in meta.items() if k not in ("shard", "rays")}
        if other != common:
            diff = sorted(k for k in set(other) | set(common) if other.get(k) != common.get(k))
            raise ValueError(f"{path}: from another bake than {parts[0][0]} (differs in {', '.join(diff)})")
    shards = sorted(meta["shard"] for *_, meta in parts)
    if shards != list(range(common["count"])):
        missing = sorted(set(range(common["count"])) - set(shards))
        raise ValueError(f"parts of {common['count']} shards: " + (f"missing {missing}" if missing else
                                                                   f"some given twice ({shards})"))
    rows = np.concatenate([r for _, r, _, _ in parts])
    return Merged(rows, np.concatenate([t for _, _, t, _ in parts]), common,
                  sum(int(meta["rays"]) for *_, meta in parts))

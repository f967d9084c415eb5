"""Sharded bakes: split the traced vertices into ``n`` deterministic parts, bake each anywhere, and put
the parts back together exactly (``operators/batch.py --shard i/n`` / ``--merge``).

Part file (``.npz``, zlib-compressed, :data:`PART_VERSION`): ``rows`` (R,) int64 global vertex
indices of the bake (receivers in order), ``transport`` (R, K) or (R, K, 3) float32 — those rows of
the bake (interreflected: their *direct* transport (R, K), with the arrays of
:meth:`prt_addon.bounce.Rows8.to_arrays`: those rows of the bounce operator in its canonical 8-bit
form, ~0.6 KB per vertex, so the merge runs the bounces; glossy: ``glossy`` (R, P) float32, the
rows' matrices; glossy with bounced light: ``transport`` (R, K, 3), ``glossy`` (R, 3K²) and the same
without the bounced light, ``direct`` (R, K) and ``glossy_direct`` (R, P), each shard having traced
the whole diffuse solution it reflects) — and ``meta``, a JSON string: ``version``, ``shard`` and
``count`` (i of n), ``settings`` (every bake setting), ``objects`` (receiver names), ``vertices``
(V), ``traced`` (how many vertices the plan traces), ``digest`` (SHA-256 of the baked geometry and
normals) and ``rays`` (bounced glossy parts: ``bounces`` and ``bounce_energy`` too). The sampling is
per vertex (a vertex's rays and reduction never depend on the other vertices of its work item), a
bounce-operator row is one vertex's coalesced hits quantised on its own, and one process bounces
from the same float32 direct transport and the same canonical rows, so the merged transport is
bitwise the one-process bake whatever ``n``, interreflected too.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from . import reuse
from .bounce import ARRAY_KEYS as BOUNCE_KEYS
from .bounce import Rows8

PART_VERSION = 2  # 2: float32 direct transport, canonical 8-bit bounce rows, compressed
MAX_SHARDS = 1 << 16  # more shards than this is a typo, not a farm


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` → ``(i, n)`` with 0 ≤ i < n; ValueError otherwise."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard takes i/n (e.g. 0/4), got {text!r}") from None
    if not 0 <= i < n:
        raise ValueError(f"--shard {text}: i must be 0 … n−1")
    if n > MAX_SHARDS:
        raise ValueError(f"--shard {text}: at most {MAX_SHARDS:,} shards")
    return i, n


def cost_bounds(cost: np.ndarray, n: int) -> np.ndarray:
    """``n + 1`` cut points splitting the traced vertices (in order) into ``n`` contiguous ranges
    of about equal total ``cost`` (one positive value per traced vertex): shard ``i`` is
    ``traced[b[i]:b[i + 1]]``. Every shard computes the same cuts from the same costs."""
    cost = np.asarray(cost, np.float64)
    if not np.all(np.isfinite(cost)) or np.any(cost <= 0):
        raise ValueError("one positive, finite cost per traced vertex")
    ends = np.cumsum(cost)
    cuts = np.searchsorted(ends, ends[-1] * np.arange(1, n) / n, side="right") if cost.size else np.zeros(n - 1)
    return np.concatenate([[0], cuts, [cost.size]]).astype(np.int64)


def split(traced: np.ndarray, i: int, n: int) -> np.ndarray:
    """Shard ``i`` of ``n`` of the traced vertex indices when every vertex costs the same:
    contiguous, sizes differing by ≤ 1 (:func:`cost_bounds` with equal costs)."""
    traced = np.asarray(traced, np.int64)
    bounds = cost_bounds(np.ones(traced.size), n)
    return traced[bounds[i]:bounds[i + 1]]


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_part(path, rows, transport, meta: dict, glossy=None, bounce=None, pilot=None, predicted=None,
               direct=None, glossy_direct=None) -> None:
    """A part file: ``transport`` float32, ``glossy`` the rows' packed matrices (``direct``,
    ``glossy_direct``: a bounced glossy bake's rows without the bounced light), ``bounce`` the
    rows' canonical bounce-operator rows (:class:`prt_addon.bounce.Rows8`), ``pilot`` the noise
    estimate's rows among them traced at two seeds (``rows, first, second``: the merge then
    traces no ray), ``predicted`` its rows spatial reuse predicted (:mod:`.reuse`: an
    interreflected merge gives them their anchors' bounced light)."""
    arrays = dict(rows=np.asarray(rows, np.int64), meta=np.array(json.dumps(dict(meta, version=PART_VERSION))),
                  transport=np.asarray(transport, np.float32))
    for key, values in (("glossy", glossy), ("direct", direct), ("glossy_direct", glossy_direct)):
        if values is not None:
            arrays[key] = np.asarray(values, np.float32)
    if bounce is not None:
        arrays.update(bounce.to_arrays())
    if predicted is not None:
        arrays["predicted"] = np.asarray(predicted, np.int64)
    if pilot is not None:
        arrays.update(zip(PILOT_KEYS, (np.asarray(pilot[0], np.int64), *map(np.asarray, pilot[1:]))))
    path = os.path.abspath(path)
    fd, temporary = tempfile.mkstemp(prefix=".part-", suffix=".npz", dir=os.path.dirname(path))
    try:  # written whole under a temporary name in the same folder, then renamed: never half a part
        with os.fdopen(fd, "wb") as f:  # an open file: numpy adds no ".npz" to the name
            np.savez_compressed(f, **arrays)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise


@dataclass
class Merged:
    rows: np.ndarray
    transport: np.ndarray
    meta: dict  # the parts' common metadata (shard index dropped)
    rays: int
    glossy: np.ndarray | None = None  # GLOSSY parts: the rows' packed matrices
    bounce: object = None  # INTERREFLECTED parts: the operator's canonical rows (Rows8), in row order
    pilot: tuple | None = None  # the noise pilot's (rows, first, second) from every part, in row order
    predicted: np.ndarray | None = None  # the rows spatial reuse predicted, every part's (ascending)
    direct: np.ndarray | None = None  # bounced GLOSSY parts: the rows' shadowed diffuse transport …
    glossy_direct: np.ndarray | None = None  # … and shadowed matrices
    reuse: object = None  # what spatial reuse did, the parts' records joined (:class:`.reuse.Reuse`)


def fill(result, merged: Merged) -> None:
    """Write the merged parts' rows into ``result`` (a :class:`prt_addon.transport.BakeResult` of
    the untraced rows): their transport, their matrices where glossy (bounced: with and without the
    bounced light, and the bounces of the diffuse solution), and the rays they traced."""
    result.transport[merged.rows] = merged.transport
    for key in ("glossy", "direct", "glossy_direct"):
        if getattr(merged, key) is not None:
            getattr(result, key)[merged.rows] = getattr(merged, key)
    if "bounces" in merged.meta:
        result.bounces, result.bounce_energy = merged.meta["bounces"], list(merged.meta["bounce_energy"])
    result.rays = merged.rays
    result.reuse = merged.reuse


META_FIELDS = {"shard": int, "count": int, "rays": int, "version": int, "settings": dict, "objects": list}


def _read_part(path):
    """One part file, checked as untrusted input: ``(path, rows, transport, meta, extra)`` or one
    ValueError naming the file (a damaged, truncated or foreign file; never an internal error)."""
    import zipfile

    try:
        with np.load(path, allow_pickle=False) as data:
            extra = {k: np.asarray(data[k]) for k in EXTRA if k in data}
            rows, transport = np.asarray(data["rows"]), np.asarray(data["transport"])
            meta = json.loads(str(data["meta"]))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a PRT Bake part file ({type(exc).__name__}: {str(exc)[:120]})") from None
    problem = _part_problem(rows, transport, meta, extra)
    if problem is None and BOUNCE_KEYS[0] in extra:
        try:
            extra["bounce"] = _bounce_rows(extra, meta, rows)
        except ValueError as exc:
            problem = str(exc)
    if problem:
        raise ValueError(f"{path}: a damaged PRT Bake part file ({problem}): bake the shard again")
    return str(path), rows, transport, meta, extra


def _bounce_rows(extra, meta, rows):
    """The part's canonical bounce rows, checked (ValueError saying what is wrong)."""
    if not all(k in extra for k in BOUNCE_KEYS):
        raise ValueError("some of its bounce arrays are missing")
    V = meta.get("vertices")
    if not isinstance(V, int) or isinstance(V, bool) or V <= 0:
        raise ValueError(f"meta vertices is {V!r:.40}, not a vertex count")
    return Rows8.from_arrays(extra, V, rows)


def _part_problem(rows, transport, meta, extra) -> str | None:
    if not isinstance(meta, dict):
        return f"its meta is {type(meta).__name__}, not a record"
    for key, kind in META_FIELDS.items():
        if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
            return f"meta {key} is {meta.get(key)!r:.40}, not {kind.__name__}"
    if not 0 <= meta["shard"] < meta["count"]:
        return f"shard {meta['shard']} of {meta['count']}"
    if rows.ndim != 1 or rows.dtype.kind not in "iu" or transport.shape[:1] != rows.shape:
        return f"rows {rows.dtype} {rows.shape} and transport {transport.shape} do not match"
    if transport.dtype.kind != "f" or not np.all(np.isfinite(transport)):
        return "its transport is not all finite numbers"
    for key in ("glossy", "direct", "glossy_direct"):
        values = extra.get(key)
        if values is not None and (values.shape[:1] != rows.shape or values.dtype.kind != "f"
                                   or not np.all(np.isfinite(values))):
            return f"its {key.replace('_', ' ')} rows do not match its rows or are not finite"
    if "bounces" in meta and not _bounce_record(meta):
        return "its bounce count or energies are not numbers"
    if "reuse" in meta and (problem := reuse.record_problem(meta["reuse"])):
        return problem
    predicted = extra.get("predicted")
    if predicted is not None and (predicted.ndim != 1 or predicted.dtype.kind not in "iu"
                                  or not np.all(np.isin(predicted, rows))):
        return "its predicted rows are not among its rows"
    return _pilot_problem(rows, transport, extra)


def _bounce_record(meta) -> bool:
    """A bounced glossy part's ``bounces`` (a whole number ≥ 0) and ``bounce_energy`` (finite numbers)."""
    count, energy = meta["bounces"], meta.get("bounce_energy")
    return (isinstance(count, int) and not isinstance(count, bool) and count >= 0 and isinstance(energy, list)
            and all(isinstance(e, (int, float)) and not isinstance(e, bool) and np.isfinite(e) for e in energy))


def _pilot_problem(rows, transport, extra) -> str | None:
    present = [k in extra for k in PILOT_KEYS]
    if not any(present):
        return None
    if not all(present):
        return "some of its noise-pilot arrays are missing"
    pilot_rows, first, second = (extra[k] for k in PILOT_KEYS)
    K = transport.shape[1] if transport.ndim >= 2 else -1
    if pilot_rows.ndim != 1 or pilot_rows.dtype.kind not in "iu" or first.shape != (pilot_rows.size, K) \
            or second.shape != first.shape or not np.all(np.isin(pilot_rows, rows)):
        return "its noise-pilot rows are not among its rows or do not match their transport"
    if first.dtype.kind != "f" or second.dtype.kind != "f" or not (np.all(np.isfinite(first))
                                                                   and np.all(np.isfinite(second))):
        return "its noise-pilot transport is not all finite numbers"
    return None


def read_parts(paths) -> Merged:
    """Check that ``paths`` are every shard of one bake, once each, and join them; ValueError
    (naming the part) otherwise."""
    parts = [_read_part(path) for path in paths]
    if not parts:
        raise ValueError("--merge needs the part files")
    own = ("shard", "rays", "reuse")  # each part's own figures
    common = {k: v for k, v in parts[0][3].items() if k not in own}
    for path, _, _, meta, _ in parts:
        if meta.get("version") != PART_VERSION:
            raise ValueError(f"{path}: part format {meta.get('version')}, this version reads {PART_VERSION}")
        other = {k: v for k, v in meta.items() if k not in own}
        if other != common:
            diff = sorted(k for k in set(other) | set(common) if other.get(k) != common.get(k))
            raise ValueError(f"{path}: from another bake than {parts[0][0]} (differs in {', '.join(diff)})")
    parts.sort(key=lambda p: p[3]["shard"])  # shard order is row order: the bounce entries' order
    shards = [meta["shard"] for _, _, _, meta, _ in parts]
    if shards != list(range(common["count"])):
        missing = sorted(set(range(common["count"])) - set(shards))
        raise ValueError(f"parts of {common['count']} shards: " + (f"missing {missing}" if missing else
                                                                   f"some given twice ({shards})"))
    def joined(key):
        return np.concatenate([p[4][key] for p in parts]) if all(key in p[4] for p in parts) else None
    bounce = Rows8.join(p[4]["bounce"] for p in parts) if all("bounce" in p[4] for p in parts) else None
    pilot = tuple(joined(k) for k in PILOT_KEYS) if all(PILOT_KEYS[0] in p[4] for p in parts) else None
    predicted = joined("predicted")
    predicted = None if predicted is None else np.sort(predicted).astype(np.int64)
    records = [p[3]["reuse"] for p in parts if "reuse" in p[3]]
    reused = reuse.Reuse.from_records(records, predicted if predicted is not None else []) \
        if len(records) == len(parts) else None
    return Merged(np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts]), common,
                  sum(int(p[3]["rays"]) for p in parts), joined("glossy"), bounce, pilot, predicted,
                  joined("direct"), joined("glossy_direct"), reused)


PILOT_KEYS = ("pilot_rows", "pilot_first", "pilot_second")
EXTRA = ("glossy", "direct", "glossy_direct", "predicted", *BOUNCE_KEYS, *PILOT_KEYS)

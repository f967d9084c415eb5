"""Rays per row (issue 38): each row of a bake traces the budget its role needs, in one pass per
budget, into one result (and, interreflected, one bounce operator and one bounce series).

* **Bounce-only rows** — unselected surfaces' bounce nodes, the refined nodes after a receiver's
  own rows — are never shown: their transport reaches the shown rows only through the bounce
  operator, averaged over every gather ray that hits them (and damped by the albedo). They trace
  :func:`bounce_samples` (a quarter; measured: ``bench/bench_interior.py``).
* **Texel points** of a texel cut by triangle edges share it by coverage: a texel's value is
  ``Σ ŵ_i T_i`` with ``ŵ_i`` each point's share of the texel's coverage. With uniform QMC
  (variance ``∝ 1/S``) ``S · ŵ_i`` rays would give the texel one full point's noise
  (``Σ ŵ_i² σ²/(S ŵ_i) = σ²/S``); the adaptive sampler's error falls as ``1/S`` (variance
  ``∝ 1/S²``), which needs ``S · ŵ_i^⅔`` (``Σ ŵ_i² / ŵ_i^{4/3} = Σ ŵ_i^{2/3} ≥ 1``, equal for one
  point). A point traces ``S · ŵ^⅔`` — enough for both — rounded *up* to a quarter step of
  ``S`` (at most four passes), at least :data:`MIN_POINT_SAMPLES` (:func:`point_samples`).

Every row's rays depend on itself and its budget only, and each pass is the sharded bake's
direct pass (``bounce_pass=False``), so a bake gives the same bits in one process and in shards
(:mod:`.shards`). Noise estimates run over the rows at the bake's full budget (a reduced row is
noisier alone, not in what is shown).
"""

from __future__ import annotations

import numpy as np

from . import reuse, transport
from .bounce import Rows8

BOUNCE_SHARE = 4  # bounce-only rows trace samples / BOUNCE_SHARE … (bench/bench_interior.py)
MIN_BOUNCE_SAMPLES = 256  # … but never fewer than this (nor more than the bake's samples)
MIN_POINT_SAMPLES = 64  # texel points of a small share of their texel never trace fewer rays
SHARE_STEPS = 4  # a texel point's budget: samples · q / 4, q = 1 … 4 (at most four passes)


def bounce_samples(samples: int) -> int:
    """Rays per bounce-only row for a bake of ``samples`` per shown row."""
    return int(min(samples, max(MIN_BOUNCE_SAMPLES, samples // BOUNCE_SHARE)))


def point_samples(samples: int, share: np.ndarray) -> np.ndarray:
    """Rays per texel point of ``share`` ŵ (0 < ŵ ≤ 1) of its texel's coverage (module doc):
    ``⌈samples · q / 4⌉`` with ``q = ⌈4ŵ^⅔⌉`` — never fewer than ``samples · ŵ^⅔``."""
    need = np.asarray(share, np.float64) ** (2.0 / 3.0)
    q = np.clip(np.ceil(need * SHARE_STEPS - 1e-9), 1, SHARE_STEPS).astype(np.int64)
    rays = -(-samples * q // SHARE_STEPS)
    return np.minimum(samples, np.maximum(MIN_POINT_SAMPLES, rays)).astype(np.int64)


def passes(universe, budget, samples: int) -> list:
    """``[(S, rows)]``: the bake's passes, the largest budget first — the rows of ``universe`` that
    trace ``S`` rays (``budget`` an array over all rows; None: ``samples`` each)."""
    universe = np.asarray(universe, np.int64)
    every = np.full(universe.size, samples, np.int64) if budget is None else np.asarray(budget, np.int64)[universe]
    return [(int(S), universe[every == S]) for S in np.union1d(every, [samples])[::-1]]


def traced_steps(inputs, rows, budget, *, samples: int, mode: str, universe=None, spatial_reuse: bool = False,
                 glossy_rows=None, **params):
    """Generator of progress; returns ``(result, canonical bounce rows or None)``: ``rows`` traced,
    row ``r`` with ``budget[r]`` rays (an array over all rows; None: ``samples`` each), one pass per
    budget, the largest first. INTERREFLECTED: the direct pass (``bounce_pass=False``); GLOSSY with
    an ``albedo``: the whole bounced bake of ``rows`` (:func:`bounced_glossy_steps`, no bounce rows).
    ``spatial_reuse`` (SHADOWED, INTERREFLECTED): each pass predicts what it can of its rows
    (:mod:`.reuse`) over the pass's rows of ``universe`` — every row of the bake (default ``rows``;
    a shard's ``rows`` are a part of it: it then gives the same bits as one process)."""
    if mode == "GLOSSY" and params.get("albedo") is not None:
        result = yield from bounced_glossy_steps(inputs, rows, budget, samples=samples, universe=universe,
                                                 glossy_rows=glossy_rows, spatial_reuse=spatial_reuse, **params)
        return result, None
    rows = np.asarray(rows, np.int64)
    universe = rows if universe is None else np.asarray(universe, np.int64)
    asked = np.zeros(inputs.V, bool)
    asked[rows] = True
    todo = passes(universe, budget, samples)
    done, coded = None, []
    for k, (S, pass_rows) in enumerate(todo):
        subset = pass_rows[asked[pass_rows]]
        if S != samples and subset.size == 0:
            continue
        if spatial_reuse and reuse.applies(pass_rows, mode, S) and subset.size:
            steps = reuse.bake_steps(inputs, subset, pass_rows, samples=S, mode=mode, **params)
        else:
            steps = transport.bake_steps(inputs=inputs, vertices=subset, samples=S, mode=mode, bounce_pass=False,
                                         **params)
        top = 0.9 if mode == "INTERREFLECTED" else 1.0
        res = yield from transport.scaled(steps, top * k / len(todo), top * (k + 1) / len(todo))
        if res.bounce_operator is not None:
            coded.append(res.bounce_operator.coded)
            res.bounce_operator = None  # a dense operator is V × V: one at a time
        done = res if done is None else _joined(done, res, subset)
    return done, (Rows8.join(coded) if mode == "INTERREFLECTED" else None)


def reuse_fill(inputs, universe, budget, samples: int, mode: str, accepted) -> tuple:
    """The stencils that give an interreflected bake's predicted rows (``accepted``) their anchors'
    bounced light (:func:`.reuse.fill`), over every pass that reuses: the same in one process and
    after a merge of shards."""
    if accepted is None or not np.asarray(accepted).size:
        return ()
    out = ()
    for S, pass_rows in passes(universe, budget, samples):
        if reuse.applies(pass_rows, mode, S):
            out += reuse.fill(inputs, pass_rows, np.intersect1d(accepted, pass_rows))
    return out


def bake_steps(inputs, rows, budget, *, samples: int, mode: str, albedo=None, bounces=0, tolerance=1e-3,
               **params):
    """Generator of progress; returns the :class:`transport.BakeResult` of :func:`traced_steps` —
    interreflected, after its bounce series (the same as a merge of its shards)."""
    result, coded = yield from traced_steps(inputs, rows, budget, samples=samples, mode=mode, albedo=albedo,
                                            bounces=bounces, tolerance=tolerance, **params)
    if mode != "INTERREFLECTED":
        return result
    yield 0.9, "bounces"
    accepted = None if result.reuse is None else result.reuse.accepted
    fill = reuse_fill(inputs, rows, budget, samples, mode, accepted)
    return transport.bounce_result(result, coded, albedo, bounces=bounces, tolerance=tolerance, fill=fill)


GLOSSY_SHARE = 0.5  # of the progress bar: the diffuse solution, then the glossy rows


def bounced_glossy_steps(inputs, rows, budget, *, samples: int, albedo, glossy_rows=None, universe=None,
                         bounces=0, tolerance=1e-3, **params):
    """A glossy bake that gathers the light its surroundings bounce (:mod:`.glossy_bounce`): the
    diffuse interreflected bake of ``universe`` (every traced row: receivers and bounce surfaces,
    default ``rows``), then the glossy pass over ``glossy_rows`` among ``rows`` (default all of
    them) with its radiance. A shard passes its own ``rows`` and the whole ``universe``: it traces
    the diffuse solution in full (the same bits in every shard), and only its glossy rows.
    ``bounces`` counts the surfaces light passes between as in an interreflected bake — the last
    one onto the glossy row included, so the diffuse solution runs one fewer (``bounces=1``: its
    direct light only; 0: until a bounce adds less than ``tolerance``)."""
    universe = np.asarray(rows if universe is None else universe, np.int64)
    diffuse = yield from transport.scaled(_diffuse_solution(inputs, universe, budget, samples=samples, albedo=albedo,
                                                            bounces=bounces, tolerance=tolerance, **params),
                                          0.0, GLOSSY_SHARE)
    mine = np.asarray(rows, np.int64) if glossy_rows is None else np.intersect1d(rows, glossy_rows)
    params = {k: v for k, v in params.items() if k != "spatial_reuse"}  # glossy rows do not reuse
    steps = transport.bake_steps(inputs=inputs, mode="GLOSSY", samples=samples, vertices=mine,
                                 radiance=diffuse.transport, **params)
    result = yield from transport.scaled(steps, GLOSSY_SHARE, 1.0)
    result.bounces, result.bounce_energy, result.reuse = diffuse.bounces + 1, diffuse.bounce_energy, diffuse.reuse
    result.rays += diffuse.rays
    result.blocked_rays += diffuse.blocked_rays
    result.seconds += diffuse.seconds
    result.warnings = list(dict.fromkeys(diffuse.warnings + result.warnings))
    return result


def _diffuse_solution(inputs, rows, budget, *, samples: int, albedo, bounces: int, **params):
    """The receivers' diffuse exitant transport a bounced glossy bake reflects (:func:`bounced_glossy_steps`)."""
    if bounces != 1:
        return (yield from bake_steps(inputs, rows, budget, samples=samples, mode="INTERREFLECTED", albedo=albedo,
                                      bounces=max(bounces - 1, 0), **params))
    result, _ = yield from traced_steps(inputs, rows, budget, samples=samples, mode="INTERREFLECTED", albedo=albedo,
                                        **params)
    rho = transport.checked_albedo(albedo, inputs.V, result.warnings)
    result.transport = (result.transport[:, :, None] * rho[:, None, :]).astype(np.float32)  # no bounce between them
    return result


def _joined(done, res, subset):
    """``done`` with ``res``'s rows ``subset`` (another budget's pass) written in, its rays counted."""
    done.transport[subset] = res.transport[subset]
    if done.glossy is not None:
        done.glossy[subset] = res.glossy[subset]
    done.rays += res.rays
    done.blocked_rays += res.blocked_rays
    done.seconds += res.seconds
    done.warnings = list(dict.fromkeys(done.warnings + res.warnings))
    done.reuse = res.reuse.joined(done.reuse) if res.reuse is not None else done.reuse
    return done

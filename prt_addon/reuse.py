"""A bake with spatial reuse (issue 38): trace the anchors, predict the rest, check.

The rows of one pass (a budget of :mod:`.ray_budgets`, shadowed or an interreflected direct
pass) are split by :mod:`.spatial` into rounds of anchors. This module runs them:

1. **The gate**, before the rest of the hierarchy is built: :data:`SAMPLE_ROWS` of the first
   round's predicted rows, every anchor their fits read, and :data:`CALIBRATION_ROWS` anchors
   (off contacts and borders) are traced at the full budget. The calibration rows traced again
   with the next seed give the bake's own noise per row ``σ`` (``‖T_a − T_b‖/√2`` over ``‖U‖``),
   and a prediction may differ from the fit through its anchors by ``τ = TOLERANCE_NOISE · σ``.
   Where less than :data:`WORTH_IT` of the sample's fits pass, predicting would not pay: every
   row is traced (the full bake's bits) and the log says why.
2. **Anchors** — the rows no round predicts (the coarsest, every row on a contact or an open
   edge) — traced at the full budget.
3. **Per round**, coarsest first: each row's prediction (:mod:`.spatial`) is kept where its
   anchors' fit passes the leave-one-out test (``misfit ≤ τ``) *and* a **check** agrees:
   :data:`CHECK_RAYS` uniform QMC rays of the row itself, in two independent halves, within ``τ``
   plus :data:`CHECK_SIGMAS` of the check's own noise in bands 0–1 (the halves' difference, or
   the round's pooled one where larger) — an occluder between the anchors that none of them sees
   is caught there. Every other row is traced at the full budget and serves the next round as
   an anchor. (Measured: ``tests/core/test_spatial_reuse.py``, ``bench/bench_reuse.py``.)

Norms are ``‖·‖₂`` over the SH coefficients relative to ``‖U‖`` (the same for every normal): a
bound for every light of unit norm.

Deterministic, and a row's bits do not depend on which other rows are asked for: the gate's rows
are global choices, and a shard asks for its rows and traces every anchor they read
(:meth:`.spatial.Hierarchy.closure`) — the same bits as one process. Below :data:`MIN_ROWS` rows,
or the adaptive sampler's budget, a pass traces every row (:func:`applies`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import adaptive, spatial, transport
from .bounce import Rows8

MIN_ROWS = 4096  # passes with fewer rows trace them all
DEPTH = 2  # rounds of anchors (each round predicts about two thirds of its rows)
SAMPLE_ROWS = 64  # rows of the finest round whose fits decide whether predicting pays …
WORTH_IT = 0.4  # … it does where at least this share of them would be predicted (bench/bench_reuse.py)
CALIBRATION_ROWS = 128  # anchors (off contacts and borders) traced twice to measure the bake's own noise
TOLERANCE_NOISE = 4.0  # τ over the per-row noise σ (the leave-one-out misfit is a pessimistic error)
CHECK_RAYS = 32  # uniform QMC rays per predicted row, in two halves (its noise from their difference)
CHECK_SIGMAS = 3.0  # a check fails beyond this many of its own standard errors (plus the tolerance)
CHECK_DEGREE = 1  # the bands the check compares
CHECK_SEED = 0x51A7  # the check rays' seeds: seed + this, + this + 1 (apart from the noise estimate's)


@dataclass
class Reuse:
    """What spatial reuse did in one bake (:attr:`.transport.BakeResult.reuse`)."""

    rows: int = 0  # rows asked for
    predicted: int = 0  # of them, predicted (not traced)
    refused: int = 0  # predictions refused by the fit or the check, traced instead
    check_rays: int = 0
    tolerance: float = 0.0  # τ (relative to ‖U‖)
    noise: float = 0.0  # σ, the calibration's per-row noise
    accepted: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # predicted rows (all levels)
    sample_share: float = 1.0  # of the worth-it sample, the share a fit could predict

    def joined(self, other: Reuse | None) -> Reuse:
        """Two passes' reuse as one (their rows are disjoint)."""
        if other is None:
            return self
        return Reuse(self.rows + other.rows, self.predicted + other.predicted, self.refused + other.refused,
                     self.check_rays + other.check_rays, max(self.tolerance, other.tolerance),
                     max(self.noise, other.noise), np.union1d(self.accepted, other.accepted),
                     max(self.sample_share, other.sample_share))

    def record(self) -> dict:
        """The counts and the gate's figures as plain numbers (a shard's part carries them)."""
        return {key: (float if key in SHARED else int)(getattr(self, key)) for key in COUNTS + SHARED}

    @classmethod
    def from_records(cls, records, accepted) -> Reuse:
        """The one-process figures of a sharded bake from its parts' :meth:`record` (each checked by
        :func:`record_problem`): the counts add up (each row is one part's), the gate is global;
        ``accepted``: every part's predicted rows."""
        counts = {key: sum(r[key] for r in records) for key in COUNTS}
        shared = {key: max(r[key] for r in records) for key in SHARED}
        return cls(**counts, **shared, accepted=np.asarray(accepted, np.int64))

    def describe(self) -> str:
        if self.sample_share < WORTH_IT:
            return (f"no vertex predicted from its neighbours: the light varies too fast across these meshes "
                    f"for it to pay ({100 * self.sample_share:.0f}% of a sample could be, "
                    f"{100 * WORTH_IT:.0f}% needed); every vertex traced")
        share = self.predicted / max(self.rows, 1)
        return (f"{self.predicted:,} of {self.rows:,} vertices ({100 * share:.0f}%) predicted from their "
                f"neighbours within {100 * self.tolerance:.2g}% (checked; {self.refused:,} refused and traced)")


COUNTS = ("rows", "predicted", "refused", "check_rays")  # what a part's record adds up …
SHARED = ("tolerance", "noise", "sample_share")  # … and what the gate decided for every part


def record_problem(record) -> str | None:
    """What is wrong with a part's reuse record (untrusted input), or None."""
    if not isinstance(record, dict) or set(record) != set(COUNTS + SHARED):
        return "its reuse record is not one"
    if not all(isinstance(record[k], int) and not isinstance(record[k], bool) and record[k] >= 0 for k in COUNTS):
        return "its reuse counts are not whole numbers"
    if not all(isinstance(record[k], (int, float)) and not isinstance(record[k], bool) and math.isfinite(record[k])
               and record[k] >= 0 for k in SHARED):
        return "its reuse tolerance, noise or sample share is not a number"
    if record["predicted"] + record["refused"] > record["rows"]:
        return "its reuse record predicts more rows than it has"
    return None


def open_norm(degree: int) -> float:
    """``‖U‖``: the norm of an open vertex's transport (the same for every normal)."""
    return float(np.linalg.norm(transport.unshadowed(np.array([[0.0, 0.0, 1.0]]), degree)))


def applies(rows, mode: str, samples: int) -> bool:
    """Does a pass over ``rows`` predict? SHADOWED or INTERREFLECTED, at least :data:`MIN_ROWS` rows, and the adaptive
    sampler's budget (below it a row's noise is so large that a tolerance of its size lets a
    prediction miss a crease: Suzanne at 128 samples, τ 10%, one row 34% off)."""
    return (mode in ("SHADOWED", "INTERREFLECTED") and np.asarray(rows).size >= MIN_ROWS
            and adaptive.uses_adaptive(samples))


def _spread(rows: np.ndarray, count: int) -> np.ndarray:
    """``count`` of ``rows`` evenly along them (deterministic)."""
    if rows.size <= count:
        return rows
    return rows[np.linspace(0, rows.size - 1, count).round().astype(np.int64)]


def _traced(inputs, rows, samples, seed, params, sampler=None):
    """The transport (V, K) float64 of ``rows`` traced in full, and its rays."""
    kw = dict(params, seed=seed) if sampler is None else dict(params, seed=seed, sampler=sampler)
    res = transport.bake(inputs=inputs, vertices=rows, samples=samples, mode="SHADOWED", **kw)
    return np.asarray(res.transport, np.float64), res.rays


def _checked(inputs, rows, predicted, tau, seed, params):
    """Bool per row: its check rays agree with its prediction (module doc), and the rays. The
    check compares bands 0–1 (the occluded share and its direction: what a few rays measure well;
    a missed occluder shows there)."""
    low = dict(params, degree=CHECK_DEGREE)
    halves = [_traced(inputs, rows, CHECK_RAYS // 2, seed + CHECK_SEED + k, low, "qmc") for k in range(2)]
    a, b = halves[0][0][rows], halves[1][0][rows]
    unorm = open_norm(CHECK_DEGREE)
    noise = np.linalg.norm(a - b, axis=1) / (2.0 * unorm)
    pooled = math.sqrt(float(np.mean(noise ** 2))) if rows.size else 0.0
    off = np.linalg.norm(0.5 * (a + b) - predicted[:, :a.shape[1]], axis=1) / unorm
    return off <= tau + CHECK_SIGMAS * np.maximum(noise, pooled), halves[0][1] + halves[1][1]


def _calibrate(inputs, T, rows, unorm, samples, seed, params):
    """The per-row noise σ of the traced ``rows`` (at ``seed``, in ``T``) against the next seed."""
    second, rays = _traced(inputs, rows, samples, seed + 1, params)
    sigma = np.linalg.norm(T[rows] - second[rows], axis=1) / (math.sqrt(2.0) * unorm)
    return math.sqrt(float(np.mean(sigma ** 2))), rays


def _direct_pass(inputs, subset, samples, mode, params):
    """Generator: ``subset`` traced in full (INTERREFLECTED: its direct pass, gathering); returns the
    result, its transport float64 and its canonical bounce rows (None for SHADOWED)."""
    steps = transport.bake_steps(inputs=inputs, vertices=subset, samples=samples, mode=mode, bounce_pass=False,
                                 **params)
    result = yield from steps
    coded = result.bounce_operator.coded if result.bounce_operator is not None else None
    result.bounce_operator = None
    return result, np.asarray(result.transport, np.float64), coded


def _asked(V: int, rows) -> np.ndarray:
    asked = np.zeros(V, bool)
    asked[np.asarray(rows, np.int64)] = True
    return asked


def _gate(inputs, universe):
    """``(sample, its stencil, calibration rows)`` — global choices over the pass's rows, the same
    in every shard: a spread of the first round's predicted rows and of its anchors off contacts
    and borders."""
    first = inputs.first_round(universe)
    candidates = universe[~first.is_anchor[universe]]
    sample = _spread(candidates, SAMPLE_ROWS)
    st = spatial.stencil(first.graph, inputs.verts, inputs.normals, first.readers, sample)
    anchored = universe[first.is_anchor[universe]]
    free = anchored[~first.forced[anchored]]  # rows like the predicted ones: no contact, no border
    return sample, st, _spread(free if free.size else anchored, CALIBRATION_ROWS)


def _pays(st, sample, R, unorm, tau) -> float:
    """The share of ``sample`` whose first-round fit passes the misfit test (``st``: its stencil)."""
    return float(np.count_nonzero(st.misfit(R) / unorm <= tau)) / max(sample.size, 1)


def _predict_levels(inputs, hier, T, U, todo, stats, samples, mode, params):
    """Generator: each round's predictions of the ``todo`` rows (bool (V,)), coarsest first, checked,
    the refused traced (module doc); fills ``T`` and ``stats``; returns the traced rows' results
    ``[(result, coded)]``, the accepted rows and the refused ones."""
    unorm, seed, passes, accepted, refusals = open_norm(params["degree"]), params.get("seed", 0), [], [], []
    for k, st in enumerate(reversed(hier.levels)):
        yield 0.8 + 0.2 * k / len(hier.levels), "reuse"
        st = st.restricted(todo)
        R = T - U
        guess = U[st.rows] + st.mean(R)
        fits = st.misfit(R) / unorm <= stats.tolerance
        good = np.zeros(st.rows.size, bool)
        good[fits], rays = _checked(inputs, st.rows[fits], guess[fits], stats.tolerance, seed, params)
        stats.check_rays += rays
        T[st.rows[good]] = guess[good]
        accepted.append(st.rows[good])
        refused = st.rows[~good]
        if refused.size:
            res, traced, coded = transport.drain(_direct_pass(inputs, refused, samples, mode, params))
            T[refused] = traced[refused]
            passes.append((res, coded))
        refusals.append(refused)
    return passes, _joined_rows(accepted), _joined_rows(refusals)


def _joined_rows(parts) -> np.ndarray:
    return np.sort(np.concatenate(parts)) if parts else np.zeros(0, np.int64)


def bake_steps(inputs, rows, universe, *, samples: int, mode: str = "SHADOWED", **params):
    """Generator of progress; returns the :class:`.transport.BakeResult` of ``rows`` (and of the
    anchors they read) with spatial reuse over ``universe``, the pass's every row — SHADOWED, or an
    INTERREFLECTED direct pass (``result.transport`` direct; ``result.bounce_operator.coded`` the
    traced rows' bounce rows; predicted rows gather nothing: :func:`fill` gives them their anchors'
    bounced light). First the gate (module doc): the sample, what it reads and the calibration."""
    universe, degree, seed = np.asarray(universe, np.int64), params["degree"], params.get("seed", 0)
    asked = _asked(inputs.V, rows)
    U, unorm = transport.unshadowed(inputs.normals, degree), open_norm(degree)
    sample, st, calibration = _gate(inputs, universe)
    gate = np.zeros(inputs.V, bool)
    gate[np.concatenate([sample, st.anchor, calibration])] = True
    result, T, coded = yield from transport.scaled(
        _direct_pass(inputs, np.flatnonzero(gate), samples, mode, params), 0.0, 0.3)
    stats = Reuse(rows=int(asked.sum()))
    stats.noise, rays = _calibrate(inputs, T, calibration, unorm, samples, seed, params)
    stats.tolerance = TOLERANCE_NOISE * stats.noise
    stats.sample_share = _pays(st, sample, T - U, unorm, stats.tolerance)
    result.rays += rays
    passes, accepted, refused = [(result, coded)], np.zeros(0, np.int64), np.zeros(0, np.int64)
    pays = stats.sample_share >= WORTH_IT
    if pays:
        hier = inputs.hierarchy(universe, DEPTH)
        need = hier.closure(rows) & ~gate
        todo = need.copy()
        for level in hier.levels:
            todo[level.rows] = False  # the rows no round predicts (coarsest, forced)
        need &= ~todo
    else:  # predictions would not pay here: every row traced
        todo = asked & ~gate
    res, traced, coded = yield from transport.scaled(
        _direct_pass(inputs, np.flatnonzero(todo), samples, mode, params), 0.3, 0.8)
    T[todo] = traced[todo]
    passes.append((res, coded))
    if pays:
        more, accepted, refused = yield from _predict_levels(inputs, hier, T, U, need, stats, samples, mode,
                                                             params)
        passes += more
    stats.predicted = int(np.count_nonzero(asked[accepted]))
    stats.refused = int(np.count_nonzero(asked[refused]))
    return _finished(result, T, passes, stats, asked, accepted, mode)


def _finished(result, T, passes, stats, asked, accepted, mode):
    """The bake result of the passes (the first one's ``result``, its rays counted once)."""
    result.rays += stats.check_rays + sum(res.rays for res, _ in passes[1:])
    result.transport = T.astype(np.float32)
    stats.accepted = accepted
    result.reuse = stats
    if mode == "INTERREFLECTED":
        codes = [c for _, c in passes if c is not None]
        result.bounce_operator = Gathered(Rows8.join(codes).subset(np.flatnonzero(asked)))
    return result


@dataclass(frozen=True)
class Gathered:
    """A direct pass's bounce rows without their operator (what :mod:`.ray_budgets` reads)."""

    coded: object  # bounce.Rows8


def fill(inputs, universe, accepted) -> tuple:
    """The predicted rows' stencils, coarsest first, restricted to ``accepted`` (the rows a bake
    predicted over ``universe``, its pass's rows): what gives each of them, at every bounce, the
    plane fit of its anchors' bounced light (:func:`.transport.bounce_series`) — the same in one
    process and after a merge of shards."""
    hier = inputs.hierarchy(np.asarray(universe, np.int64), DEPTH)
    keep = np.zeros(hier.V, bool)
    keep[np.asarray(accepted, np.int64)] = True
    return tuple(st.restricted(keep) for st in reversed(hier.levels))

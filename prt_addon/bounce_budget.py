"""Bounce-only rows with their own ray budget (issue 38): an interreflected bake traces the rows it
shows at its samples and the rows that only pass light on — unselected surfaces' bounce nodes,
the refined nodes after a receiver's own rows — at :func:`bounce_samples`, into one bounce
operator, then runs the bounce series once.

Why it may: a bounce node's transport is never shown; it enters the shown rows only through the
bounce operator, averaged over every gather ray that hits it, so its noise is averaged down by
the many nodes a shown row gathers from (and by the albedo). In an interior (a room with a window,
the room unselected, ~14,500 nodes) the nodes were most of the bake's rays.

Each pass is the sharded bake's direct pass (``bounce_pass=False``), so a vertex's rays, its
canonical operator rows and the series are the same whether the bake runs in one process or in
shards: sharded bakes stay bitwise (:mod:`.shards`).
"""

from __future__ import annotations

import numpy as np

from . import transport
from .bounce import Rows8

BOUNCE_SHARE = 4  # bounce-only rows trace samples / BOUNCE_SHARE … (measured: bench/bench_bounce.py [3])
MIN_BOUNCE_SAMPLES = 256  # … but never fewer than this (nor more than the bake's samples)


def bounce_samples(samples: int) -> int:
    """Rays per bounce-only row for a bake of ``samples`` per shown row."""
    return int(min(samples, max(MIN_BOUNCE_SAMPLES, samples // BOUNCE_SHARE)))


def direct_steps(inputs, rows, bounce_rows, *, samples: int, bounce_budget: int | None = None, **params):
    """Generator of progress; returns ``(direct result, canonical bounce rows)`` for ``rows`` (the
    rows to trace), of which ``bounce_rows`` trace ``bounce_budget`` rays each (default
    :func:`bounce_samples`) and the others ``samples``. ``params``: :func:`transport.bake_steps`'s."""
    rows = np.asarray(rows, np.int64)
    budget = bounce_samples(samples) if bounce_budget is None else int(bounce_budget)
    bounce = np.intersect1d(rows, bounce_rows) if budget != samples else np.zeros(0, np.int64)
    passes = [(np.setdiff1d(rows, bounce), samples)] + ([(bounce, budget)] if bounce.size else [])
    done, coded = None, []
    for k, (subset, S) in enumerate(passes):
        steps = transport.bake_steps(inputs=inputs, vertices=subset, samples=S, bounce_pass=False, **params)
        res = yield from _scaled(steps, k, len(passes))
        coded.append(res.bounce_operator.coded)
        res.bounce_operator = None  # a dense operator is V × V: one at a time
        if done is None:
            done = res
        else:
            done.transport[subset] = res.transport[subset]
            done.rays += res.rays
            done.blocked_rays += res.blocked_rays
            done.seconds += res.seconds
    done.bounce_budget = budget if bounce.size else samples
    done.bounce_rows = int(bounce.size)
    return done, Rows8.join(coded)


def bake_steps(inputs, rows, bounce_rows, albedo, *, bounces, tolerance, **params):
    """Generator of progress; returns the interreflected :class:`transport.BakeResult` of
    :func:`direct_steps` and the bounce series (the same as a merge of its shards)."""
    direct, coded = yield from direct_steps(inputs, rows, bounce_rows, albedo=albedo, bounces=bounces,
                                            tolerance=tolerance, **params)
    yield 0.9, "bounces"
    result = transport.bounce_result(direct, coded, albedo, bounces=bounces, tolerance=tolerance)
    result.bounce_budget, result.bounce_rows = direct.bounce_budget, direct.bounce_rows
    return result


def _scaled(steps, k: int, n: int):
    """``yield from`` a bake generator with its fractions mapped to pass ``k`` of ``n`` (to 0.9);
    closing this one (a cancel) closes it."""
    try:
        while True:
            fraction, phase = next(steps)
            yield 0.9 * (k + min(fraction, 1.0)) / n, phase
    except StopIteration as stop:
        return stop.value
    finally:
        steps.close()

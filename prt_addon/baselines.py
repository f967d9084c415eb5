"""The accuracy study's baseline samplers, off the product's hot path.

``"iid"`` (per-vertex uniform i.i.d. sphere directions) and ``"grid"`` (the GAMES202
assignment's per-vertex jittered grid), each with its own weights and the SH evaluated per ray,
upper hemisphere only. ``scripts/study.py`` compares them with the production QMC sampler
(:func:`prt_addon.transport.qmc_work`); the bake reaches them only through ``sampler=``.
"""

from __future__ import annotations

import numpy as np

from . import rotation, sampling, sh
from .tracing import trace_rays


def _rays(setup, vid, frames, sampler):
    rng = np.random.default_rng([setup.seed, int(vid[0]), vid.size])
    pick = sampling.uniform_iid if sampler == "iid" else sampling.jittered_grid
    sets = [pick(setup.samples, rng) for _ in vid]
    local_v = [d[w > 0] for d, w in sets]
    weights = np.concatenate([w[w > 0] for _, w in sets])
    owner = np.repeat(np.arange(vid.size), [len(d) for d in local_v])
    local_all = np.concatenate(local_v)
    dirs = np.einsum("rij,rj->ri", frames[owner], local_all).astype(np.float32)
    return dirs, owner, weights, sh.eval_sh(local_all, setup.degree)


def work(setup, sampler: str):
    """The work function ``vid → (vid, T_world, blocked, hits, rays)`` of a baseline sampler."""
    K = sh.sh_count(setup.degree)

    def trace(vid):
        frames = sampling.random_frames(setup.normals[vid], setup.seed, indices=vid)
        dirs, owner, weights, Y_rays = _rays(setup, vid, frames, sampler)
        blocked, hits = trace_rays(setup, vid, owner, dirs, weights)
        t_local = np.zeros((vid.size, K))
        np.add.at(t_local, owner, Y_rays * (weights * ~blocked)[:, None])
        return vid, rotation.rotate_batch(t_local, frames), int(np.count_nonzero(blocked)), hits, dirs.shape[0]

    return trace

"""A finished bake written into the file: each receiver's slice of the result, with its metadata,
as its kind stores it (:mod:`..kinds`); called only after a finished bake, inside a guarded change."""

from __future__ import annotations

import datetime
import uuid
from functools import partial

from ...prt_addon import packing, planning, sh, transport
from ...prt_addon.bake_meta import BakeMeta
from .bake_job import BakeJob, probe_texels

FULL_RECORD = 64  # stale-bake record: every shadow-casting object up to this many, else the plan's neighbours


def _object_plan(plan: planning.Plan | None, name: str) -> str:
    if plan is None:
        return ""
    lines = [f"{o.name}: " + "; ".join(o.reasons) for o in plan.objects if o.name == name]
    return "\n".join(lines + plan.notes)


def _own_depends(job: BakeJob, obj, depends: dict) -> dict:
    """``depends`` narrowed, in scenes of many objects, to what can shadow (or bounce onto) ``obj``
    as the plan proved — a few neighbours, not every object, so the record stays small per
    object. (An object then moved from far away into range is not noticed; up to
    :data:`FULL_RECORD` objects every one is recorded.)"""
    if job.plan is None or len(depends["casting_names"]) <= FULL_RECORD:
        return depends
    mine = next((p for p in job.plan.objects if p.name == obj.name), None)
    if mine is None:
        return depends
    sources = {s.name: s for s in job.sources}
    relevant = {obj.name_full}
    for name in mine.occluders:  # receivers, bounce surfaces and occluder sources that may shadow it
        relevant |= {o.name_full for o in sources[name].objects} if name in sources else {name}
    keep = [i for i, n in enumerate(depends["casting_names"]) if n in relevant]
    return dict(depends, casting_names=[depends["casting_names"][i] for i in keep], casting_complete=False,
                casting_digests=[depends["casting_digests"][i] for i in keep])


def commit(job: BakeJob, result: transport.BakeResult, params: dict, error: float | None = None):
    """Write every receiver's slice of the result (called only after a finished bake), each as its
    kind stores it."""
    kept = {s.name for s in job.kept_sources}
    # to the microsecond: of two bakes a mesh holds (vertex, texel) the newer is shown, even a second apart
    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S.%f")
    if result.mode != "UNSHADOWED":
        probe_texels(job, result.seed)  # done by job_steps; a merged sharded bake does it here
    for i, (obj, start, depends, count, split) in enumerate(zip(job.receivers, job.offsets, job.depends,
                                                                job.stored, job.nodes)):
        kind = job.kinds[i]
        lobes_of = job.gloss[i] if job.gloss else []
        values, matrices, kept_note = kind.transfer.stored_rows(result, slice(start, start + count),
                                                                params["tolerance"])
        rgb = values.ndim == 3
        note = kind.transfer.log_note(lobes_of, result.degree) + kept_note
        rows = kind.storage.node_rows(values, split)
        matrices = None if matrices is None else kind.storage.node_rows(matrices, split)
        meta = BakeMeta(
            mode=result.mode, degree=result.degree, rgb=rgb,
            attributes=packing.attribute_names(sh.sh_count(result.degree), rgb), samples=result.samples,
            sampler=result.sampler, seed=result.seed, bounces=result.bounces if rgb else 0,
            bounce_energy=list(result.bounce_energy) if rgb else [],
            tolerance=params["tolerance"], seconds=round(result.seconds, 4), rays=result.rays,
            occluders=sorted(kept), error_estimate=-1.0 if error is None else float(error),
            plan=_object_plan(job.plan, obj.name) + note,
            baked_at=stamp, bake_id=uuid.uuid4().hex, depends=_own_depends(job, obj, depends),
            domain=kind.storage.domain, rows=rows.shape[0], **kind.transfer.meta_fields(lobes_of, result, rgb))
        kind.storage.write(obj, rows, matrices, meta, job.targets[i] if job.targets else None, job.usable.get(i),
                           partial(kind.transfer.compressed, compression=job.compression))



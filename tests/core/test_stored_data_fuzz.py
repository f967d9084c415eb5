"""Stored data is untrusted input: every read of a bake's metadata and of a shard part either
gives validated values or fails with one clear message — never an internal exception (issue 35).

Hypothesis draws records of random field types, sizes, missing and extra fields (metadata), and
part files with random meta, truncations and flipped bytes (parts). Bounded and clock-free:
a fixed number of examples, derandomised.
"""

import io
import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prt_addon import bake_meta, shards
from prt_addon.bake_meta import BakeMeta, BakeMetaError

VALID = BakeMeta(mode="SHADOWED", degree=2, rgb=False, attributes=["_prt_0", "_prt_1", "_prt_2"]).to_dict()
ANY = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                   lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
                   max_leaves=8)
SETTINGS = settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))


@SETTINGS
@given(changes=st.dictionaries(st.sampled_from(sorted(bake_meta.FIELD_CHECKS) + ["extra"]), ANY, max_size=4),
       dropped=st.sets(st.sampled_from(sorted(VALID)), max_size=3))
def test_a_metadata_read_is_validated_or_one_clear_message(changes, dropped):
    data = {k: v for k, v in dict(VALID, **changes).items() if k not in dropped}
    try:
        meta = BakeMeta.from_dict(data, "Fuzz")
    except BakeMetaError as exc:
        assert str(exc).startswith("'Fuzz': ") and "\n" not in str(exc) and len(str(exc)) < 400
        return
    assert 0 <= meta.degree <= bake_meta.MAX_DEGREE and meta.mode in bake_meta.MODES
    assert meta.attributes == [f"_prt_{i}" for i in range(len(meta.attributes))]
    assert all(isinstance(getattr(meta, f), int) and not isinstance(getattr(meta, f), bool)
               for f in ("rows", "samples", "rays", "bounces")) and isinstance(meta.plan, str)
    assert all(math.isfinite(x) for x in meta.bounce_energy)


def test_the_metadata_fuzz_sees_both_answers():
    """Not vacuous: the valid record reads, a damaged one is refused."""
    assert BakeMeta.from_dict(VALID).degree == 2
    for bad in ("{not json", 42, dict(VALID, degree=100000), dict(VALID, rows="abc")):
        try:
            BakeMeta.from_dict(bad, "X")
        except BakeMetaError:
            continue
        raise AssertionError(f"accepted {bad!r}")


def _part_bytes(meta, rows, transport) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, rows=np.asarray(rows), transport=np.asarray(transport), meta=np.array(json.dumps(meta)))
    return buf.getvalue()


GOOD_META = dict(version=shards.PART_VERSION, shard=0, count=1, rays=10, settings={}, objects=["A"], vertices=4,
                 traced=4, digest="x")


@SETTINGS
@given(meta=st.dictionaries(st.sampled_from(sorted(GOOD_META)), ANY, max_size=3) | ANY,
       cut=st.integers(0, 2000), flip=st.integers(0, 2000), nan=st.booleans())
def test_a_part_read_is_validated_or_one_clear_message(tmp_path_factory, meta, cut, flip, nan):
    merged = dict(GOOD_META, **meta) if isinstance(meta, dict) else meta
    transport = np.ones((4, 9), np.float32)
    if nan:
        transport[1, 2] = np.nan
    data = bytearray(_part_bytes(merged, np.arange(4), transport))
    if flip < len(data):
        data[flip] ^= 0x5A
    path = tmp_path_factory.mktemp("parts") / "p.npz"
    path.write_bytes(bytes(data[:len(data) - cut % 64]))
    try:
        part = shards.read_parts([path])
    except ValueError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc) or "shards" in str(exc)
        return
    assert np.all(np.isfinite(part.transport)) and part.rows.shape[0] == part.transport.shape[0]


GLOSSY = BakeMeta(mode="GLOSSY", degree=1, rgb=False, attributes=["_prt_0"], matrix_attributes=["_prt_m0", "_prt_m1",
                  "_prt_m2"], roughness=[0.6, 0.9], specular=[[0.5, 0.4, 0.3], [0.04] * 3], diffuse_weight=[0.0, 1.0],
                  conductor_tint=[[1.0] * 3, [0.0] * 3], conductor_f0=[[0.5, 0.4, 0.3], [1.0] * 3],
                  dielectric_f0=[0.04, 0.04]).to_dict()
FINISH_FIELDS = ["roughness", "specular", "diffuse_weight", "conductor_tint", "conductor_f0", "dielectric_f0"]


@SETTINGS
@given(changes=st.dictionaries(st.sampled_from(FINISH_FIELDS), ANY, max_size=3),
       dropped=st.sets(st.sampled_from(FINISH_FIELDS), max_size=2))
def test_a_glossy_records_finishes_are_validated_or_one_clear_message(changes, dropped):
    """Metadata v6: each material slot's finish — a read either gives one finish per slot (every
    field a finite number) or one clear message; never an exception from finishes()."""
    data = {k: v for k, v in dict(GLOSSY, **changes).items() if k not in dropped}
    try:
        meta = BakeMeta.from_dict(data, "Fuzz")
    except BakeMetaError as exc:
        assert str(exc).startswith("'Fuzz': ") and "\n" not in str(exc)
        return
    finishes = meta.finishes()
    assert len(finishes) == len(meta.roughness) >= 1
    assert all(math.isfinite(x) for f in finishes for x in (f.roughness, f.dielectric_weight, f.dielectric_f0,
                                                            *f.conductor_tint, *f.conductor_f0))


def test_a_version_5_glossy_bake_reads_with_its_constant_weights():
    """A bake written before the finishes (v5: no conductor_* / dielectric_f0) still reads: each
    slot a layer of F0 = 1 (no Fresnel) tinted by its stored weight over its diffuse weight —
    what it showed then; lists of different lengths are refused."""
    old = {k: v for k, v in dict(GLOSSY, version=5).items() if k not in FINISH_FIELDS[3:]}
    finishes = BakeMeta.from_dict(old).finishes()
    assert [f.conductor_tint for f in finishes] == [(0.5, 0.4, 0.3), (0.04, 0.04, 0.04)]
    assert all(f.conductor_f0 == (1.0, 1.0, 1.0) and f.dielectric_f0 == 0.0 for f in finishes)
    assert [f.dielectric_weight for f in finishes] == [0.0, 1.0]
    try:
        BakeMeta.from_dict(dict(GLOSSY, dielectric_f0=[0.04]), "X")
    except BakeMetaError as exc:
        assert "glossy material lists" in str(exc)
    else:
        raise AssertionError("accepted lists of different lengths")


BOUNCED_ARRAYS = dict(transport=(4, 4, 3), glossy=(4, 48), direct=(4, 4), glossy_direct=(4, 10))


@SETTINGS
@given(meta=st.dictionaries(st.sampled_from(["bounces", "bounce_energy"]), ANY, max_size=2),
       wrong=st.sampled_from([None, *BOUNCED_ARRAYS]), rows=st.integers(2, 5), nan=st.booleans())
def test_a_bounced_glossy_part_is_validated_or_one_clear_message(tmp_path_factory, meta, wrong, rows, nan):
    """Issue 40: a bounced glossy part's extra arrays (its rows without the bounced light) and its
    bounce record are checked like the rest — a read gives finite rows that match, or one message."""
    arrays = {k: np.ones((rows if k == wrong else 4, *shape[1:]), np.float32) for k, shape in BOUNCED_ARRAYS.items()}
    if nan and wrong is not None:
        arrays[wrong].flat[0] = np.nan
    record = {**GOOD_META, "bounces": 2, "bounce_energy": [0.1, 0.01], **meta}
    path = tmp_path_factory.mktemp("parts") / "p.npz"
    np.savez(path, rows=np.arange(4), meta=np.array(json.dumps(record)), **arrays)
    try:
        part = shards.read_parts([path])
    except ValueError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    assert part.direct.shape == (4, 4) and part.glossy_direct.shape == (4, 10)
    assert all(np.all(np.isfinite(getattr(part, k))) for k in ("transport", "glossy", "direct", "glossy_direct"))
    assert isinstance(part.meta["bounces"], int) and all(math.isfinite(e) for e in part.meta["bounce_energy"])


def test_a_bounced_glossy_record_lists_its_per_channel_matrices():
    """Metadata v7: a glossy bake with bounced light (``rgb``) names 3K² floats of matrices; the
    shadowed layout's names under ``rgb`` (or the reverse) are refused with what to do."""
    from prt_addon import packing

    bounced = dict(GLOSSY, rgb=True, attributes=packing.attribute_names(4, True),
                   matrix_attributes=packing.matrix_attribute_names(4, True))
    assert BakeMeta.from_dict(bounced).rgb and len(bounced["matrix_attributes"]) == 12
    for bad in (dict(bounced, matrix_attributes=GLOSSY["matrix_attributes"]), dict(GLOSSY, rgb=True)):
        try:
            BakeMeta.from_dict(bad, "X")
        except BakeMetaError as exc:
            assert "clear it and bake again" in str(exc)
        else:
            raise AssertionError("accepted a layout that does not match")

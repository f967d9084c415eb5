"""One definition of every bake setting: the batch CLI, both operators, the scene's settings and
the preferences accept the same names, defaults and ranges (they are generated from
prt_addon/settings.py; this checks the generated ends, so they cannot drift)."""

import importlib.util
from pathlib import Path

import bpy
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def batch():
    spec = importlib.util.spec_from_file_location("prt_batch_for_test", ROOT / "operators" / "batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rna(props):
    return {p.identifier: p for p in props if p.identifier not in ("rna_type", "name")}  # PropertyGroup's own


def _cli(batch, table):
    return {a.dest: a for a in batch.build_parser(table)._actions if a.dest not in batch.BATCH_ONLY + ("help",)}


def test_cli_and_operators_take_the_same_settings(addon, batch):
    table = addon.sub("prt_addon.settings")
    cli = _cli(batch, table)
    holders = {"prt.bake": _rna(bpy.ops.prt.bake.get_rna_type().properties),
               "prt.predict": _rna(bpy.ops.prt.predict.get_rna_type().properties),
               "scene.prt.bake": _rna(bpy.context.scene.prt.bake.bl_rna.properties)}
    for where, props in holders.items():
        assert set(props) == set(cli), (where, set(props) ^ set(cli))
    for s in table.BAKE_SETTINGS:
        action = cli[s.name]
        for where, props in holders.items():
            prop = props[s.name]
            if s.kind == "enum":
                assert [i.identifier for i in prop.enum_items] == list(action.choices), (where, s.name)
                assert prop.default == action.default == s.default
            elif s.kind in (bool, str):
                assert prop.default == action.default == s.default, (where, s.name)
            else:
                assert (prop.hard_min, prop.hard_max) == pytest.approx((s.min, s.max)), (where, s.name)
                assert prop.default == pytest.approx(s.default) == pytest.approx(float(action.default))


@pytest.mark.parametrize("name", ["degree", "samples", "bounces", "tolerance", "seed", "target_error"])
def test_cli_refuses_exactly_what_the_operator_range_excludes(addon, batch, name):
    table = addon.sub("prt_addon.settings")
    s = table.BY_NAME[name]
    step = 1 if s.kind is int else s.min * 1e-3
    for ok in (s.min, s.max):
        batch.parse([s.flag, str(ok)])
    for bad in (s.min - step, s.max + (1 if s.kind is int else s.max * 1e-3)):
        with pytest.raises(batch.BatchError, match=f"{name.replace('_', '-')} must be between"):
            batch.parse([s.flag, repr(bad) if s.kind is float else str(bad)])


def test_preferences_defaults_share_the_bake_ranges(addon):
    table = addon.sub("prt_addon.settings")
    prefs = _rna(bpy.context.preferences.addons[addon.module_name].preferences.bl_rna.properties)
    for pref, name in (("default_samples", "samples"), ("default_degree", "degree")):
        s = table.BY_NAME[name]
        assert (prefs[pref].hard_min, prefs[pref].hard_max, prefs[pref].default) == (s.min, s.max, s.default)


def test_farm_shard_numbers_and_part_patterns(batch, tmp_path):
    """``--shard-number k/n`` (from 1, a farm's task numbers) is ``--shard k-1/n``; ``--merge``
    expands a pattern itself (farms run no shell), sorted; bad forms are one line, before work."""
    args, _ = batch.parse(["--shard-number", "3/4", "--output", str(tmp_path / "p.npz")])
    assert args.shard == "2/4"
    for bad, message in ((["--shard-number", "0/4"], "k must be 1 … n"),
                         (["--shard-number", "2/4", "--shard", "1/4"], "not both"),
                         (["--merge", str(tmp_path / "nothing_*.npz")], "no part file matches")):
        with pytest.raises(batch.BatchError, match=message):
            batch.parse(bad + (["--output", str(tmp_path / "p.npz")] if "--merge" not in bad else []))
    for name in ("part_2.npz", "part_1.npz", "other.npz"):
        (tmp_path / name).write_bytes(b"")
    args, _ = batch.parse(["--merge", str(tmp_path / "part_*.npz")])
    assert args.merge == [str(tmp_path / "part_1.npz"), str(tmp_path / "part_2.npz")]

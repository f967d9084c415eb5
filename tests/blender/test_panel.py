"""The sidebar: every panel draws, and every operator it offers runs headless on a demo scene."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, uniform_world


class StubLayout:
    """Records what a panel's draw() asks for; every container returns another stub."""

    def __init__(self, log):
        object.__setattr__(self, "log", log)
        self.active = self.enabled = True

    def __setattr__(self, name, value):
        if name == "use_property_split":
            self.log.append(("split", value))
        object.__setattr__(self, name, value)

    def _child(self, *args, **kwargs):
        return StubLayout(self.log)

    row = column = box = split = column_flow = grid_flow = _child

    def panel(self, idname, **kwargs):
        return StubLayout(self.log), StubLayout(self.log)  # (header, body): drawn open

    def prop(self, data, prop, **kwargs):
        assert prop in data.bl_rna.properties, f"{type(data).__name__} has no property {prop!r}"
        self.log.append(("prop", prop))

    def prop_search(self, data, prop, search_data, search_prop, **kwargs):
        assert prop in data.bl_rna.properties and search_prop in search_data.bl_rna.properties
        self.log.append(("prop", prop))

    def operator(self, idname, **kwargs):
        assert hasattr(bpy.types, _op_class(idname)) or idname.startswith("export_scene."), idname
        self.log.append(("operator", idname))
        if "text" in kwargs:
            self.log.append(("button", kwargs["text"]))
        return _OpProps(idname)

    def label(self, **kwargs):
        self.log.append(("label", kwargs.get("text", "")))

    def template_list(self, *args, **kwargs):
        self.log.append(("template_list", args[0]))

    def progress(self, **kwargs):
        assert 0.0 <= kwargs["factor"] <= 1.0
        self.log.append(("progress", kwargs.get("text", "")))

    def separator(self, **kwargs):
        pass


class _OpProps:
    """An operator button's properties: setting one the operator does not have fails."""

    def __init__(self, idname):
        names = None
        if hasattr(bpy.types, _op_class(idname)):
            mod, name = idname.split(".")
            names = set(getattr(getattr(bpy.ops, mod), name).get_rna_type().properties.keys())
        object.__setattr__(self, "_names", names)

    def __setattr__(self, name, value):
        assert self._names is None or name in self._names, f"the operator has no property {name!r}"
        object.__setattr__(self, name, value)


def _op_class(idname):
    mod, name = idname.split(".")
    return f"{mod.upper()}_OT_{name}"


PANELS = ("PRT_PT_environment", "PRT_PT_bake", "PRT_PT_bake_quality", "PRT_PT_bake_occlusion", "PRT_PT_bake_storage",
          "PRT_PT_bake_fixes", "PRT_PT_bake_object", "PRT_PT_bake_log", "PRT_PT_display", "PRT_PT_export",
          "PRT_MT_object")


@pytest.fixture
def demo(scene):
    uniform_world(scene, (0.5, 0.7, 1.0))
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=4)
    monkey = add_mesh("monkey", location=(0, 0, 1))
    select_only(monkey, plane)
    return scene, monkey, plane


def _draw_all():
    log = []
    for name in PANELS:
        panel = getattr(bpy.types, name)
        stub = type("PanelSelf", (), {"layout": StubLayout(log), "names": getattr(panel, "names", ())})()
        panel.draw(stub, bpy.context)
    return log


def test_panels_draw_before_and_after_a_bake(demo, addon):
    scene, monkey, plane = demo
    before = _draw_all()
    bpy.ops.prt.project_world()
    bpy.ops.prt.bake(mode="SHADOWED", samples=16)
    after = _draw_all()
    assert ("operator", "prt.bake") in before
    assert ("button", "No environment yet: Project World") in before  # the first-run way forward, a button
    assert any(kind == "label" and "measured noise" in text for kind, text in after)
    assert ("template_list", "PRT_UL_environments") in after
    # Blender's layout: property split in every panel, settings in sub-panels
    assert before.count(("split", True)) >= 7
    for name in ("PRT_PT_bake_quality", "PRT_PT_bake_occlusion", "PRT_PT_bake_object", "PRT_PT_bake_log"):
        assert getattr(bpy.types, name).bl_parent_id == "PRT_PT_bake"
    table = addon.sub("prt_addon.settings")
    shown = {p for kind, p in after if kind == "prop"}
    assert {s.name for s in table.BAKE_SETTINGS} <= shown  # every bake setting is reachable
    assert not any(kind == "label" and "shadow edges" in text for kind, text in after)  # 16: uniform
    bpy.ops.prt.bake(mode="SHADOWED", samples=512)  # from 512 on the adaptive sampler: Last Bake says so
    assert any(kind == "label" and "512 samples (spent at shadow edges)" in text for kind, text in _draw_all())


def test_every_panel_operator_runs_headless(demo, tmp_path, addon):
    scene, monkey, plane = demo
    ops = [op for kind, op in _draw_all() if kind == "operator"]
    assert len(set(ops)) >= 11
    results = {}
    calls = {
        "prt.project_world": {},
        "prt.predict": dict(mode="SHADOWED", samples=16),
        "prt.bake": dict(mode="INTERREFLECTED", samples=16),
        "prt.assign_shading": {},
        "prt.remove_shading": {},
        "prt.export_games202": dict(directory=str(tmp_path)),
        "prt.export_texels": dict(directory=str(tmp_path)),
        "prt.import_games202_light": dict(filepath=str(tmp_path / "light.txt")),
        "prt.import_games202_transport": dict(filepath=str(tmp_path / "transport.txt")),
        "prt.clear_bake": {},
        "prt.bake_preset": dict(preset="Preview"),
    }
    order = ["prt.project_world", "prt.predict", "prt.bake", "prt.assign_shading", "prt.remove_shading",
             "prt.export_games202", "prt.import_games202_light"]
    first = {  # what an operator needs done before it can run
        "prt.export_texels": lambda: bpy.ops.prt.bake(mode="SHADOWED", samples=8, target="TEXELS", resolution=8),
    }
    for idname in order + [o for o in ops if o not in order and o not in ("prt.clear_bake",)]:
        mod, name = idname.split(".")
        op = getattr(getattr(bpy.ops, mod), name)
        if idname in first:
            assert first[idname]() == {"FINISHED"}
        kwargs = calls.get(idname)
        if kwargs is None:
            if idname == "prt.project_cubemap" or idname == "prt.import_cubemap_world":
                folder = tmp_path / "cube"
                _faces(addon.sub("prt_addon.envmap"), folder)
                kwargs = dict(directory=str(folder))
            elif idname == "export_scene.gltf":
                kwargs = dict(filepath=str(tmp_path / "scene.glb"), export_attributes=True)
            else:
                kwargs = {}
        results[idname] = op(**kwargs)
    results["prt.clear_bake"] = bpy.ops.prt.clear_bake()
    assert all(r == {"FINISHED"} for r in results.values()), results
    assert set(results) >= set(ops)


def _faces(envmap, folder):
    folder.mkdir(exist_ok=True)
    for name in envmap.FACE_NAMES:
        envmap.save_image(folder / f"{name}.exr", np.full((8, 8, 3), 0.5, np.float32))


def test_preferences_defaults_and_threads(scene, addon):
    prefs = bpy.context.preferences.addons[addon.module_name].preferences
    prefs.worker_threads = 1
    prefs.default_samples = 77
    try:
        bake = addon.sub("operators.bake")

        assert bake.bake_params(bpy.context.scene.prt.bake)["workers"] == 1
        new = bpy.data.scenes.new("Fresh")
        addon.sub("operators.properties").apply_defaults(new)
        assert new.prt.bake.samples == 77
    finally:
        prefs.worker_threads = 0
        prefs.default_samples = 256


def test_presets_set_the_scene_bake_settings(scene, addon):
    table = addon.sub("prt_addon.settings")
    for name, (_, values) in table.PRESETS.items():
        assert bpy.ops.prt.bake_preset(preset=name) == {"FINISHED"}
        for key, value in values.items():  # float settings are stored as float32
            expected = pytest.approx(value, rel=1e-6) if isinstance(value, float) else value
            assert getattr(scene.prt.bake, key) == expected


def _draw_log(cls_name, context):
    log = []
    cls = getattr(bpy.types, cls_name)
    cls.draw(type("P", (), {"layout": StubLayout(log), "bl_idname": cls_name})(), context)
    return log


def test_a_running_bake_shows_progress_and_cancel_in_the_panel(demo, addon):
    """Issue 21: progress and a Cancel button in the panel itself while the modal bake runs (the
    Bake button comes back when it ends); Cancel stops it at its next step."""
    bake_mod = addon.sub("operators.bake")
    assert ("operator", "prt.bake") in _draw_log("PRT_PT_bake", bpy.context)
    assert not bpy.ops.prt.cancel_bake.poll()  # nothing to cancel
    bake_mod._RUNNING.update(fraction=0.4, phase="tracing", cancel=False)
    try:
        log = _draw_log("PRT_PT_bake", bpy.context)
        assert ("progress", "Baking: tracing 40%") in log and ("operator", "prt.cancel_bake") in log
        assert ("operator", "prt.bake") not in log
        assert bpy.ops.prt.cancel_bake() == {"FINISHED"} and bake_mod.running_bake()["cancel"]
    finally:
        bake_mod._RUNNING.clear()


def test_adjust_last_operation_offers_no_bake_settings(demo):
    """Issue 21: with REGISTER + UNDO every tweak in the redo panel re-ran the whole bake
    synchronously; the redo panel now only says where the settings are."""
    log = []
    bpy.types.PRT_OT_bake.draw(type("Op", (), {"layout": StubLayout(log)})(), bpy.context)
    assert [kind for kind, _ in log] == ["label"] and "sidebar" in log[0][1]


def test_blender_presets_apply_the_table_and_save_the_users_own(scene, addon):
    """Issue 21: Blender's preset machinery — the shipped presets (read-only, from the table) set
    the scene's settings; *Add Bake Preset* saves the user's quality settings (never the object
    fixes) to their own presets, which bring them back."""
    import os

    table = addon.sub("prt_addon.settings")
    found = {os.path.basename(p): p for d in bpy.utils.preset_paths("prt_bake/bake")
             for p in (os.path.join(d, f) for f in os.listdir(d))}
    assert {"Preview.py", "Production.py", "Interreflected.py"} <= set(found)
    bake = scene.prt.bake
    bpy.ops.script.execute_preset(filepath=found["Production.py"], menu_idname="PRT_PT_bake_presets")
    assert (bake.degree, bake.samples) == (3, 1024)
    bake.samples, bake.seed, bake.apply_modifiers = 96, 7, True
    assert bpy.ops.prt.bake_preset_add(name="My Look") == {"FINISHED"}
    mine = bpy.utils.preset_find("My_Look", "prt_bake/bake")
    text = open(mine).read()
    assert "bake.samples = 96" in text and "apply_modifiers" not in text  # the fixes stay per bake
    assert all(f"bake.{name} =" in text for name in table.PRESET_SETTINGS)
    bake.samples, bake.seed = 16, 0
    bpy.ops.script.execute_preset(filepath=mine, menu_idname="PRT_PT_bake_presets")
    assert (bake.samples, bake.seed) == (96, 7)


def test_labels_reports_and_the_bake_log_speak_plain_words(demo, capfd):
    """Issue 36: what the panel shows, what operators report and the Last Bake log avoid jargon
    (the precise term may follow in parentheses), as the settings' descriptions do
    (test_plain_words). It showed ``L=2``, "noise ≈ 4.8% RMS", "self-occlusion not tested: the
    proof would cost…"."""
    import re

    from bpy_scenes import JARGON

    scene, monkey, plane = demo
    texts = []
    bpy.ops.prt.predict(mode="SHADOWED", samples=16)
    for kw in (dict(mode="SHADOWED", samples=16), dict(mode="INTERREFLECTED", samples=16),
               dict(mode="GLOSSY", samples=16), dict(mode="SHADOWED", samples=600)):
        bpy.ops.prt.bake(**kw)
        texts += [text for kind, text in _draw_all() if kind in ("label", "button")]
    texts += capfd.readouterr().out.splitlines()
    spoken = [t for t in texts if t and not re.match(r"^\d\d:\d\d\.\d+ ", t)]  # Blender's own log lines
    assert len(spoken) > 30
    jargon = [t for t in spoken if JARGON.search(re.sub(r"\([^)]*\)", "", t))]  # parentheses may be precise
    assert not jargon, "\n".join(jargon)

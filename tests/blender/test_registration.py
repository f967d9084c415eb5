"""The extension installs from a developer repository, registers, and unregisters cleanly."""

import bpy

OUR_TYPES = ("PRT_OT_project_world", "PRT_OT_project_cubemap", "PRT_PT_environment")


def _handler_lists():
    return {name: getattr(bpy.app.handlers, name) for name in dir(bpy.app.handlers)
            if not name.startswith("_") and isinstance(getattr(bpy.app.handlers, name), list)}


def _handler_counts():
    return {name: len(funcs) for name, funcs in _handler_lists().items()}


def _our_handlers(module_name):
    return [f"{name}: {f}" for name, funcs in _handler_lists().items() for f in funcs
            if getattr(f, "__module__", "").startswith(module_name)]


def test_enabled_registers_everything(addon, scene):
    assert addon.module_name in bpy.context.preferences.addons
    for name in OUR_TYPES:
        assert hasattr(bpy.types, name), name
    assert scene.prt.degree == 2
    assert bpy.types.Scene.bl_rna.properties.get("prt") is not None


def test_disable_enable_leaves_nothing_stale(addon):
    import addon_utils  # importable once bpy is (it lives in Blender's scripts/modules)

    handlers_before = _handler_counts()
    addon_utils.disable(addon.module_name, default_set=True)
    try:
        for name in OUR_TYPES:
            assert not hasattr(bpy.types, name), f"{name} still registered after disable"
        assert bpy.types.Scene.bl_rna.properties.get("prt") is None
        assert _our_handlers(addon.module_name) == [], "handlers left behind after disable"
    finally:
        errors = []
        addon_utils.enable(addon.module_name, default_set=True, handle_error=errors.append)
        assert not errors
    for name in OUR_TYPES:
        assert hasattr(bpy.types, name)
    assert _handler_counts() == handlers_before, "re-enabling duplicated app handlers"


def test_installed_code_is_the_checkout(addon):
    from pathlib import Path

    assert Path(addon.module.__file__).resolve().parent == Path(__file__).resolve().parents[2]

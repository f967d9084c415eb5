"""A newcomer's first hour (issue 36): the first bake shows something, every path to a bake uses
the scene's settings, presets are consistent, and Predict Cost does bounded work."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, uniform_world


@pytest.fixture
def light(addon):
    return addon.sub("operators.show.light_state")


def _meta(addon, obj):
    return addon.sub("operators.store.vertex_attributes").read_meta(obj.data)


def test_the_first_bake_projects_the_world_and_turns_the_display_on(scene, light, capfd):
    """No environment yet: the bake projects the World at its degree and shows it (it said "no
    environment yet" and left the display off)."""
    uniform_world(scene, (0.8, 0.9, 1.0))
    monkey = add_mesh("monkey")
    select_only(monkey)
    assert not scene.prt.environments and not scene.prt.display
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=3, samples=16) == {"FINISHED"}
    out = capfd.readouterr().out
    assert "World 'Uniform' projected at degree 3 to light it" in out and "PRT Display turned on" in out
    env = light.active_environment(scene)
    assert env.degree == 3 and scene.prt.degree == 3 and scene.prt.display
    L = light.current_light(scene)
    # a constant sky: only the constant term, 2√π × the radiance (channel by channel)
    np.testing.assert_allclose(L[0], 2 * np.sqrt(np.pi) * np.array([0.8, 0.9, 1.0]), rtol=1e-3)
    assert np.allclose(L[1:], 0.0, atol=1e-4)


def test_no_world_shows_the_bake_under_a_white_sky(scene, light, capfd):
    scene.world = None
    grid = add_mesh("grid")
    select_only(grid)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=8) == {"FINISHED"}
    assert "the scene has no World: shown under a white sky" in capfd.readouterr().out
    assert light.active_environment(scene).name == "White sky" and scene.prt.display
    assert light.current_light(scene)[0, 0] == pytest.approx(2 * np.sqrt(np.pi), rel=1e-3)


def test_project_world_after_a_bake_turns_the_display_on(scene):
    scene.world = None
    grid = add_mesh("grid")
    select_only(grid)
    bpy.ops.prt.bake(mode="SHADOWED", samples=8)
    scene.prt.display = False
    uniform_world(scene)
    assert bpy.ops.prt.project_world() == {"FINISHED"} and scene.prt.display


@pytest.mark.parametrize("preset", ["Preview", "Production", "Interreflected"])
def test_every_preset_bakes_without_a_degree_warning_and_the_operator_uses_the_scene(scene, addon, light,
                                                                                     preset, capfd):
    """A preset applied, then ``bpy.ops.prt.bake()`` with no arguments (F3, the Object menu, a
    script) bakes the preset's settings (it baked the operator's defaults: degree 2, 256 samples);
    the Production preset's degree 3 re-projects the degree-2 World (it warned of a mismatch)."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    assert light.active_environment(scene).degree == 2
    bpy.ops.prt.bake_preset(preset=preset)
    want = addon.sub("prt_addon.settings").PRESETS[preset][1]
    want = dict(want, samples=min(want["samples"], 64))
    scene.prt.bake.samples = want["samples"]  # kept small for the test; still the scene's, not the default
    cube = add_mesh("cube", size=0.5, location=(0, 0, 0.25))
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=3)
    select_only(cube, floor)
    capfd.readouterr()
    assert bpy.ops.prt.bake() == {"FINISHED"}
    out = capfd.readouterr().out
    meta = _meta(addon, cube)
    assert (meta.mode, meta.degree, meta.samples) == (want["mode"], want["degree"], want["samples"])
    assert "finer bands stay dark" not in out
    assert light.active_environment(scene).degree >= want["degree"]


def test_explicit_arguments_still_win_and_are_not_remembered(scene, addon):
    uniform_world(scene)
    cube = add_mesh("cube")
    select_only(cube)
    scene.prt.bake.samples = 24
    bpy.ops.prt.bake(samples=8, mode="UNSHADOWED")
    assert _meta(addon, cube).samples == 8
    bpy.ops.prt.bake()  # not the 8 of the last call: the scene's 24
    assert _meta(addon, cube).samples == 24 and _meta(addon, cube).mode == scene.prt.bake.mode


def test_predict_on_a_200k_vertex_mesh_traces_a_bounded_pilot(scene, addon):
    """Predict Cost does work bounded by what it predicts, not by the vertex count: ≤ 256 pilot
    vertices and ≤ 5% of the predicted bake's rays (it took 40.9 s for a 45 s bake before)."""
    uniform_world(scene)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=450, y_subdivisions=450, size=10)  # 203,401 vertices
    grid = bpy.context.active_object
    cube = add_mesh("cube", size=1.0, location=(0, 0, 1.0))
    select_only(grid, cube)
    cfg = addon.sub("prt_addon.settings").check(dict(mode="SHADOWED", samples=256))
    bake = addon.sub("operators.bake")
    job, params, _ = bake.prepare(bpy.context, [grid, cube], cfg, dry_run=True)
    pred = bake.bake_job.predict_job(job, params)
    assert len(grid.data.vertices) > 200_000 and pred.rays > 0
    assert pred.pilot_vertices <= 256
    assert pred.pilot_rays <= 0.05 * pred.rays, (pred.pilot_rays, pred.rays)


def test_the_extension_command_help_exits_0(addon, capsys):
    """``blender -c prt_bake --help`` (the command's ``execute``) prints every option and returns 0,
    as ``operators/batch.py --help`` does (B30)."""
    cli = addon.sub("operators.cli")
    try:
        code = cli.execute(["--help"])
    except SystemExit as stop:  # argparse's own exit, were it to escape
        code = stop.code
    assert code == 0
    assert "--target-error" in capsys.readouterr().out

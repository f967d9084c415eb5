"""Reading the scene's World: constant colour, image, Mapping rotation, render fallback, errors."""

import math

import bpy
import numpy as np
import pytest


@pytest.fixture
def world_mod(addon):
    return addon.sub("operators.scene.world_light")


@pytest.fixture
def core(addon):
    return addon.sub("prt_addon.envmap")


def _new_world(scene):
    world = bpy.data.worlds.new("PRT test world")
    scene.world = world
    return world, world.node_tree


def _env_world(scene, image_path, strength=1.0):
    world, nt = _new_world(scene)
    bg = nt.nodes["Background"]
    bg.inputs["Strength"].default_value = strength
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(image_path))
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    return world, nt, env


def test_constant_colour_world(scene, world_mod):
    world, nt = _new_world(scene)
    bg = nt.nodes["Background"]
    bg.inputs["Color"].default_value = (0.2, 0.5, 1.0, 1.0)
    bg.inputs["Strength"].default_value = 2.0
    light = world_mod.world_light(scene, 3)
    assert light.source == "constant"
    np.testing.assert_allclose(light.coeffs[0], 2 * math.sqrt(math.pi) * np.array([0.4, 1.0, 2.0]),
                               rtol=1e-6)
    assert np.all(light.coeffs[1:] == 0)


def test_image_world_matches_core_projection_of_the_file(scene, world_mod, core, bundled_hdri):
    path = bundled_hdri("forest")
    _env_world(scene, path, strength=1.5)
    light = world_mod.world_light(scene, 4)
    assert light.source == "image"
    expect = core.project_equirect(core.load_image(path).pixels, 4) * 1.5
    np.testing.assert_allclose(light.coeffs, expect, rtol=1e-6, atol=1e-6 * np.abs(expect).max())


def test_mapping_rotation_equals_pre_rotated_image(scene, world_mod, core, bundled_hdri):
    path = bundled_hdri("courtyard")
    world, nt, env = _env_world(scene, path)
    mapping = nt.nodes.new("ShaderNodeMapping")
    coord = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.pi / 2)
    light = world_mod.world_light(scene, 4)
    px = core.load_image(path).pixels
    # L'(d) = L(Rz(90°) d): column j of the new image is column j − W/4 of the old one.
    rolled = core.project_equirect(np.roll(px, px.shape[1] // 4, axis=1), 4)
    # Blender stores the Euler→matrix in float32 (cos 90° ≈ 4e-8): that is the accuracy.
    np.testing.assert_allclose(light.coeffs, rolled, atol=1e-6 * np.abs(rolled).max())
    unrotated = core.project_equirect(px, 4)
    assert np.abs(unrotated - rolled).max() > 0.05 * np.abs(rolled).max()  # rotation mattered


def test_texture_type_mapping_is_the_inverse(scene, world_mod, core, bundled_hdri):
    path = bundled_hdri("courtyard")
    world, nt, env = _env_world(scene, path)
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.vector_type = "TEXTURE"
    coord = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.pi / 2)
    light = world_mod.world_light(scene, 2)
    px = core.load_image(path).pixels
    rolled = core.project_equirect(np.roll(px, -px.shape[1] // 4, axis=1), 2)
    np.testing.assert_allclose(light.coeffs, rolled, atol=1e-6 * np.abs(rolled).max())


@pytest.mark.slow
def test_unrecognised_world_is_rendered_and_agrees(scene, world_mod, core, bundled_hdri):
    path = bundled_hdri("sunset")
    world, nt, env = _env_world(scene, path)
    mix = nt.nodes.new("ShaderNodeMixRGB")  # any node we do not parse forces the render path
    mix.inputs["Fac"].default_value = 0.0
    nt.links.new(env.outputs["Color"], mix.inputs["Color1"])
    nt.links.new(mix.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    light = world_mod.world_light(scene, 2, render_size=128, render_samples=16)
    assert light.source == "render"
    expect = core.project_equirect(core.load_image(path).pixels, 2)
    err = np.abs(light.coeffs - expect).max() / np.abs(expect[0]).max()
    assert err < 0.03, err


def test_srgb_byte_image_colour_space_is_honoured(scene, world_mod, tmp_path):
    img = bpy.data.images.new("srgb_env", 8, 4, alpha=False)
    img.colorspace_settings.name = "sRGB"
    values = np.zeros((4, 8, 4), np.float32)
    values[..., :3] = 0.5
    values[..., 3] = 1
    img.pixels.foreach_set(values.ravel())
    path = tmp_path / "srgb_env.png"
    img.filepath_raw = str(path)
    img.file_format = "PNG"
    img.save()
    loaded = bpy.data.images.load(str(path))
    px = world_mod.image_pixels(loaded)
    # a byte of 128/255 in sRGB is 0.2158 linear (within one 8-bit step)
    assert abs(float(px.mean()) - 0.2158) < 3e-3
    loaded.colorspace_settings.name = "Non-Color"
    assert abs(float(world_mod.image_pixels(loaded).mean()) - 0.5) < 3e-3


def test_no_world_is_a_clear_error(scene, world_mod):
    scene.world = None
    with pytest.raises(world_mod.WorldError, match="no World"):
        world_mod.world_light(scene, 2)


def test_missing_image_is_a_clear_error_through_the_operator(scene, tmp_path):
    world, nt = _new_world(scene)
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.new("gone", 4, 4)
    env.image.source = "FILE"
    env.image.filepath = str(tmp_path / "gone.exr")
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    before = len(scene.prt.environments)
    with pytest.raises(RuntimeError, match="cannot be loaded"):
        bpy.ops.prt.project_world()
    assert len(scene.prt.environments) == before


def test_project_world_operator_stores_an_environment(scene):
    world, nt = _new_world(scene)
    nt.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    scene.prt.degree = 3
    assert bpy.ops.prt.project_world() == {"FINISHED"}
    env = scene.prt.environments[scene.prt.active_environment]
    assert env.name == world.name and env.degree == 3
    c = env.get_coeffs()
    assert c.shape == (16, 3) and c[0, 0] == pytest.approx(2 * math.sqrt(math.pi))
    assert bpy.ops.prt.project_world() == {"FINISHED"}  # re-projecting replaces, never duplicates
    assert len(scene.prt.environments) == 1

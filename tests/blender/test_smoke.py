"""Install + bake + node-group smoke test; also the one the Blender 4.2 LTS CI step runs."""

import bpy
import numpy as np
from bpy_scenes import add_mesh, new_material, select_only, uniform_world


def test_install_bake_and_node_group(scene, addon):
    uniform_world(scene, (0.4, 0.6, 0.8))
    assert bpy.ops.prt.project_world() == {"FINISHED"}
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=4)
    monkey = add_mesh("monkey", location=(0, 0, 1))
    mat = new_material("Paint")
    monkey.data.materials.append(mat)
    select_only(plane, monkey)
    for mode in ("UNSHADOWED", "SHADOWED", "INTERREFLECTED"):
        assert bpy.ops.prt.bake(mode=mode, degree=2, samples=32) == {"FINISHED"}
    T, meta = addon.sub("operators").read_transport(plane)
    assert T.shape == (len(plane.data.vertices), 9, 3) and np.all(np.isfinite(T))
    shade = addon.sub("prt_addon.shading").shade
    light = addon.sub("operators.show.light_state").current_light(scene, 9)
    s = shade(T, light)
    assert np.all(s >= 0) and s.mean() > 0.1
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    group = bpy.data.node_groups["PRT Shading L2 RGB"]
    assert len([n for n in group.nodes if n.bl_idname == "ShaderNodeAttribute"
                and n.attribute_type == "GEOMETRY"]) == 7
    np.testing.assert_allclose(addon.sub("shaders.nodes").read_light_values(scene, 9), light, rtol=1e-6, atol=1e-7)
    assert monkey.material_slots[0].material.name == "Paint PRT"
    assert bpy.ops.prt.remove_shading() == {"FINISHED"}
    assert monkey.material_slots[0].material == mat


def test_texel_bake_and_its_node_groups(scene, addon):
    """Per texel (also under 4.2 LTS): the image, its atlas layout and the render wiring."""
    uniform_world(scene)
    assert bpy.ops.prt.project_world() == {"FINISHED"}
    plane = add_mesh("plane", size=2.0)
    add_mesh("cube", size=0.5, location=(0, 0, 0.6))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=32, target="TEXELS", resolution=16) == {"FINISHED"}
    T, valid, meta = addon.sub("operators").read_texel_transport(plane)
    assert T.shape == (16, 16, 9) and valid.all() and meta["domain"] == "TEXEL"
    white = 2.0 * np.sqrt(np.pi) * T[..., 0]
    assert white.min() < 0.9 < white.max() <= 1.0 + 1e-4  # the cube's shadow, and open floor
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    tree = plane.material_slots[0].material.node_tree
    source = tree.nodes["PRT Texels"]
    assert source.node_tree.name == "PRT Texels Plane"
    tiles = [n for n in source.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"]
    assert len(tiles) == 3 and {n.image.name for n in tiles} == {"PRT Plane"}  # one image: one sampler
    assert all(link.to_node.name == "PRT Shading" for out in source.outputs for link in out.links)
    assert bpy.ops.prt.remove_shading() == {"FINISHED"}

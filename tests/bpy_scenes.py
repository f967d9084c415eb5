"""Small bpy scene builders and reference renderers shared by the Blender tests."""

import re

import bpy
import numpy as np

# words artists should not meet outside parentheses (tests of descriptions, labels and reports)
JARGON = re.compile(r"\bSH\b|\bRMS\b|\bQMC\b|\bL=|σ|\bcolour\b", re.I)


def new_world(name):
    world = bpy.data.worlds.new(name)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True  # 4.2 LTS creates Worlds without a node tree
    return world


def new_material(name):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    return mat


def uniform_world(scene, rgb=(1.0, 1.0, 1.0), strength=1.0):
    world = new_world("Uniform")
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*rgb, 1.0)
    bg.inputs["Strength"].default_value = strength
    scene.world = world
    return world


def image_world(scene, path, name="Image world"):
    world = new_world(name)
    nt = world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(path), check_existing=True)
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    scene.world = world
    return world, env


def add_mesh(kind: str, **kwargs):
    """Add a primitive (``'plane'``, ``'uv_sphere'``, ``'monkey'``, ``'cube'``) and return it."""
    getattr(bpy.ops.mesh, f"primitive_{kind}_add")(**kwargs)
    return bpy.context.active_object


def smooth_suzanne(level: int, location=(0.0, 0.0, 1.0)):
    """Suzanne with a Subdivision modifier of ``level`` applied (topology baked in), shaded smooth."""
    monkey = add_mesh("monkey", location=location)
    if level:
        mod = monkey.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = level
        bpy.ops.object.modifier_apply(modifier=mod.name)
    bpy.ops.object.shade_smooth()
    return monkey


def in_new_collection(obj, name: str):
    """Move ``obj`` into a new collection ``name`` under the scene's (as artists group props)."""
    holder = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(holder)
    for c in obj.users_collection:
        c.objects.unlink(obj)
    holder.objects.link(obj)
    return holder


def select_only(*objs):
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0] if objs else None


def world_triangles(objects):
    """Evaluated world-space vertices, triangles and per-object vertex offsets."""
    deps = bpy.context.evaluated_depsgraph_get()
    verts, tris, offsets, n = [], [], [], 0
    for obj in objects:
        ev = obj.evaluated_get(deps)
        me = ev.data
        me.calc_loop_triangles()
        v = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", v)
        t = np.empty(len(me.loop_triangles) * 3, np.int32)
        me.loop_triangles.foreach_get("vertices", t)
        M = np.array(ev.matrix_world)
        verts.append(v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3])
        tris.append(t.reshape(-1, 3) + n)
        offsets.append(n)
        n += len(me.vertices)
    return np.vstack(verts), np.vstack(tris), offsets


def top_view_reference(verts, tris, vertex_colors, half_size, W, H, rows_top_down=True):
    """What an orthographic top view (looking down −Z over [−s, s]²) shows at pixel centres.

    Casts one ray per pixel centre with embreex and interpolates the per-vertex colours (or any
    per-vertex values (V, C)) with the hit's barycentrics — an exact rasteriser for Gouraud
    shading. Returns (colour (H,W,C),
    mask of pixels whose ray and all 8 neighbours hit, i.e. away from silhouettes).
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    xs = ((np.arange(W) + 0.5) / W * 2 - 1) * half_size
    ys = ((np.arange(H) + 0.5) / H * 2 - 1) * half_size
    if rows_top_down:
        ys = ys[::-1]
    X, Y = np.meshgrid(xs, ys)
    origins = np.stack([X.ravel(), Y.ravel(), np.full(X.size, 100.0)], 1).astype(np.float32)
    dirs = np.tile(np.float32([0, 0, -1]), (X.size, 1))
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, verts[tris].astype(np.float32))
    hit = scene.run(origins, dirs, output=1)
    prim = hit["primID"]
    u, v = hit["u"].astype(np.float64), hit["v"].astype(np.float64)
    ok = prim >= 0
    t = tris[np.where(ok, prim, 0)]
    c = ((1 - u - v)[:, None] * vertex_colors[t[:, 0]] + u[:, None] * vertex_colors[t[:, 1]]
         + v[:, None] * vertex_colors[t[:, 2]])
    c[~ok] = 0
    ok = ok.reshape(H, W)
    inner = ok.copy()
    inner[1:-1, 1:-1] = np.all([np.roll(np.roll(ok, dy, 0), dx, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                               axis=0)[1:-1, 1:-1]
    inner[[0, -1], :] = False
    inner[:, [0, -1]] = False
    return c.reshape(H, W, -1), inner


def _cycles_for_baking(scene, samples, bounces):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = bounces
    scene.cycles.diffuse_bounces = bounces
    scene.cycles.glossy_bounces = 0
    scene.cycles.transmission_bounces = 0


def cycles_vertex_bake(scene, obj, passes, samples, bounces=3):
    """Cycles DIFFUSE bake (no COLOR pass: irradiance/π) of ``obj``'s vertices → (V, 3)."""
    _cycles_for_baking(scene, samples, bounces)
    attr = obj.data.color_attributes.new("cycles_ref", "FLOAT_COLOR", "POINT")
    obj.data.color_attributes.active_color = attr
    select_only(obj)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter=passes, target="VERTEX_COLORS")
    buf = np.empty(len(obj.data.vertices) * 4, np.float32)
    obj.data.color_attributes["cycles_ref"].data.foreach_get("color", buf)
    obj.data.color_attributes.remove(obj.data.color_attributes["cycles_ref"])
    return buf.reshape(-1, 4)[:, :3].astype(np.float64)


def cycles_image_bake(scene, obj, passes, samples, resolution, bounces=3):
    """Cycles DIFFUSE bake (no COLOR pass: irradiance/π) of ``obj`` through its active UV map into a
    ``resolution``² float image → (H, W, 3), row 0 at the bottom (Blender's pixel order), and which
    texels Cycles wrote (margin 0: the others keep the image's initial −1)."""
    _cycles_for_baking(scene, samples, bounces)
    scene.render.bake.margin = 0
    image = bpy.data.images.new("cycles_ref", resolution, resolution, float_buffer=True)
    image.pixels.foreach_set(np.full(resolution * resolution * 4, -1.0, np.float32))
    mat = obj.active_material
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    select_only(obj)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter=passes, target="IMAGE_TEXTURES", margin=0)
    buf = np.empty(resolution * resolution * 4, np.float32)
    image.pixels.foreach_get(buf)
    mat.node_tree.nodes.remove(node)
    bpy.data.images.remove(image)
    rgb = buf.reshape(resolution, resolution, 4)[..., :3].astype(np.float64)
    return rgb, rgb.min(axis=2) >= 0.0


def _tree_state(tree):
    if tree is None:
        return None
    nodes = []
    for n in sorted(tree.nodes, key=lambda n: n.name):
        values = []
        for s in n.inputs:
            if hasattr(s, "default_value") and not s.is_linked:
                v = s.default_value
                values.append(tuple(v) if hasattr(v, "__len__") else v)
        nodes.append((n.name, n.bl_idname, tuple(values)))
    links = sorted((lk.from_node.name, lk.from_socket.identifier, lk.to_node.name, lk.to_socket.identifier)
                   for lk in tree.links)
    return tuple(nodes), tuple(links)


def blend_state():
    """Everything a failed operator must leave untouched: attributes (bytes), custom properties,
    materials and their node trees, material slots, worlds and their node trees."""
    meshes = {}
    for me in bpy.data.meshes:
        attrs = []
        for a in me.attributes:
            key = {"FLOAT_COLOR": ("color", 4), "BYTE_COLOR": ("color", 4), "FLOAT_VECTOR": ("vector", 3),
                   "FLOAT2": ("vector", 2), "FLOAT": ("value", 1), "INT": ("value", 1)}.get(a.data_type)
            if key is None:
                attrs.append((a.name, a.domain, a.data_type))
                continue
            buf = np.empty(len(a.data) * key[1], np.float64)
            a.data.foreach_get(key[0], buf)
            attrs.append((a.name, a.domain, a.data_type, buf.tobytes()))
        meshes[me.name] = (tuple(attrs), tuple(sorted(me.keys())), tuple(m.name if m else None for m in me.materials))
    return {
        "meshes": meshes,
        "materials": {m.name: _tree_state(m.node_tree) for m in bpy.data.materials},
        "slots": {o.name: tuple(s.material.name if s.material else None for s in o.material_slots)
                  for o in bpy.data.objects},
        "worlds": {w.name: _tree_state(w.node_tree) for w in bpy.data.worlds},
        "scene_world": bpy.context.scene.world.name if bpy.context.scene.world else None,
    }


def _props(idblock) -> tuple:
    """An ID's custom properties as plain values (ID references by name)."""
    out = []
    for key in sorted(idblock.keys()):
        value = idblock[key]
        value = value.to_dict() if hasattr(value, "to_dict") else value
        value = value.name if isinstance(value, bpy.types.ID) else value
        out.append((key, repr(value.to_list() if hasattr(value, "to_list") else value)))
    return tuple(out)


def file_state():
    """:func:`blend_state` and everything else a change to user data could leave behind: every
    datablock's name and custom properties, geometry sizes, UV maps, shape keys, modifiers, object
    data, selection and the active object, images' pixels, node groups, texts, scene properties."""
    state = blend_state()
    images = {}
    for im in bpy.data.images:
        buf = np.empty(len(im.pixels), np.float32) if im.has_data else np.empty(0, np.float32)
        if im.has_data:
            im.pixels.foreach_get(buf)
        images[im.name] = (tuple(im.size), buf.tobytes(), _props(im))
    layer = bpy.context.view_layer
    state.update(
        mesh_props={m.name: (_props(m), len(m.vertices), len(m.loops), tuple(u.name for u in m.uv_layers),
                             m.uv_layers.active.name if m.uv_layers.active else None,
                             tuple(k.name for k in m.shape_keys.key_blocks) if m.shape_keys else ())
                    for m in bpy.data.meshes},
        objects={o.name: (o.data.name if o.data else None, _props(o), tuple((m.name, m.type) for m in o.modifiers),
                          o.select_get(), layer.objects.active == o, tuple(o.matrix_world.col[3]))
                 for o in bpy.data.objects},
        images=images, node_groups=sorted(g.name for g in bpy.data.node_groups),
        texts={t.name: t.as_string() for t in bpy.data.texts},
        material_props={m.name: _props(m) for m in bpy.data.materials},
        world_props={w.name: _props(w) for w in bpy.data.worlds},
        scenes={sc.name: _props(sc) for sc in bpy.data.scenes})
    return state


def sphere_grid(count: int, radius: float = 0.4):
    """A fresh scene of ``count`` ico spheres (42 vertices) on a unit grid resting on z = 0,
    lit by a projected uniform World, all selected (the many-objects scene)."""
    import math

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    bpy.ops.prt.project_world()
    side = math.ceil(math.sqrt(count))
    spheres = []
    for i in range(count):
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=radius, location=(i % side, i // side, radius))
        spheres.append(bpy.context.active_object)
    select_only(*spheres)
    return spheres


def prt_attributes(path):
    """Open ``path`` and return every mesh's PRT attributes: object name → attribute name →
    (rows, 4) array (for comparing bakes bit for bit)."""
    import numpy as np

    bpy.ops.wm.open_mainfile(filepath=str(path))
    return {o.name: {a.name: np.array([d.color[:] for d in a.data]) for a in o.data.attributes
                     if a.name.startswith("_prt_")} for o in bpy.data.objects if o.type == "MESH"}


def two_material_islands(materials):
    """One mesh of two separate 8×8 grids side by side (no shared vertices), the left one with
    material slot 0, the right one slot 1; ``materials`` = two (roughness, metallic, base colour).
    Returns the object and each vertex's slot."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=8, y_subdivisions=8, size=1.4, location=(-0.75, 0, 0))
    left = bpy.context.active_object
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=8, y_subdivisions=8, size=1.4, location=(0.75, 0, 0))
    right = bpy.context.active_object
    for obj, (rough, metal, base) in zip((left, right), materials):
        mat = new_material(f"Paint {rough}")
        p = mat.node_tree.nodes["Principled BSDF"]
        p.inputs["Roughness"].default_value, p.inputs["Metallic"].default_value = rough, metal
        p.inputs["Base Color"].default_value = (*base, 1.0)
        obj.data.materials.append(mat)
    select_only(left, right)
    bpy.ops.object.join()  # the active (left) object keeps its transform; slots 0 (left), 1 (right)
    obj = bpy.context.active_object
    slot = np.zeros(len(obj.data.vertices), np.int64)
    for poly in obj.data.polygons:
        slot[list(poly.vertices)] = poly.material_index
    return obj, slot


def glossy_light(M, T, light):
    """The CPU reference of a glossy bake's display under ``light`` (K, 3): the incident radiance
    ``M·L`` (V, 3K) and the diffuse ``T·L`` (V, 3) — per channel where the bake has bounced light
    (M (V, K, K, 3), T (V, K, 3)), else the one matrix and vector for every channel."""
    M, T, light = (np.asarray(x, np.float64) for x in (M, T, light))
    incident = np.einsum("vijc,jc->vic", M, light) if M.ndim == 4 else M @ light
    diffuse = np.einsum("vkc,kc->vc", T, light) if T.ndim == 3 else T @ light
    return incident.reshape(M.shape[0], -1), diffuse


COPPER = (0.95, 0.64, 0.54)


def copper_plane_under_sphere():
    """A 3 m plane of copper (Principled metallic, roughness 0.7) under a sphere (default material:
    it shadows the plane and bounces light onto it), the plane selected; → the plane."""
    add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.4, location=(0.3, -0.2, 0.6))
    bpy.ops.object.shade_smooth()
    plane = add_mesh("plane", size=3)
    copper = new_material("Copper")
    p = copper.node_tree.nodes["Principled BSDF"]
    p.inputs["Metallic"].default_value, p.inputs["Roughness"].default_value = 1.0, 0.7
    p.inputs["Base Color"].default_value = (*COPPER, 1.0)
    plane.data.materials.append(copper)
    select_only(plane)
    return plane


def texel_glossy_from_above(addon, obj, light, uv, nearest=False) -> np.ndarray:
    """The CPU's glossy radiance (N, 3) of ``obj``'s glossy texel bake at ``uv`` (N, 2) seen from
    straight above (normal and view +Z; its material copper): the kept matrices read back and
    reconstructed, the light applied, sampled at ``uv`` — not the light handler's code."""
    cpca, glossy, bounce = (addon.sub(f"prt_addon.{m}") for m in ("cpca", "glossy", "glossy_bounce"))
    T, comp, _, meta = addon.sub("operators.store.texel_images").read_texel_glossy(obj)
    R, K = meta.resolution, meta.K
    kept = cpca.vector_matrices(comp.reconstruct(), K, meta.rgb).astype(np.float32)
    incident = (bounce.apply(bounce.unpack_rgb(kept, K), light) if meta.rgb else
                glossy.apply(glossy.unpack_symmetric(kept, K), light)).reshape(R, R, 3 * K)
    lit = np.einsum("hwkc,kc->hwc", T, light) if meta.rgb else T @ light
    at = addon.sub("prt_addon.texels").sample(np.concatenate([incident, lit], axis=2), uv, nearest)
    finish = meta.finishes()[0]
    up = np.tile([0.0, 0.0, 1.0], (uv.shape[0], 1))
    return addon.sub("prt_addon.shading").glossy_radiance(at[:, :3 * K].reshape(-1, K, 3), up, up, [finish], None,
                                                          finish.dielectric_weight * np.asarray(COPPER) * at[:, 3 * K:])

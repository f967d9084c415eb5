"""GAMES202 files and cubemap folders: export a bake for the assignment's WebGL viewer, import
its light and cubemaps. Conventions: :mod:`prt_addon.games202`."""

from __future__ import annotations

import os
import tempfile
import uuid

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..prt_addon import envmap, games202, sh
from . import guard, kinds
from .compat import ensure_node_tree
from .kinds import read_transport
from .properties import store_environment
from .scene.geometry import evaluated_mesh
from .show.light_state import apply_light, current_light
from .store.vertex_attributes import is_baked

NORMALISATION_ITEMS = [
    ("games202", "GAMES202", "The assignment's normalisation: transport × π (it omits the 1/π of the irradiance), "
     "so its viewer shows what PRT Bake shows"),
    ("prt_bake", "PRT Bake", "PRT Bake's own normalisation (a unit white sky over an open surface shades 1)"),
]


class OpensFileBrowser:
    """Mixin for operators whose first step is Blender's file browser (their path properties)."""

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


def _export_arrays(obj, meta, T, depsgraph):
    """Vertices, triangles, normals and per-corner transport rows for the GAMES202 files."""
    arrays = evaluated_mesh(obj, depsgraph)
    mono = games202.mono_transport(T)
    return kinds.storage(meta["domain"]).export_arrays(arrays, mono)


class PRT_OT_export_games202(OpensFileBrowser, bpy.types.Operator):
    """Write light.txt, transport.txt and mesh.obj of the active baked object for the GAMES202 viewer \
and precompute"""

    bl_idname = "prt.export_games202"
    bl_label = "Export GAMES202 Files"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", description="Where light.txt, transport.txt "
                              "and mesh.obj are written")
    normalisation: EnumProperty(name="Normalization", items=NORMALISATION_ITEMS, default="games202",
                                description="The brightness scale of the written transport")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or not is_baked(obj):
            cls.poll_message_set("Make a baked mesh the active object")
            return False
        return True

    def execute(self, context):
        obj = context.active_object
        folder = bpy.path.abspath(self.directory)
        if not folder or not os.path.isdir(folder):
            self.report({"ERROR"}, f"export folder {folder!r} does not exist")
            return {"CANCELLED"}
        T, meta = read_transport(obj, part="diffuse")  # GAMES202's files hold the diffuse transport
        light = current_light(context.scene, sh.sh_count(int(meta["degree"])))
        if light is None:
            self.report({"ERROR"}, "no environment projected yet: project the World first")
            return {"CANCELLED"}
        if T.ndim == 3:
            self.report({"WARNING"}, "GAMES202 transport is mono: exporting the mean of the RGB transport")
        verts, tris, normals, per_corner_normals, rows = _export_arrays(obj, meta, T,
                                                                        context.evaluated_depsgraph_get())
        games202.write_light(os.path.join(folder, "light.txt"), light)
        games202.write_transport(os.path.join(folder, "transport.txt"), rows, len(verts), self.normalisation)
        games202.write_obj(os.path.join(folder, "mesh.obj"), verts, tris, normals, per_corner_normals)
        self.report({"INFO"}, f"Wrote light.txt, transport.txt ({len(rows)} corners, {self.normalisation} "
                              f"normalisation) and mesh.obj ({len(verts)} vertices) to {folder}")
        return {"FINISHED"}


KIND_ITEMS = [("UNSHADOWED", "Unshadowed", ""), ("SHADOWED", "Shadowed", ""),
              ("INTERREFLECTED", "Interreflected", "The assignment's biased one-bounce estimator: not physical")]


def _guess_kind(path: str) -> str:
    name = os.path.basename(path).lower()
    return next((k for k, _, _ in KIND_ITEMS if k.lower()[:8] in name), "SHADOWED")


class PRT_OT_import_games202_transport(OpensFileBrowser, bpy.types.Operator):
    """Import a GAMES202 transport.txt onto the active mesh as a PRT bake (rows follow its \
triangles: the assignment's mesh.obj imported into Blender, or the object it was exported from)"""

    bl_idname = "prt.import_games202_transport"
    bl_label = "Import GAMES202 Transport"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", subtype="FILE_PATH", description="The GAMES202 transport.txt")
    filter_glob: StringProperty(default="*.txt", options={"HIDDEN"})
    normalisation: EnumProperty(name="Normalization", items=NORMALISATION_ITEMS, default="games202",
                                description="The brightness scale the file was written in")
    kind: EnumProperty(name="Kind", items=KIND_ITEMS, default="SHADOWED",
                       description="What the file holds (guessed from its name when invoked)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH" or obj.library is not None:
            cls.poll_message_set("Make a local mesh the active object (e.g. the imported mesh.obj)")
            return False
        return True

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        if not self.properties.is_property_set("kind"):
            self.kind = _guess_kind(path)
        obj = context.active_object
        rows = max(len(obj.data.vertices), 3 * sum(len(p.vertices) - 2 for p in obj.data.polygons))
        T_corners, header = games202.read_transport_file(path, self.normalisation, max_rows=rows)
        faces = _triangles(obj)
        if header not in (len(obj.data.vertices), T_corners.shape[0]):
            raise games202.FormatError(f"{os.path.basename(path)} is for a mesh of {header} vertices; "
                                       f"'{obj.name}' has {len(obj.data.vertices)}")
        T, spread = games202.to_vertices(T_corners, faces, len(obj.data.vertices))
        guard.change(lambda: write_imported_bake(obj, T, self.kind, path))
        if spread > 1e-6:
            self.report({"INFO"}, f"corners of one vertex differed by up to {spread:.3g} and were averaged")
        if self.kind == "INTERREFLECTED":
            self.report({"WARNING"}, "the assignment's interreflection is biased (bounce weight 1/n instead of "
                                     "4/n, back faces counted, direct light added again): not physical — "
                                     "bake Interreflected in PRT Bake for the physical result")
        self.report({"INFO"}, f"Imported {os.path.basename(path)} onto '{obj.name}' (degree "
                              f"{sh.degree_of_count(T.shape[1])}, {self.normalisation} normalisation)")
        return {"FINISHED"}


def _triangles(obj):
    """The mesh's triangles in Blender's triangulation order — the order our export writes, and
    the face order of a triangle mesh such as the assignment's mesh.obj imported."""
    me = obj.data
    me.calc_loop_triangles()
    faces = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", faces)
    return faces.reshape(-1, 3)


def write_imported_bake(obj, T, kind: str, path: str) -> None:
    from ..prt_addon import packing
    from ..prt_addon.bake_meta import BakeMeta
    from .store.vertex_attributes import write_transport

    degree = sh.degree_of_count(T.shape[1])
    meta = BakeMeta(mode=kind, degree=degree, rgb=False, attributes=packing.attribute_names(T.shape[1], False),
                    plan=f"imported from GAMES202 file {path}", rows=T.shape[0],
                    bake_id=uuid.uuid4().hex)
    write_transport(obj.data, T.astype(np.float32), meta)


class PRT_OT_import_games202_light(OpensFileBrowser, bpy.types.Operator):
    """Add a GAMES202 light.txt to the environment list"""

    bl_idname = "prt.import_games202_light"
    bl_label = "Import GAMES202 Light"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", subtype="FILE_PATH", description="The GAMES202 light.txt")
    filter_glob: StringProperty(default="*.txt", options={"HIDDEN"})
    reproject: BoolProperty(name="Re-project Its Cubemap", default=True,
                            description="When the cubemap faces lie next to light.txt, project them correctly "
                                        "instead (the assignment's own projection is ~60% off)")

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        try:
            light = games202.read_light(path)
        except (games202.FormatError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        folder = os.path.dirname(path)
        name = os.path.basename(folder) or "GAMES202 light"
        source = f"GAMES202 {path}"
        if self.reproject:
            try:
                faces, _ = envmap.load_cubemap_folder(folder)
            except ValueError:
                faces = None
            if faces is not None:  # the cubemap it came from: project it correctly instead
                light = envmap.project_cubemap(faces, sh.degree_of_count(len(light)))
                source = f"Cubemap {folder} (re-projected instead of {os.path.basename(path)})"
                self.report({"WARNING"}, "re-projected the cubemap folder next to the light file: the assignment's "
                                         "own projection mirrors +X (its face table) and is ~60% off")
            else:
                self.report({"WARNING"}, "if this light.txt was written by the assignment's own cubemap code it is "
                                         "~60% off (its face table mirrors +X): project its cubemap folder instead")
        store_environment(context.scene, name, light, source)
        apply_light(context.scene)
        self.report({"INFO"}, f"Imported '{name}' (degree {sh.degree_of_count(len(light))})")
        return {"FINISHED"}


class PRT_OT_import_cubemap_world(OpensFileBrowser, bpy.types.Operator):
    """Make a World from a cubemap folder (posx … negz): resampled to an equirect image packed in the \
file, so Eevee and Cycles see the same light; also projects it"""

    bl_idname = "prt.import_cubemap_world"
    bl_label = "Cubemap Folder as World"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH",
                              description="Folder with the six faces posx, negx, posy, negy, posz, negz")

    def execute(self, context):
        folder = bpy.path.abspath(self.directory)
        try:
            faces, warnings = envmap.load_cubemap_folder(folder)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        N = faces["posx"].shape[0]
        equi = envmap.cubemap_to_equirect(faces, max(2 * N, 64)).astype(np.float32)
        name = os.path.basename(folder.rstrip("/\\")) or "Cubemap"
        world = guard.change(lambda: _cubemap_world(context.scene, name, equi))
        degree = context.scene.prt.degree
        store_environment(context.scene, world.name, envmap.project_cubemap(faces, degree), f"Cubemap {folder}")
        apply_light(context.scene)
        for w in warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"World '{world.name}' from {folder} ({N}×{N} faces)")
        return {"FINISHED"}


def _cubemap_world(scene, name: str, equi):
    """A new World showing the equirect image ``equi`` (packed), made the scene's World."""
    guard.keep_value(scene, "world")
    fd, path = tempfile.mkstemp(suffix=".exr", prefix="prt_cubemap_")
    os.close(fd)
    try:
        envmap.save_image(path, equi)
        image = bpy.data.images.load(path)
        image.name = f"{name} (equirect)"
        image.pack()
    finally:
        os.remove(path)
    world = bpy.data.worlds.new(f"{name} cubemap")
    nt = ensure_node_tree(world)
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    scene.world = world
    return world


classes = (PRT_OT_export_games202, PRT_OT_import_games202_light, PRT_OT_import_games202_transport,
           PRT_OT_import_cubemap_world)

register, unregister = bpy.utils.register_classes_factory(classes)

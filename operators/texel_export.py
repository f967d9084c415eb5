"""``prt.export_texels``: the texel bakes of the selected objects as OpenEXR files.

One file per object, ``<folder>/<object>.exr``: the object's atlas image as it is stored
(:mod:`prt_addon.texels`: RGBA tiles of the float stream and the validity float, rows from the
top as EXR stores them) with its layout in the header — ``prt:layout``, ``prt:degree``,
``prt:rgb``, ``prt:resolution``, ``prt:tiles`` (tile rows × columns), ``prt:pad`` and the whole
bake metadata as JSON in ``prt:meta`` — so another engine can read the tiles without Blender.
"""

from __future__ import annotations

import json
import os

import bpy
import numpy as np
from bpy.props import StringProperty

from ..prt_addon import texels
from .interop import OpensFileBrowser
from .store.texel_images import IMAGE_KEY, has_texel_bake
from .store.texel_images import read_meta as read_texel_meta


def header(meta) -> dict:
    """The ``prt:`` attributes of an exported texel bake."""
    atlas = texels.Atlas(meta.resolution, meta.resolution, meta.texel_floats())
    rows, cols = atlas.grid
    return {"prt:layout": meta.layout, "prt:degree": int(meta.degree), "prt:rgb": int(meta.rgb),
            "prt:resolution": int(meta.resolution), "prt:tiles": f"{rows}x{cols}", "prt:pad": texels.PAD,
            "prt:meta": json.dumps(meta.to_dict())}


def write_exr(path: str, obj) -> None:
    import OpenImageIO as oiio

    meta = read_texel_meta(obj.data)
    image = obj.data[IMAGE_KEY]
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    data = np.ascontiguousarray(pixels.reshape(h, w, 4)[::-1])  # EXR rows run from the top
    spec = oiio.ImageSpec(w, h, 4, oiio.FLOAT)
    for key, value in header(meta).items():
        spec.attribute(key, value)
    out = oiio.ImageOutput.create(path)
    if out is None or not out.open(path, spec) or not out.write_image(data):
        raise ValueError(f"cannot write {path!r}: {oiio.geterror() if out is None else out.geterror()}")
    out.close()


class PRT_OT_export_texels(OpensFileBrowser, bpy.types.Operator):
    """Write the texel bakes of the selected objects as OpenEXR files (the atlas and its layout in the \
header), one per object"""

    bl_idname = "prt.export_texels"
    bl_label = "Export Texel Bakes (EXR)"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", description="Where <object>.exr files are written")

    @classmethod
    def poll(cls, context):
        if not any(has_texel_bake(o) and o.data.get(IMAGE_KEY) is not None for o in context.selected_objects):
            cls.poll_message_set("Select objects baked per texel")
            return False
        return True

    def execute(self, context):
        folder = bpy.path.abspath(self.directory)
        if not folder or not os.path.isdir(folder):
            self.report({"ERROR"}, f"export folder {folder!r} does not exist")
            return {"CANCELLED"}
        done = []
        for obj in context.selected_objects:
            if has_texel_bake(obj) and obj.data.get(IMAGE_KEY) is not None:
                path = os.path.join(folder, f"{bpy.path.clean_name(obj.name)}.exr")
                write_exr(path, obj)
                done.append(os.path.basename(path))
        self.report({"INFO"}, f"Wrote {', '.join(done)} to {folder}")
        return {"FINISHED"}


classes = (PRT_OT_export_texels,)

register, unregister = bpy.utils.register_classes_factory(classes)

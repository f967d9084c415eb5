"""Where a bake's rows live: per vertex, per face corner, per texel — one :class:`Storage` each.

A storage knows its metadata's ``domain``, how many rows a mesh gives it, how a finished bake's
rows are written into the file and how they are checked and drawn; what each row holds is the
bake's :class:`.transfer.Transfer`, which it is handed where that matters.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...prt_addon import texels
from ...shaders import texel_nodes
from ..store import texel_images, vertex_attributes
from . import radiance_streams, texel_radiance


class Storage:
    """The interface; see :data:`VERTICES`, :data:`CORNERS`, :data:`TEXELS`."""

    domain = ""
    meta_key = vertex_attributes.META_KEY

    def read_meta(self, mesh):
        """The checked metadata of ``mesh``'s bake of this storage, or None."""
        return vertex_attributes.read_meta(mesh, self.meta_key)

    def holds(self, mesh) -> bool:
        return self.meta_key in mesh

    def node_rows(self, rows, split):
        """The stored rows of a receiver's bake-node rows (face corners take their node's)."""
        return rows

    def unchanged(self, mesh, count: int, split) -> bool:
        """Does ``mesh`` still have the rows gathered for the bake (checked before writing)?"""
        raise NotImplementedError

    def write(self, obj, rows, matrices, meta, target=None, usable=None, pack=None) -> None:
        """Write a finished bake's ``rows`` (one per bake node) of ``obj``; ``meta`` is the common part;
        ``pack(matrices, K, rgb) → (stream, cluster table or None, metadata fields, log)`` turns its
        stored ``matrices`` into what is kept (the transfer's :meth:`.transfer.Transfer.compressed`)."""
        raise NotImplementedError

    def problem(self, mesh) -> str | None:
        """Why ``mesh``'s bake of this storage cannot be used, or None."""
        raise NotImplementedError

    def render_groups(self, obj, meta, transfer, reports) -> tuple:
        """``(layout group, texel source group or None)`` that render copies of ``obj`` show."""
        raise NotImplementedError

    def viewport_entry(self, obj_eval, scene, meta, transfer):
        """The :class:`.viewport_items.Entry` of ``obj_eval``'s bake, or why it cannot be drawn (str)."""
        raise NotImplementedError


class AttributeStorage(Storage):
    """Mesh attributes, one row per element of an attribute domain (:mod:`..store.vertex_attributes`)."""

    def __init__(self, domain: str):
        self.domain = domain

    def rows(self, mesh) -> int:
        return vertex_attributes.domain_size(mesh, self.domain)

    def drawn_corners(self, arrays):
        """``(stored row, normal)`` of each drawn triangle corner where the rows are per corner, else None."""
        return None

    def unchanged(self, mesh, count: int, split) -> bool:
        return self.rows(mesh) == count

    def write(self, obj, rows, matrices, meta, target=None, usable=None, pack=None) -> None:
        table = None
        if matrices is not None and pack is not None:
            matrices, table, fields, note = pack(matrices, meta.K, meta.rgb)
            meta = dataclasses.replace(meta, plan=meta.plan + note, **fields)
        vertex_attributes.write_transport(obj.data, rows, dataclasses.replace(meta, rows=rows.shape[0]), matrices,
                                          table)

    def problem(self, mesh) -> str | None:
        return vertex_attributes.meta_problem(mesh)

    def render_groups(self, obj, meta, transfer, reports) -> tuple:
        return transfer.render_group(obj, meta, reports), None

    def viewport_entry(self, obj_eval, scene, meta, transfer):
        if any(n not in obj_eval.data.attributes for n in meta.attributes):
            return "its baked attributes are missing from the evaluated mesh (a modifier removed them)"
        return transfer.viewport_entry(obj_eval, scene, meta, self)

    def export_arrays(self, arrays, mono) -> tuple:
        """GAMES202 export: ``(verts, tris, normals, per_corner, rows per triangle corner)``."""
        return arrays.verts, arrays.tris, arrays.normals, False, mono[arrays.tris.reshape(-1)]


class CornerStorage(AttributeStorage):
    """Face-corner attributes: meshes with hard edges, a row per (vertex, corner normal) node."""

    def __init__(self):
        super().__init__("CORNER")

    def node_rows(self, rows, split):
        return rows[split.loop_node]  # every face corner gets its node's transport

    def drawn_corners(self, arrays):
        flat = arrays.tri_loops.ravel()
        return flat, arrays.corner_normals[flat]

    def unchanged(self, mesh, count: int, split) -> bool:
        return self.rows(mesh) == split.loop_node.size

    def export_arrays(self, arrays, mono) -> tuple:
        flat = arrays.tri_loops.reshape(-1)  # hard edges: rows and normals per face corner
        return arrays.verts, arrays.tris, arrays.corner_normals[flat], True, mono[flat]


class TexelStorage(Storage):
    """A float atlas image over a UV map (:mod:`..store.texel_images`); its rows are texel points."""

    domain = "TEXEL"
    meta_key = texel_images.META_KEY

    def holds(self, mesh) -> bool:
        return mesh.get(texel_images.META_KEY) is not None and mesh.get(texel_images.IMAGE_KEY) is not None

    def unchanged(self, mesh, count: int, split) -> bool:
        return True  # the points follow the evaluated surface; the geometry digest says if it changed

    def write(self, obj, rows, matrices, meta, target=None, usable=None, pack=None) -> None:
        """The points' rows resolved into texels and completed; a glossy bake's matrices with them
        (linear: averaged and filled like the transport), then compressed per texel — the atlas
        holds each texel's cluster and weights after its transport (:func:`texel_stream`)."""
        meta = dataclasses.replace(meta, attributes=[], matrix_attributes=[], domain=self.domain,
                                   rows=target.points.P, uv_map=target.uv_map, resolution=target.points.H,
                                   layout=texels.TEXEL_LAYOUT)
        image, _ = texel_images.complete_image(rows[target.rows].reshape(target.points.P, -1), target, usable)
        table = None
        if matrices is not None:
            kept = completed_matrices(matrices[target.rows], target, usable)
            image, table, fields, note = texel_stream(image, kept, meta, pack)
            meta = dataclasses.replace(meta, plan=meta.plan + note, **dict(fields, matrix_attributes=[]))
        texel_images.write_image(obj, image, meta, table)

    def problem(self, mesh) -> str | None:
        return texel_images.texel_problem(mesh)

    def render_groups(self, obj, meta, transfer, reports) -> tuple:
        """The transfer's texel groups (:meth:`.transfer.Transfer.texel_render_groups`)."""
        return transfer.texel_render_groups(obj, meta, reports)

    @staticmethod
    def diffuse_render_groups(obj, meta) -> tuple:
        """Within the texel layout groups the atlas itself; beyond, the radiance image the light
        handler writes (:mod:`.texel_radiance`)."""
        if texel_radiance.beyond_budget(meta):
            radiance_streams.scene_flag_on(obj)
            image = texel_radiance.radiance_image(obj, meta)
            return (texel_nodes.build_radiance_layout_group(meta.rgb),
                    texel_nodes.build_radiance_source_group(obj, image, meta.uv_map))
        groups = (texel_nodes.build_layout_group(meta.degree, meta.rgb),
                  texel_nodes.build_source_group(obj, obj.data[texel_images.IMAGE_KEY], meta.uv_map, meta))
        texel_images.remove_radiance(obj.data)  # re-baked within the groups: no radiance left behind
        return groups

    def viewport_entry(self, obj_eval, scene, meta, transfer):
        return transfer.texel_viewport_entry(obj_eval, scene, meta)


TEXEL_COMPRESSION = (64, 8)  # glossy texel bakes are always compressed: Glossy Clusters 0 gives this
MATRIX_BLOCK = 64  # matrix floats resolved and filled at once (the completion's temporaries are float64)


def completed_matrices(matrices, target, usable) -> np.ndarray:
    """The points' matrices (P, D) resolved into texels and completed as the transport is (linear:
    each float alone), :data:`MATRIX_BLOCK` floats at a time into one float32 image (H, W, D)."""
    H, W = target.points.H, target.points.W
    out = np.empty((H, W, matrices.shape[1]), np.float32)
    for a in range(0, matrices.shape[1], MATRIX_BLOCK):
        out[..., a:a + MATRIX_BLOCK] = texel_images.complete_image(matrices[:, a:a + MATRIX_BLOCK], target,
                                                                   usable)[0][..., :-1]
    return out


def texel_stream(image, matrices, meta, pack) -> tuple:
    """A completed texel image (H, W, F + 1: transport, validity) and its texels' matrices (H, W, D)
    compressed per texel → ``(image (H, W, F + n + 2), table, fields, log)``."""
    H, W = image.shape[:2]
    matrices = matrices.reshape(H * W, -1)
    stream, table, fields, note = pack(matrices, meta.K, meta.rgb)
    if table is None:  # Glossy Clusters 0: a texel atlas of whole matrices would be 140–340 MB at 512²
        stream, table, fields, note = pack(matrices, meta.K, meta.rgb, compression=TEXEL_COMPRESSION)
        note += " (texel bakes are always compressed: Glossy Clusters 0 gives 64 × 8)"
    kept = np.concatenate([image[..., :-1], stream.reshape(H, W, -1), image[..., -1:]], axis=2)
    return kept, table, fields, note


VERTICES = AttributeStorage("POINT")
CORNERS = CornerStorage()
TEXELS = TexelStorage()

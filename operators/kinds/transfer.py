"""What a bake's rows hold: the diffuse transport vector or the glossy transfer matrix — one
:class:`Transfer` each.

A transfer knows the storages it can be kept in, the material inputs it needs from the scene
(glossy lobes), the metadata fields and log lines it adds, how its rows are read back, the node
group that shows it in renders, its viewport entry and what a light change must rewrite.
"""

from __future__ import annotations

from ...prt_addon import cpca, glossy_bounce, layers, lobes, packing, sh
from ...shaders import budgets, glossy_nodes, nodes, texel_nodes
from ..scene import gloss_materials
from ..scene.geometry import SceneDataError
from . import glossy_streams, radiance_streams, texel_glossy, texel_radiance, viewport_items


class Transfer:
    """The interface; see :data:`DIFFUSE` and :data:`GLOSSY`."""

    modes: tuple = ()

    def storage_choice(self, target: str, notes: list):
        """The storage the *Store In* setting ``target`` fixes for every receiver (None: Auto, the
        job chooses per receiver); refuses a storage this transfer cannot be kept in."""
        from .storage import TEXELS, VERTICES

        return {"VERTICES": VERTICES, "TEXELS": TEXELS}.get(target)

    def texel_extra_floats(self, cfg) -> int:
        """Floats a texel of this transfer holds besides its transport (none for diffuse)."""
        return 0

    def material_lobes(self, meshes, cfg, notes: list) -> list:
        """Per receiver what its materials give the bake besides albedo ([] for none)."""
        return []

    def meta_fields(self, lobes_of_receiver, result, rgb: bool) -> dict:
        """The metadata fields this transfer adds for one receiver (``rgb``: as stored)."""
        return {}

    def bounce_albedo(self, mode: str, albedo, plan):
        """The rows' ``albedo`` when a bake of ``mode`` bounces light under ``plan`` (None: no plan), else None."""
        return albedo if mode == "INTERREFLECTED" else None

    def stored_rows(self, result, rows: slice, tolerance: float) -> tuple:
        """``(transport rows, matrices or None, what the log adds)`` one receiver stores of ``result``."""
        return result.transport[rows], result.glossy_rows(rows), ""

    def compressed(self, matrices, K: int, rgb: bool, compression: tuple) -> tuple:
        """``(matrix stream, cluster table or None, metadata fields, what the log adds)`` of one
        receiver's stored ``matrices`` under ``compression`` = (clusters, basis): as they are here."""
        return matrices, None, {}, ""

    def check_compression(self, name: str, rows: int, compression: tuple) -> None:
        """Refuse (``SceneDataError`` with the way forward) a compression a receiver of ``rows`` cannot have."""

    def log_note(self, lobes_of_receiver, degree: int) -> str:
        """What the object's stored log adds for this transfer ("" for nothing)."""
        return ""

    def read_rows(self, mesh, meta, part: str):
        """The stored rows of a bake kept in mesh attributes (see :func:`operators.kinds.read_transport`)."""
        return glossy_streams.read_diffuse(mesh, meta)

    def render_group(self, obj, meta, reports: list):
        """The node group that shades a bake kept in mesh attributes (``reports``: what it cannot show)."""
        raise NotImplementedError

    def texel_render_groups(self, obj, meta, reports: list) -> tuple:
        """``(group, source group)`` that shade a texel bake in renders."""
        from .storage import TexelStorage

        return TexelStorage.diffuse_render_groups(obj, meta)

    def set_render_inputs(self, node, meta, slot: int) -> None:
        """A render copy's group node: this bake's per-material inputs (none for diffuse)."""

    def write_render_stream(self, obj, light) -> bool:
        """What renders read besides the bake under ``light`` (False: nothing, the node group
        multiplies by the scene's light itself)."""
        return False

    def after_bake(self, scenes) -> None:
        """What a finished bake of this transfer tells the file."""

    def on_light_change(self, scene, light) -> int:
        return 0

    def viewport_entry(self, obj_eval, scene, meta, storage):
        return viewport_items.attribute_entry(obj_eval, scene, meta, storage)

    def texel_viewport_entry(self, obj_eval, scene, meta):
        """A texel bake's viewport entry: the atlas itself."""
        from ..store import texel_images

        return viewport_items.texel_entry(obj_eval, scene, meta, obj_eval.original.data.get(texel_images.IMAGE_KEY))


class DiffuseTransfer(Transfer):
    """The transport vector ``T``; beyond Eevee's attribute budget renders read its radiance
    under the current light, written per light change (:mod:`.radiance_streams`): any degree."""

    modes = ("UNSHADOWED", "SHADOWED", "INTERREFLECTED")

    def render_group(self, obj, meta, reports: list):
        if radiance_streams.beyond_budget(meta):
            radiance_streams.scene_flag_on(obj)
            return nodes.build_radiance_group(meta.rgb)
        radiance_streams.drop(obj.data)  # re-baked within the layout groups: no radiance left behind
        return nodes.build_group(meta.degree, meta.rgb)

    def write_render_stream(self, obj, light) -> bool:
        return radiance_streams.write(obj, light) or texel_radiance.write(obj, light)

    def on_light_change(self, scene, light) -> int:
        return radiance_streams.update(scene, light) + texel_radiance.update(scene, light)


class GlossyTransfer(Transfer):
    """Per-row transfer matrices ``M`` (packed upper triangles) beside the diffuse shadowed ``T``."""

    modes = ("GLOSSY",)

    def texel_extra_floats(self, cfg) -> int:
        """The compressed matrices: a cluster and its weights (Glossy Clusters 0: the texels' own 64 × 8)."""
        from .storage import TEXEL_COMPRESSION

        return (cfg.glossy_basis if cfg.glossy_clusters else TEXEL_COMPRESSION[1]) + 1

    def material_lobes(self, meshes, cfg, notes: list) -> list:
        found = [gloss_materials.glosses_of(o) for o in meshes]
        for o, slots in zip(meshes, found):
            notes += slots[0].notes
            if not cfg.auto_degree:
                notes += [f"'{o.name}': {w}" for w in clamp_warnings(slots, cfg.degree)]
        return found

    def meta_fields(self, lobes_of_receiver, result, rgb: bool) -> dict:
        return dict(matrix_attributes=packing.matrix_attribute_names(sh.sh_count(result.degree), rgb),
                    roughness=[float(g.roughness) for g in lobes_of_receiver],
                    specular=[[float(c) for c in g.specular] for g in lobes_of_receiver],
                    diffuse_weight=[float(g.diffuse_weight) for g in lobes_of_receiver],
                    conductor_tint=[list(g.finish.conductor_tint) for g in lobes_of_receiver],
                    conductor_f0=[list(g.finish.conductor_f0) for g in lobes_of_receiver],
                    dielectric_f0=[float(g.finish.dielectric_f0) for g in lobes_of_receiver])

    def bounce_albedo(self, mode: str, albedo, plan):
        """With Reflect Bounced Light (the albedo was gathered) where some albedo is > 0 and something
        is seen (:attr:`prt_addon.planning.Plan.bounce_possible`)."""
        return albedo if (albedo.max() > 0 if plan is None else plan.bounce_possible) else None

    def stored_rows(self, result, rows: slice, tolerance: float) -> tuple:
        """With bounced light, per channel (:mod:`prt_addon.glossy_bounce`: 3K² floats a row) — or,
        where that light adds no more than the bounce ``tolerance``, the shadowed rows (K(K+1)/2),
        said in the log."""
        if not result.rgb_matrices:
            return super().stored_rows(result, rows, tolerance)
        E, M, T, M_d = result.transport[rows], result.glossy[rows], result.direct[rows], result.glossy_direct[rows]
        share = glossy_bounce.bounce_share(E, M, T, M_d)
        if share > tolerance:
            return E, M, f"\nglossy: bounced light adds {100 * share:.2g}% to its light: kept, in color"
        return T, M_d, (f"\nglossy: bounced light adds {100 * share:.2g}% (≤ {100 * tolerance:.2g}%): stored "
                        "without it (the environment's reflections only, a third of the size)")

    def compressed(self, matrices, K: int, rgb: bool, compression: tuple) -> tuple:
        """Glossy Clusters > 0: the clustered PCA of the matrices (:mod:`prt_addon.cpca`) — per row its
        cluster and weights, the clusters' table beside — and the log says what it kept."""
        clusters, basis = compression
        if not clusters:
            return matrices, None, {}, ""
        comp = cpca.compress(matrices, K, rgb, clusters, basis)
        whole = matrices.shape[1]
        note = (f"\nglossy: compressed into {clusters} clusters × {basis} basis matrices — "
                f"{comp.floats() / max(len(matrices), 1):.1f} floats a row instead of {whole}, error "
                f"{100 * comp.error:.2g}% of the matrices")
        fields = dict(clusters=clusters, basis=basis, compression_error=float(comp.error),
                      matrix_attributes=packing.compressed_attribute_names(basis))
        return cpca.to_stream(comp), cpca.to_table(comp), fields, note

    def check_compression(self, name: str, rows: int, compression: tuple) -> None:
        if compression[0] > rows:
            raise SceneDataError(f"'{name}': {compression[0]} glossy clusters for its {rows:,} vertices: set Glossy "
                                 f"Clusters to {rows:,} or fewer (0 keeps the matrices whole)")

    def log_note(self, lobes_of_receiver, degree: int) -> str:
        warnings = clamp_warnings(lobes_of_receiver, degree)
        return "".join(f"\nglossy: {w}" for w in warnings)

    def read_rows(self, mesh, meta, part: str):
        if part == "auto":
            return glossy_streams.read_matrices(mesh, meta)
        return glossy_streams.read_diffuse(mesh, meta)

    def render_group(self, obj, meta, reports: list):
        """Degree ≤ 3: the per-pixel group over M·L attributes; beyond: the camera group (the
        handler shades each face corner toward the scene camera)."""
        if budgets.glossy_render_degree(meta.degree) < meta.degree:
            return glossy_nodes.build_camera_group()
        return glossy_nodes.build_group(meta.degree)

    def set_render_inputs(self, node, meta, slot: int) -> None:
        """This material slot's terms: lobe axes and band weights, glossy weight and diffuse layer."""
        if "prt_glossy_degree" not in node.node_tree:
            return
        degree = int(node.node_tree["prt_glossy_degree"])
        finishes = meta.finishes()
        finish = finishes[min(slot, len(finishes) - 1)]  # a slot added after the bake: the last one's lobe
        node.inputs["Diffuse Weight"].default_value = finish.dielectric_weight
        glossy_nodes.set_inputs(node, layers.terms(finish, degree))

    def texel_render_groups(self, obj, meta, reports: list) -> tuple:
        """The "PRT Glossy Texels" group over the incident image the light handler writes per texel
        (:mod:`.texel_glossy`), at the degree the renders' groups reach (said where it is lower)."""
        degree = texel_glossy.render_degree(meta)
        if degree < meta.degree:
            reports.append(f"'{obj.name}': its degree-{meta.degree} glossy texel bake renders at degree {degree} "
                           "(band-limited; the viewport shows every degree)")
        image = texel_glossy.incident_image(obj, meta)
        return (glossy_nodes.build_group(meta.degree, texels=True),
                texel_nodes.build_source_group(obj, image, meta.uv_map, meta, texel_glossy.floats(degree)))

    def write_render_stream(self, obj, light) -> bool:
        return glossy_streams.write(obj, light) or texel_glossy.write(obj, light)

    def after_bake(self, scenes) -> None:
        glossy_streams.mark_glossy(scenes)  # light changes now write its display stream

    def on_light_change(self, scene, light) -> int:
        return glossy_streams.update(scene, light) + texel_glossy.update(scene, light)

    def viewport_entry(self, obj_eval, scene, meta, storage):
        return viewport_items.glossy_entry(obj_eval, scene, meta, storage)

    def texel_viewport_entry(self, obj_eval, scene, meta):
        return viewport_items.texel_glossy_entry(obj_eval, scene, meta)


def clamp_warnings(slots, degree: int) -> list:
    """What the glossy display's degree does to each distinct material lobe (none: [])."""
    return list(dict.fromkeys(w for g in slots if (w := lobes.clamp(g.roughness, degree)[1])))


DIFFUSE = DiffuseTransfer()
GLOSSY = GlossyTransfer()

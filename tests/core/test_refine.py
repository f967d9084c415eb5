"""Bounce nodes (:mod:`prt_addon.refine`): the refined surface is the same surface, sampled at
the receivers' detail near them and more coarsely with distance (issue 13)."""

import numpy as np
from meshes import grid_plane

from prt_addon import refine, transport


def test_refined_triangles_tile_the_original_surface_and_keep_its_vertices():
    v, t = grid_plane(4.0, 1)  # 4 vertices, 2 triangles
    n = np.array([3, 5])
    normals = transport.vertex_normals(v, t)[0]
    rv, rt, rn, ra = refine.refine(v, t, normals, np.full((len(v), 3), 0.5), n)
    assert np.array_equal(rv[:len(v)], v)  # the stored rows first, unchanged
    area = lambda verts, tris: 0.5 * np.linalg.norm(np.cross(verts[tris[:, 1]] - verts[tris[:, 0]],  # noqa: E731
                                                             verts[tris[:, 2]] - verts[tris[:, 0]]), axis=1).sum()
    assert len(rt) == 9 + 25 and np.isclose(area(rv, rt), area(v, t), rtol=1e-12)
    assert len(rv) == len(v) + refine.new_nodes(n) and np.allclose(ra, 0.5) and np.allclose(rn, [0, 0, 1])


def test_spacing_grows_with_the_distance_from_the_receivers():
    """A 40 m floor under a 1 m object: refined to the object's detail under it, coarser in
    proportion to the distance beyond it — far fewer nodes than a uniform refinement, none of
    the near ones lost."""
    v, t = grid_plane(40.0, 20)  # 2 m cells
    near = (np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 1.0]))
    uniform = refine.subdivisions(v, t, 0.1, 10**9)
    graded = refine.subdivisions(v, t, 0.1, 10**9, near)
    centre = v[t].mean(axis=1)
    close = np.linalg.norm(centre[:, :2], axis=1) < 1.5
    assert np.array_equal(graded[close], uniform[close])  # under the object: the full detail
    assert refine.new_nodes(graded) < 0.1 * refine.new_nodes(uniform)
    far = np.argmax(np.linalg.norm(centre, axis=1))
    spacing = refine.spacing(v, t, 0.1, near)
    d = np.linalg.norm(centre[far] - np.clip(centre[far], *near))
    assert np.isclose(spacing[far], 0.1 * d / (0.5 * np.linalg.norm(near[1] - near[0])))

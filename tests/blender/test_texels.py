"""Per-texel bakes: analytic truths, no leaks, the image's ownership and layout."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, uniform_world

WHITE_L00 = 2.0 * np.sqrt(np.pi)  # a uniform sky of radiance 1: L_00 = ∫ Y_00 = 2√π, other L = 0


@pytest.fixture
def ops(addon):
    return addon.sub("operators")


def _white(T):
    """Shading under a uniform white sky: L_00 T_00."""
    return WHITE_L00 * T[..., 0]


def test_open_plane_under_a_uniform_sky_shades_to_one_in_every_covered_texel(scene, ops):
    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=64, target="TEXELS", resolution=32) == {"FINISHED"}
    T, valid, meta = ops.read_texel_transport(plane)
    assert T.shape == (32, 32, 9) and valid.shape == (32, 32)
    assert meta["domain"] == "TEXEL" and meta["uv_map"] == "UVMap" and meta["resolution"] == 32
    assert valid.all()  # the plane's UVs fill the whole square
    assert np.abs(_white(T) - 1.0).max() <= 1e-4  # nothing above the plane: exact up to float32
    assert "_prt_0" not in plane.data.attributes  # the vertex attributes are not touched


def _plane_xy(R: int, size: float, offset=(0.0, 0.0)):
    """World x, y of the texel centres of a primitive plane of ``size`` (UV square = the plane)."""
    c = (np.arange(R) + 0.5) / R
    x, y = np.meshgrid((c - 0.5) * size + offset[0], (c - 0.5) * size + offset[1], indexing="xy")
    return x, y  # (R, R), row 0 at v = 0 (the image's bottom)


def test_sphere_over_a_plane_matches_the_closed_form_per_texel(scene, ops):
    """A sphere of radius r at height d over a plane, uniform sky: a texel at horizontal distance
    x sees the sphere as a cap of sin α = r/D (D = √(x² + d²)) at cos β = d/D from its normal,
    whose projected solid angle is π sin²α cos β, so it shades to 1 − (r/D)² · d/D."""
    uniform_world(scene)
    r, d, R, size = 0.5, 1.5, 48, 4.0
    plane = add_mesh("plane", size=size)
    add_mesh("uv_sphere", radius=r, location=(0.0, 0.0, d), segments=96, ring_count=48)
    bpy.ops.object.shade_smooth()
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=1024, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    T, valid, _ = ops.read_texel_transport(plane)
    x, y = _plane_xy(R, size)
    D2 = x ** 2 + y ** 2 + d ** 2
    expected = 1.0 - r ** 2 / D2 * d / np.sqrt(D2)
    err = _white(T) - expected
    print(f"sphere over plane per texel: max |error| {np.abs(err).max():.4f}, mean {err.mean():+.5f}")
    assert valid.all()
    # 1024 QMC rays per point (≈ 0.3% noise), the 96×48 sphere's facets (≈ 0.1% of its solid
    # angle) and the shading's curvature across a texel (value at the centre vs its mean, < 0.1%)
    assert np.abs(err).max() <= 0.01
    assert abs(err.mean()) <= 0.002  # no bias: the facets and curvature terms are this small


def _box_scene(scene, sunk: float, R: int = 64, size: float = 4.0):
    uniform_world(scene)
    plane = add_mesh("plane", size=size)
    shift = 0.03  # the box's sides cut texels (not on texel edges)
    box = add_mesh("cube", size=1.0, location=(shift, shift, 0.5 - sunk))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    x, y = _plane_xy(R, size)
    under = (np.abs(x - shift) < 0.5) & (np.abs(y - shift) < 0.5)
    return plane, box, under


@pytest.mark.parametrize("sunk", [0.0, 0.05])
def test_no_leaks_under_a_box_on_the_plane(scene, ops, sunk):
    """A box standing on the plane (touching it, or sunk into it as artists place objects):
    points under it sit inside the box (their rays see its back faces) and are dropped, their
    texels filled from the valid ones around — no sky light leaks in (nothing brighter than the
    texels around the box). Texels whose centre lies outside keep the value of their outside
    part: at the foot of a wall a point sees half the sky (0.5 for an infinite wall, more at a
    box of finite size); averaging in the dark inside points would pull straddling texels
    towards 0.25."""
    plane, _, under = _box_scene(scene, sunk=sunk)
    T, valid, _ = ops.read_texel_transport(plane)
    white = _white(T)
    inner = under & np.roll(under, 1, 0) & np.roll(under, -1, 0) & np.roll(under, 1, 1) & np.roll(under, -1, 1)
    assert not valid[inner].any()  # texels cut by the box's outline keep their outside part
    ring = ~under & (np.roll(under, 1, 0) | np.roll(under, -1, 0) | np.roll(under, 1, 1) | np.roll(under, -1, 1))
    print(f"sunk {sunk}: under the box ≤ {white[under].max():.3f}, ring {white[ring].min():.3f}…"
          f"{white[ring].max():.3f}")
    assert white[under].max() <= white[ring].max()
    assert white[~under].min() >= 0.45

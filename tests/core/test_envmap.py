"""Environment projection: exact solid angles, equirect/cubemap agreement, robustness."""

import math

import numpy as np
import pytest
from quadrature import random_dirs

from prt_addon import envmap, sh


@pytest.fixture(scope="module")
def known_coeffs():
    rng = np.random.default_rng(11)
    c = rng.normal(size=(sh.sh_count(4), 3))
    c[0] += 6.0
    return c


def test_solid_angles_sum_to_4pi():
    for H, W in [(256, 512), (3, 5), (1, 1), (1, 2)]:
        total = envmap.equirect_row_solid_angles(H, W).sum() * W
        assert abs(total - 4 * math.pi) < 1e-12
    for N in (1, 7, 128):
        assert abs(envmap.cubemap_texel_solid_angles(N).sum() * 6 - 4 * math.pi) < 1e-12


def test_equirect_directions_follow_blender_convention():
    d = envmap.equirect_directions(64, 128)
    # u = 0.5 lies between columns 63 and 64 at the equator: the mean direction is +X.
    mid = d[31:33, 63:65].mean(axis=(0, 1))
    np.testing.assert_allclose(mid / np.linalg.norm(mid), [1, 0, 0], atol=1e-12)
    quarter = d[31:33, 31:33].mean(axis=(0, 1))  # u = 0.25 → +Y
    np.testing.assert_allclose(quarter / np.linalg.norm(quarter), [0, 1, 0], atol=1e-12)
    assert np.all(d[0, :, 2] > 0.99) and np.all(d[-1, :, 2] < -0.99)  # row 0 is the top


def test_equirect_recovers_known_coefficients(known_coeffs):
    img = envmap.render_equirect(known_coeffs, 256, 512)
    got = envmap.project_equirect(img, 4)
    assert np.abs(got - known_coeffs).max() <= 1e-3
    higher = envmap.project_equirect(img, 8)[sh.sh_count(4):]
    assert np.abs(higher).max() <= 1e-3


def test_cubemap_agrees_with_equirect(known_coeffs):
    faces = {f: envmap.reconstruct(known_coeffs, envmap.cubemap_directions(f, 128).reshape(-1, 3))
             .reshape(128, 128, 3) for f in envmap.FACE_NAMES}
    cube = envmap.project_cubemap(faces, 4)
    equi = envmap.project_equirect(envmap.render_equirect(known_coeffs, 256, 512), 4)
    assert np.abs(cube - equi).max() <= 1e-3
    assert np.abs(cube - known_coeffs).max() <= 1e-3


def test_cubemap_face_orientation_in_blender_frame():
    """posy is the sky (+Z); negz looks along Blender +Y; posx along +X."""
    def lit(face):
        faces = {f: np.zeros((8, 8, 3)) for f in envmap.FACE_NAMES}
        faces[face] = np.ones((8, 8, 3))
        return envmap.project_cubemap(faces, 1)[:, 0]
    k_y, k_z, k_x = sh.sh_index(1, -1), sh.sh_index(1, 0), sh.sh_index(1, 1)
    up = lit("posy")
    assert up[k_z] > 0 and abs(up[k_x]) < 1e-12 and abs(up[k_y]) < 1e-12
    assert lit("negz")[k_y] < 0  # Y_1^-1 = −c·y, so light from +Y gives a negative L_1,-1
    assert lit("posx")[k_x] < 0
    # Top row of negz (GL −Z face) points towards +Z in Blender.
    assert envmap.cubemap_directions("negz", 8)[0, 4, 2] > 0.5


def test_cubemap_rejects_mismatched_faces():
    faces = {f: np.ones((8, 8, 3)) for f in envmap.FACE_NAMES}
    faces["negy"] = np.ones((4, 4, 3))
    with pytest.raises(ValueError, match="negy 4×4"):
        envmap.project_cubemap(faces, 2)
    del faces["negy"]
    with pytest.raises(ValueError, match="missing face"):
        envmap.project_cubemap(faces, 2)


def test_constant_environment():
    rgb = np.array([0.25, 1.0, 3.0])
    c = envmap.project_constant(rgb, 4)
    np.testing.assert_allclose(c[0], 2 * math.sqrt(math.pi) * rgb, rtol=1e-15)
    assert np.all(c[1:] == 0)
    # and an equirect image of that colour projects to the same thing
    img = np.broadcast_to(rgb, (32, 64, 3))
    got = envmap.project_equirect(img, 4)
    np.testing.assert_allclose(got[0], c[0], rtol=1e-12)
    assert np.abs(got[1:]).max() < 1e-12


def test_bright_sun_on_dim_sky_matches_float64_reference():
    H, W = 128, 256
    img = np.full((H, W, 3), 0.01, np.float32)
    img[20, 100] = 1e5 * 0.01  # a 1e5× sun pixel
    img[21, 100] = 3e4
    got = envmap.project_equirect(img, 6)
    assert np.all(np.isfinite(got))
    # float32 input is accumulated in float64: identical to projecting a float64 copy
    np.testing.assert_allclose(got, envmap.project_equirect(img.astype(np.float64), 6), rtol=1e-13)
    # and agrees with a brute-force 4×4-supersampled float64 quadrature of the same texels
    sub = 4
    fine = envmap.equirect_directions(H * sub, W * sub).reshape(-1, 3)
    w = np.repeat(envmap.equirect_row_solid_angles(H * sub, W * sub), W * sub)
    vals = np.repeat(np.repeat(img.astype(np.float64), sub, axis=0), sub, axis=1).reshape(-1, 3)
    ref = envmap.project_directions(fine, vals, w, 6)
    np.testing.assert_allclose(got, ref, atol=2e-3 * np.abs(ref).max())


def test_rotation_by_whole_pixels_equals_a_rolled_image(known_coeffs):
    img = envmap.render_equirect(known_coeffs, 64, 128)
    Rz90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rotated = envmap.project_equirect(img, 4, rotation=Rz90)
    rolled = envmap.project_equirect(np.roll(img, 128 // 4, axis=1), 4)
    np.testing.assert_allclose(rotated, rolled, atol=1e-12)


def test_nan_pixels_are_rejected_by_projection_and_fixed_by_sanitize():
    img = np.ones((8, 16, 3), np.float32)
    img[2, 3, 1] = np.nan
    img[4, 4, 0] = np.inf
    img[5, 5, 2] = -2.0
    with pytest.raises(ValueError, match="NaN"):
        envmap.project_equirect(img, 2)
    notes = []
    clean = envmap.sanitize(img, notes)
    assert np.all(np.isfinite(clean)) and clean.min() >= 0
    assert len(notes) == 2 and "2 NaN/Inf" in notes[0] and "1 negative" in notes[1]


def test_tiny_environments():
    for H, W in [(1, 1), (1, 2), (2, 1)]:
        img = np.full((H, W, 3), 2.0)
        c = envmap.project_equirect(img, 3)
        assert np.all(np.isfinite(c))
        assert c[0, 0] == pytest.approx(2 * 2 * math.sqrt(math.pi), rel=1e-12)


def test_load_image_srgb_and_linear(tmp_path):
    pytest.importorskip("OpenImageIO")
    data8 = np.array([[[0, 128, 255]]], np.uint8).repeat(4, axis=0).repeat(8, axis=1)
    png = tmp_path / "env.png"
    envmap.save_image(png, data8)
    img = envmap.load_image(png)
    assert img.colorspace == "sRGB"
    np.testing.assert_allclose(img.pixels[0, 0], [0.0, 0.21586, 1.0], atol=1e-4)

    exr = tmp_path / "env.exr"
    vals = np.full((4, 8, 3), 0.5, np.float32)
    vals[0, 0] = [np.nan, 2.0, -1.0]
    envmap.save_image(exr, vals)
    img = envmap.load_image(exr)
    assert img.colorspace == "linear"
    np.testing.assert_allclose(img.pixels[1, 1], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(img.pixels[0, 0], [0.0, 2.0, 0.0])
    assert len(img.warnings) == 2


def test_load_image_reports_unreadable_files(tmp_path):
    pytest.importorskip("OpenImageIO")
    bad = tmp_path / "broken.exr"
    bad.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="broken.exr"):
        envmap.load_image(bad)
    with pytest.raises(ValueError, match="missing"):
        envmap.load_image(tmp_path / "missing.hdr")


def test_cubemap_folder_errors(tmp_path):
    pytest.importorskip("OpenImageIO")
    with pytest.raises(ValueError, match="does not exist"):
        envmap.load_cubemap_folder(str(tmp_path / "nope"))
    with pytest.raises(ValueError, match="missing face"):
        envmap.load_cubemap_folder(str(tmp_path))


def test_a_cubemap_folder_with_a_face_twice_or_a_fifo_is_refused(tmp_path):
    """Issue 35: ``posx.exr`` and ``posx.hdr`` side by side chose one by listing order (now: refused
    as ambiguous); a FIFO named ``negz.exr`` blocked inside the image reader (now: not a file)."""
    import os

    pytest.importorskip("OpenImageIO")
    face = np.ones((4, 4, 3), np.float32)
    for name in envmap.FACE_NAMES:
        envmap.save_image(tmp_path / f"{name}.exr", face)
    envmap.save_image(tmp_path / "posx.hdr", face)
    with pytest.raises(ValueError, match=r"more than once \(posx: posx.exr, posx.hdr\)"):
        envmap.load_cubemap_folder(str(tmp_path))
    os.remove(tmp_path / "posx.hdr")
    assert envmap.load_cubemap_folder(str(tmp_path))[0]["posx"].shape == (4, 4, 3)
    os.remove(tmp_path / "negz.exr")
    os.mkfifo(tmp_path / "negz.exr")
    with pytest.raises(ValueError, match="negz.exr is not a regular file"):
        envmap.load_cubemap_folder(str(tmp_path))


def test_reconstruct_roundtrip_random_dirs(known_coeffs):
    d = random_dirs(500, seed=2)
    np.testing.assert_allclose(envmap.reconstruct(known_coeffs, d),
                               sh.eval_sh(d, 4) @ known_coeffs, atol=1e-12)

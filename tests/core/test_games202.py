"""GAMES202 interop: file formats round-trip, the frame change keeps shading, bad files are named."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import envmap, games202, sh, shading, transport


def test_light_roundtrip_and_frame(tmp_path):
    c = np.random.default_rng(0).normal(size=(sh.sh_count(2), 3))
    games202.write_light(tmp_path / "light.txt", c)
    rows = (tmp_path / "light.txt").read_text().splitlines()
    assert len(rows) == 9 and all(len(r.split()) == 3 for r in rows)
    np.testing.assert_allclose(games202.read_light(tmp_path / "light.txt"), c, atol=1e-8)
    # Blender +Z (up) is GL +Y: a light from above has Y_1^-1 ∝ −y_gl large, not Y_1^0
    up = envmap.project_constant([0, 0, 0], 1)
    up[sh.sh_index(1, 0)] = 1.0
    gl = games202.to_gl(up)
    assert abs(gl[sh.sh_index(1, -1), 0] + 1.0) < 1e-12


def test_transport_roundtrip_and_shading_invariance(tmp_path):
    v, t = merge(grid_plane(4.0, 6), uv_sphere(8, 16, center=(0, 0, 1.5)))
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64)
    light = np.random.default_rng(1).normal(size=(9, 3))
    pos, T = games202.corners(v, t, res.transport)
    games202.write_transport(tmp_path / "transport.txt", T)
    games202.write_light(tmp_path / "light.txt", light)
    games202.write_obj(tmp_path / "mesh.obj", pos)
    lines = (tmp_path / "transport.txt").read_text().splitlines()
    assert int(lines[0]) == 3 * len(t) == len(lines) - 1 and len(lines[1].split()) == 9
    back = games202.read_transport(tmp_path / "transport.txt")
    np.testing.assert_allclose(back, T, atol=1e-6)
    # what the viewer computes in its own frame equals our shading
    T_gl = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    L_gl = np.loadtxt(tmp_path / "light.txt")
    np.testing.assert_allclose(T_gl @ L_gl, shading.shade(T, light), atol=1e-5)
    obj = (tmp_path / "mesh.obj").read_text().splitlines()
    assert sum(ln.startswith("v ") for ln in obj) == 3 * len(t) and sum(ln.startswith("f ") for ln in obj) == len(t)


@pytest.mark.parametrize("content, message", [
    ("", "empty"),
    ("1 2 3\n4 5 6\n", "not an SH coefficient count"),
    ("1 2 3\n" * 3 + "1 2\n", "line 4: expected 3 numbers"),
    ("1 2 x\n", "line 1: not numbers"),
    ("nan 0 0\n", "NaN"),
])
def test_corrupt_light_files(tmp_path, content, message):
    (tmp_path / "light.txt").write_text(content)
    with pytest.raises(games202.FormatError, match=message):
        games202.read_light(tmp_path / "light.txt")


@pytest.mark.parametrize("content, message", [
    ("three\n1 2 3 4\n", "expected the row count"),
    ("2\n" + "1 0 0 0\n", "header says 2 rows"),
    ("2\n1 0 0 0\n1 0 0\n", "line 3: expected 4 numbers"),
    ("1\n1 0 0\n", "not an SH coefficient count"),
])
def test_corrupt_transport_files(tmp_path, content, message):
    (tmp_path / "transport.txt").write_text(content)
    with pytest.raises(games202.FormatError, match=message):
        games202.read_transport(tmp_path / "transport.txt")


def test_unreadable_file(tmp_path):
    (tmp_path / "light.txt").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(games202.FormatError, match="cannot read"):
        games202.read_light(tmp_path / "light.txt")


def test_cubemap_to_equirect_preserves_the_light():
    rng = np.random.default_rng(2)
    c = rng.normal(size=(sh.sh_count(3), 3))
    c[0] += 5
    faces = {f: envmap.reconstruct(c, envmap.cubemap_directions(f, 64).reshape(-1, 3)).reshape(64, 64, 3)
             for f in envmap.FACE_NAMES}
    eq = envmap.cubemap_to_equirect(faces, 128)
    assert eq.shape == (128, 256, 3)
    np.testing.assert_allclose(envmap.project_equirect(eq, 3), c, atol=2e-2 * np.abs(c).max())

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
    """Written in the assignment's normalisation (π × ours) and frame, read back as ours; what its
    viewer computes in its own frame, Σ L T, is π × our shading (its convention both ways)."""
    v, t = merge(grid_plane(4.0, 6), uv_sphere(8, 16, center=(0, 0, 1.5)))
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64)
    light = np.random.default_rng(1).normal(size=(9, 3))
    n, _ = transport.vertex_normals(v, t)
    _, T = games202.corners(v, t, res.transport)
    games202.write_transport(tmp_path / "transport.txt", T, len(v))
    games202.write_light(tmp_path / "light.txt", light)
    games202.write_obj(tmp_path / "mesh.obj", v, t, n)
    lines = (tmp_path / "transport.txt").read_text().splitlines()
    assert int(lines[0]) == len(v) and len(lines) - 1 == 3 * len(t) and len(lines[1].split()) == 9
    back, header = games202.read_transport_file(tmp_path / "transport.txt")
    assert header == len(v)
    assert np.array_equal(back.astype(np.float32), T)  # bit for bit after the round trip
    T_gl = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    L_gl = np.loadtxt(tmp_path / "light.txt")
    np.testing.assert_allclose(T_gl @ L_gl, games202.ASSIGNMENT_SCALE * shading.shade(T, light), atol=1e-5)
    ours = games202.read_transport(tmp_path / "transport.txt", normalisation="prt_bake")
    np.testing.assert_allclose(ours, games202.ASSIGNMENT_SCALE * T, rtol=1e-6, atol=1e-7)


def test_obj_has_shared_vertices_normals_and_faces_in_row_order(tmp_path):
    v, t = uv_sphere(6, 12)
    n, _ = transport.vertex_normals(v, t)
    games202.write_obj(tmp_path / "mesh.obj", v, t, n)
    lines = (tmp_path / "mesh.obj").read_text().splitlines()
    assert sum(ln.startswith("v ") for ln in lines) == len(v)
    assert sum(ln.startswith("vn ") for ln in lines) == len(v)
    faces = [ln for ln in lines if ln.startswith("f ")]
    assert len(faces) == len(t) and faces[0] == "f {}//{} {}//{} {}//{}".format(*np.repeat(t[0] + 1, 2))
    verts, tris = games202.read_obj(tmp_path / "mesh.obj")
    np.testing.assert_allclose(verts, v, atol=1e-7)
    assert np.array_equal(tris, t)


def assignment_files(folder, v, t, T_vertex):
    """The assignment's exact layout, from its documented format: vertex-count header, one row per
    triangle corner in the OBJ's face order, 9 coefficients, π × our normalisation, GL frame."""
    M = games202.BLENDER_TO_GL
    from prt_addon import rotation

    T_gl = rotation.rotate_coeffs(np.asarray(T_vertex, np.float64).T, M).T * np.pi
    rows = T_gl[t.reshape(-1)]
    (folder / "transport.txt").write_text(f"{len(v)}\n" + "".join(" ".join(f"{x:g}" for x in r) + " \n" for r in rows))
    gl = v @ M.T
    obj = ["# assignment mesh"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in gl]
    obj += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in t + 1]
    (folder / "mesh.obj").write_text("\n".join(obj) + "\n")


def test_assignment_files_import_to_our_bake(tmp_path):
    """A file in the assignment's form (vertex-count header, per-corner rows, π×) imports to the
    same per-vertex transport we bake, within its 6 printed digits."""
    v, t = uv_sphere(6, 12)
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64)
    assignment_files(tmp_path, v, t, res.transport)
    T_corners, header = games202.read_transport_file(tmp_path / "transport.txt")
    assert header == len(v) and T_corners.shape == (3 * len(t), 9)
    verts, faces = games202.read_obj(tmp_path / "mesh.obj")
    T, spread = games202.to_vertices(T_corners, faces, len(verts))
    used = np.unique(t)
    np.testing.assert_allclose(T[used], res.transport[used], atol=2e-5)  # "%g": 6 significant digits
    assert spread < 2e-5  # one transport per vertex: the corners of a vertex agree


def test_the_assignments_real_files_read(tmp_path):
    """The assignment's real output (../shared/fixtures/games202): 507 vertices in the header,
    2,904 corner rows, mapped back to Suzanne's vertices through its mesh.obj."""
    from pathlib import Path

    folder = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "games202"
    if not (folder / "mesh.obj").exists():
        pytest.skip("the shared GAMES202 fixtures are not beside this checkout")
    verts, faces = games202.read_obj(folder / "mesh.obj")
    assert verts.shape == (507, 3) and faces.shape == (968, 3)
    for kind in ("unshadowed", "shadowed", "interreflection"):
        T_corners, header = games202.read_transport_file(folder / f"transport_{kind}.txt")
        assert header == 507 and T_corners.shape == (2904, 9)
        T, spread = games202.to_vertices(T_corners, faces, 507)
        assert np.all(np.isfinite(T)) and spread < 1e-4  # its rows are per vertex, repeated per corner
    light = games202.read_light(folder / "light.txt")
    assert light.shape == (9, 3)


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
    ("three\n1 2 3 4\n", "expected the vertex or row count"),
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


def test_damaged_or_oversized_games202_files_are_refused_early(tmp_path):
    """Issue 35: a value beyond float32 (1e300 became +inf with only a console warning), a
    10,000-row light.txt (taken as degree 99: 245 s to import), a transport of degree 9 (above any
    bake) and a transport with more rows than the mesh can take (read whole first: 2 GB, +4.2 GB
    of memory) are refused with one message, the last two as soon as the file shows it."""
    light = tmp_path / "light.txt"
    light.write_text("1e300 0 0\n" + "0 0 0\n" * 8)
    with pytest.raises(games202.FormatError, match="beyond float32"):
        games202.read_light(light)
    light.write_text("0.1 0.2 0.3\n" * 10_000)
    with pytest.raises(games202.FormatError, match="more than 168 rows"):
        games202.read_light(light)
    transport = tmp_path / "transport.txt"
    transport.write_text("3\n" + ("0 " * 100 + "\n") * 3)
    with pytest.raises(games202.FormatError, match="degree 9, above the largest bake degree 8"):
        games202.read_transport_file(transport)
    transport.write_text("4\n" + "1 0 0 0\n" * 1000)
    with pytest.raises(games202.FormatError, match="more than 12 rows"):
        games202.read_transport_file(transport, max_rows=12)
    assert games202.read_transport_file(transport)[0].shape == (1000, 4)

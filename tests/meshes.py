"""Analytic test meshes as numpy arrays (vertices (V,3), triangles (T,3))."""

import numpy as np


def uv_sphere(n_lat=48, n_lon=96, radius=1.0, center=(0, 0, 0), inward=False, z_max=None):
    """A closed UV sphere; ``inward`` flips the winding; ``z_max`` cuts a cap hole above it."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack(np.meshgrid(lat, lon, indexing="ij"), -1).reshape(-1, 2)
    pts = np.stack([np.sin(ring[:, 0]) * np.cos(ring[:, 1]), np.sin(ring[:, 0]) * np.sin(ring[:, 1]),
                    np.cos(ring[:, 0])], 1)
    verts = np.vstack([[0, 0, 1], pts, [0, 0, -1]]) * radius + np.asarray(center, float)
    top, bottom = 0, verts.shape[0] - 1
    tris = []
    idx = lambda i, j: 1 + i * n_lon + (j % n_lon)
    for j in range(n_lon):
        tris.append((top, idx(0, j), idx(0, j + 1)))
        tris.append((bottom, idx(n_lat - 2, j + 1), idx(n_lat - 2, j)))
    for i in range(n_lat - 2):
        for j in range(n_lon):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            tris += [(a, b, c), (a, c, d)]
    tris = np.array(tris)
    if inward:
        tris = tris[:, ::-1]
    if z_max is not None:
        zc = (verts[tris, 2].mean(axis=1) - center[2]) / radius
        tris = tris[zc < z_max]
    return verts, tris


def grid_plane(size=10.0, n=20, z=0.0):
    """A square plane in z = const, facing +Z, n×n quads."""
    t = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(t, t, indexing="ij")
    verts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], 1)
    tris = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            tris += [(a, b, c), (a, c, d)]
    return verts, np.array(tris)


def merge(*meshes):
    verts, tris, off = [], [], 0
    for v, t in meshes:
        verts.append(v)
        tris.append(t + off)
        off += v.shape[0]
    return np.vstack(verts), np.vstack(tris)

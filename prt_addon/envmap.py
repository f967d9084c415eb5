"""Projection of environment lighting onto real SH, with exact texel solid angles.

Frames and layouts:

* Directions are Blender world space, Z up (see :mod:`.sh`).
* Equirect images are ``(H, W, 3)`` arrays with row 0 at the **top** (+Z), as OpenImageIO
  reads them. Blender's convention: direction ``d`` ↦ ``u = 0.5 − atan2(y, x)/2π``,
  ``v = 0.5 + asin(z)/π`` (v = 1 at the top; +X at u = 0.5, +Y at u = 0.25).
* Cubemaps are six square faces ``posx, negx, posy, negy, posz, negz`` in the OpenGL
  cube-map convention (Y up; rows top to bottom), i.e. the GAMES202 assignment's folder
  layout. A GL direction ``(x, y, z)`` is Blender's ``(x, −z, y)`` (the glTF Y-up → Z-up
  mapping): the ``posy`` face is the sky (+Z), ``negz`` looks along Blender's +Y.
* Radiance is linear, RGB. Coefficients ``(K, 3)``: ``c_k = ∫ L(ω) Y_k(ω) dω``.
* Rotation: a World Mapping node of type POINT with matrix ``R`` makes the rendered
  environment ``L'(d) = L_image(R d)``; pass that ``R`` as ``rotation``.

The equirect projection is separable: the azimuthal sum is exact for every band below
W/2 (uniform φ samples integrate trigonometric polynomials exactly), and each row carries
its exact solid angle ``(cos θ0 − cos θ1)·Δφ``. Accumulation is float64 throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import sh

__all__ = [
    "FACE_NAMES",
    "LoadedImage",
    "cubemap_directions",
    "cubemap_texel_solid_angles",
    "equirect_directions",
    "equirect_row_solid_angles",
    "load_cubemap_folder",
    "load_image",
    "save_image",
    "project_constant",
    "sample_cubemap",
    "cubemap_to_equirect",
    "project_cubemap",
    "project_directions",
    "project_equirect",
    "reconstruct",
    "render_equirect",
    "sanitize",
    "srgb_to_linear",
]

FACE_NAMES = ("posx", "negx", "posy", "negy", "posz", "negz")


# --------------------------------------------------------------------------- equirect
def _equirect_angles(H: int, W: int):
    """Pixel-centre azimuth φ (W,) and elevation edges (H+1,) for an H×W equirect."""
    u = (np.arange(W) + 0.5) / W
    phi = 2.0 * np.pi * (0.5 - u)
    v_edges = 1.0 - np.arange(H + 1) / H  # top edge of row 0 is v = 1
    elev_edges = np.pi * (v_edges - 0.5)
    return phi, elev_edges


def equirect_directions(H: int, W: int) -> np.ndarray:
    """Unit direction of every pixel centre, ``(H, W, 3)`` float64, row 0 at the top."""
    phi, edges = _equirect_angles(H, W)
    elev = 0.5 * (edges[:-1] + edges[1:])
    ce, se = np.cos(elev)[:, None], np.sin(elev)[:, None]
    return np.stack([ce * np.cos(phi)[None, :], ce * np.sin(phi)[None, :],
                     np.broadcast_to(se, (H, W))], axis=-1)


def equirect_row_solid_angles(H: int, W: int) -> np.ndarray:
    """Exact solid angle of one texel in each row, ``(H,)``: ``(sin e0 − sin e1)·2π/W``."""
    _, edges = _equirect_angles(H, W)
    return (np.sin(edges[:-1]) - np.sin(edges[1:])) * (2.0 * np.pi / W)


def _check_pixels(pixels) -> np.ndarray:
    p = np.asarray(pixels)
    if p.ndim == 2:
        p = p[:, :, None]
    if p.ndim != 3 or p.shape[0] < 1 or p.shape[1] < 1:
        raise ValueError(f"environment image must be (H, W, C), got shape {p.shape}")
    if p.shape[2] == 1:
        p = np.repeat(p, 3, axis=2)
    elif p.shape[2] >= 3:
        p = p[:, :, :3]
    else:
        raise ValueError(f"environment image needs 1, 3 or 4 channels, got {p.shape[2]}")
    if not np.all(np.isfinite(p)):
        raise ValueError("environment image contains NaN/Inf pixels; sanitize() it first")
    return p


def project_equirect(pixels, L: int, rotation=None, z_nodes: int = 6) -> np.ndarray:
    """Project an equirect image ``(H, W, 3)`` onto SH of degree ``L`` → ``(K, 3)`` float64.

    The image is taken as constant over each texel and every texel's SH integral is
    computed exactly: in φ analytically (``∫cos mφ`` over the texel = the centre value
    × ``sinc(mΔφ/2)``), in z = cos θ by ``z_nodes``-point Gauss–Legendre per row. So a
    constant image gives exactly ``L00`` and nothing else, at any resolution.

    ``rotation``: optional 3×3 matrix ``R`` of a POINT Mapping node (the World shows
    ``L(R d)``); the result is then the projection of that rotated environment, obtained
    exactly as ``D(Rᵀ) c`` (:mod:`.rotation`).
    """
    p = _check_pixels(pixels)
    H, W, _ = p.shape
    phi, edges = _equirect_angles(H, W)
    # Gauss nodes in z within each row band [z_bottom, z_top].
    z_top, z_bot = np.sin(edges[:-1]), np.sin(edges[1:])
    gx, gw = np.polynomial.legendre.leggauss(z_nodes)
    half = 0.5 * (z_top - z_bot)
    z = (0.5 * (z_top + z_bot))[:, None] + half[:, None] * gx[None, :]  # (H, n)
    wz = half[:, None] * gw[None, :]
    s_row = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    # Azimuthal texel integrals per row: F_m = Σ_j p_ij ∫cos(mφ), G_m = Σ_j p_ij ∫sin(mφ).
    m = np.arange(L + 1)
    dphi = 2.0 * np.pi / W
    box = dphi * np.sinc(m * dphi / (2.0 * np.pi))  # ∫ over the texel of cos(m(φ−φ_j))
    cos_t = np.cos(np.outer(phi, m)) * box
    sin_t = np.sin(np.outer(phi, m)) * box
    p64 = p.astype(np.float64, copy=False)
    F = np.einsum("hwc,wm->hmc", p64, cos_t)
    G = np.einsum("hwc,wm->hmc", p64, sin_t)
    q = sh.legendre_q(z, L)
    out = np.zeros((sh.sh_count(L), 3))
    root2 = math.sqrt(2.0)
    s_pow = np.ones_like(z)
    for mm in range(L + 1):
        for l in range(mm, L + 1):
            radial = ((q[(l, mm)] * s_pow) * wz).sum(axis=1)  # ∫_row N P_l^m dz, (H,)
            base = l * (l + 1)
            if mm == 0:
                out[base] = radial @ F[:, 0]
            else:
                out[base + mm] = root2 * radial @ F[:, mm]
                out[base - mm] = root2 * radial @ G[:, mm]
        s_pow = s_pow * s_row
    if rotation is not None:
        from .rotation import orthonormalize, rotate_coeffs

        out = rotate_coeffs(out, orthonormalize(rotation).T)
    return out


def project_directions(dirs, values, weights, L: int, chunk: int = 1 << 18) -> np.ndarray:
    """``Σ_i values_i · weights_i · Y(dirs_i)`` → ``(K, C)`` float64, in bounded chunks."""
    dirs = np.asarray(dirs, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    out = np.zeros((sh.sh_count(L), values.shape[1]))
    for a in range(0, dirs.shape[0], chunk):
        b = a + chunk
        Y = sh.eval_sh(dirs[a:b], L)
        out += Y.T @ (values[a:b] * weights[a:b, None])
    return out


def reconstruct(coeffs, dirs) -> np.ndarray:
    """Evaluate an SH expansion ``(K, C)`` at ``dirs`` (N,3) → ``(N, C)``."""
    c = np.asarray(coeffs, dtype=np.float64)
    L = sh.degree_of_count(c.shape[0])
    return sh.eval_sh(dirs, L) @ c


def render_equirect(coeffs, H: int, W: int) -> np.ndarray:
    """The SH expansion rendered as an ``(H, W, C)`` equirect image (row 0 at the top)."""
    dirs = equirect_directions(H, W).reshape(-1, 3)
    return reconstruct(coeffs, dirs).reshape(H, W, -1)


# --------------------------------------------------------------------------- cubemap
def _gl_face_dirs(face: str, a, b):
    """GL-frame direction for face coordinates a (right, −1..1) and b (down, −1..1)."""
    one = np.ones_like(a)
    return {
        "posx": (one, -b, -a),
        "negx": (-one, -b, a),
        "posy": (a, one, b),
        "negy": (a, -one, -b),
        "posz": (a, -b, one),
        "negz": (-a, -b, -one),
    }[face]


def cubemap_directions(face: str, N: int) -> np.ndarray:
    """Unit Blender-frame direction of every texel centre of one N×N face, ``(N, N, 3)``."""
    t = (np.arange(N) + 0.5) / N * 2.0 - 1.0
    b, a = np.meshgrid(t, t, indexing="ij")  # b: row (down), a: column (right)
    gx, gy, gz = _gl_face_dirs(face, a, b)
    d = np.stack([gx, -gz, gy], axis=-1)  # GL (x, y, z) → Blender (x, −z, y)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def cubemap_texel_solid_angles(N: int) -> np.ndarray:
    """Exact solid angle of every texel of an N×N face, ``(N, N)``.

    With ``A(x, y) = atan2(x·y, √(x²+y²+1))`` on the face plane at distance 1, a texel
    ``[x0,x1]×[y0,y1]`` subtends ``A(x0,y0) − A(x0,y1) − A(x1,y0) + A(x1,y1)``.
    """
    e = np.arange(N + 1) / N * 2.0 - 1.0
    X, Y = np.meshgrid(e, e, indexing="ij")
    A = np.arctan2(X * Y, np.sqrt(X * X + Y * Y + 1.0))
    return A[:-1, :-1] - A[:-1, 1:] - A[1:, :-1] + A[1:, 1:]


def project_cubemap(faces, L: int) -> np.ndarray:
    """Project six faces (a dict by :data:`FACE_NAMES`, or a sequence in that order) → (K, 3)."""
    if not isinstance(faces, dict):
        faces = dict(zip(FACE_NAMES, faces))
    missing = [f for f in FACE_NAMES if f not in faces]
    if missing:
        raise ValueError(f"cubemap is missing face(s): {', '.join(missing)}")
    imgs = {f: _check_pixels(faces[f]) for f in FACE_NAMES}
    shapes = {f: im.shape[:2] for f, im in imgs.items()}
    N = shapes["posx"][0]
    bad = [f"{f} {h}×{w}" for f, (h, w) in shapes.items() if (h, w) != (N, N)]
    if bad:
        raise ValueError(f"cubemap faces must all be square and {N}×{N}; got {', '.join(bad)}")
    w = cubemap_texel_solid_angles(N).reshape(-1)
    out = np.zeros((sh.sh_count(L), 3))
    for f in FACE_NAMES:
        out += project_directions(cubemap_directions(f, N).reshape(-1, 3),
                                  imgs[f].reshape(-1, 3), w, L)
    return out


def sample_cubemap(faces, dirs) -> np.ndarray:
    """Bilinearly sample six faces (dict by :data:`FACE_NAMES`) at Blender directions (N, 3)."""
    imgs = {f: _check_pixels(faces[f]).astype(np.float64) for f in FACE_NAMES}
    N = imgs["posx"].shape[0]
    d = np.asarray(dirs, np.float64)
    g = np.stack([d[:, 0], d[:, 2], -d[:, 1]], axis=1)  # Blender → GL
    ax = np.abs(g).argmax(axis=1)
    out = np.zeros((d.shape[0], 3))
    table = {  # face: (major axis, sign, sc, tc) in the OpenGL cube-map convention
        "posx": (0, 1, lambda v: -v[:, 2], lambda v: -v[:, 1]),
        "negx": (0, -1, lambda v: v[:, 2], lambda v: -v[:, 1]),
        "posy": (1, 1, lambda v: v[:, 0], lambda v: v[:, 2]),
        "negy": (1, -1, lambda v: v[:, 0], lambda v: -v[:, 2]),
        "posz": (2, 1, lambda v: v[:, 0], lambda v: -v[:, 1]),
        "negz": (2, -1, lambda v: -v[:, 0], lambda v: -v[:, 1]),
    }
    for face, (axis, sign, sc, tc) in table.items():
        sel = (ax == axis) & (np.sign(g[:, axis]) == sign)
        if not sel.any():
            continue
        v = g[sel]
        ma = np.abs(v[:, axis])
        col = np.clip((sc(v) / ma + 1) * 0.5 * N - 0.5, 0, N - 1)
        row = np.clip((tc(v) / ma + 1) * 0.5 * N - 0.5, 0, N - 1)
        c0, r0 = np.floor(col).astype(int), np.floor(row).astype(int)
        c1, r1 = np.minimum(c0 + 1, N - 1), np.minimum(r0 + 1, N - 1)
        fc, fr = (col - c0)[:, None], (row - r0)[:, None]
        im = imgs[face]
        out[sel] = ((1 - fc) * (1 - fr) * im[r0, c0] + fc * (1 - fr) * im[r0, c1]
                    + (1 - fc) * fr * im[r1, c0] + fc * fr * im[r1, c1])
    return out


def cubemap_to_equirect(faces, H: int) -> np.ndarray:
    """Resample a cubemap to an ``(H, 2H, 3)`` equirect (row 0 at the top), bilinear per face."""
    return sample_cubemap(faces, equirect_directions(H, 2 * H).reshape(-1, 3)).reshape(H, 2 * H, 3)


def project_constant(rgb, L: int) -> np.ndarray:
    """A constant environment ``rgb`` → ``(K, 3)``: only ``L00 = 2√π · rgb`` is non-zero."""
    out = np.zeros((sh.sh_count(L), 3))
    out[0] = 2.0 * math.sqrt(math.pi) * np.broadcast_to(np.asarray(rgb, np.float64), 3)
    return out


# --------------------------------------------------------------------------- image I/O
@dataclass
class LoadedImage:
    """Linear RGB pixels ``(H, W, 3)`` float32, row 0 at the top, plus what was fixed."""

    pixels: np.ndarray
    path: str = ""
    colorspace: str = "linear"
    warnings: list = field(default_factory=list)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (IEC 61966-2-1)."""
    c = np.asarray(c, dtype=np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def sanitize(pixels: np.ndarray, warnings: list | None = None) -> np.ndarray:
    """Replace NaN/Inf by 0 and clamp negative radiance to 0, noting what was changed."""
    p = np.asarray(pixels, dtype=np.float32)
    finite = np.isfinite(p)
    n_bad = int(p.size - np.count_nonzero(finite))
    n_neg = int(np.count_nonzero(p[finite] < 0))
    if n_bad or n_neg:
        p = np.where(finite & (p > 0), p, np.float32(0))
        if warnings is not None:
            if n_bad:
                warnings.append(f"{n_bad} NaN/Inf pixel value(s) replaced by 0")
            if n_neg:
                warnings.append(f"{n_neg} negative pixel value(s) clamped to 0")
    return p


def load_image(path: str) -> LoadedImage:
    """Read an image with OpenImageIO as linear RGB float32 (row 0 at the top).

    8- and 16-bit integer files (PNG, JPEG, …) are taken as sRGB unless the file says it
    is linear; float files (EXR, HDR) are kept linear. Grey is replicated to RGB, alpha is
    dropped. NaN/Inf/negative values are replaced (see :func:`sanitize`) and reported.
    Raises ``ValueError`` with the file name when it cannot be read.
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"cannot read image {path!r}: {oiio.geterror() or 'unknown format'}")
    try:
        spec = inp.spec()
        data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    finally:
        inp.close()
    if data is None or spec.width < 1 or spec.height < 1:
        raise ValueError(f"cannot read image {path!r}: {oiio.geterror() or 'no pixels'}")
    data = np.asarray(data, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    warnings: list = []
    fmt = str(spec.format)
    declared = str(spec.getattribute("oiio:ColorSpace") or "").lower()
    is_integer = fmt in ("uint8", "uint16", "int8", "int16")
    linear_declared = "linear" in declared or declared in ("scene_linear", "lin_rec709")
    colorspace = "linear"
    if is_integer and not linear_declared:
        colorspace = "sRGB"
    data = _check_channels(data, path)
    data = sanitize(data, warnings)
    if colorspace == "sRGB":
        data = srgb_to_linear(data)
    return LoadedImage(np.ascontiguousarray(data), str(path), colorspace, warnings)


def save_image(path, pixels) -> None:
    """Write ``pixels`` (H, W, C), row 0 at the top, with OpenImageIO: uint8 arrays as 8-bit,
    anything else as 32-bit float (use a float format: EXR/HDR). Raises ``ValueError``."""
    import OpenImageIO as oiio

    data = np.ascontiguousarray(pixels)
    if data.ndim == 2:
        data = data[:, :, None]
    fmt = oiio.UINT8 if data.dtype == np.uint8 else oiio.FLOAT
    if fmt == oiio.FLOAT:
        data = data.astype(np.float32)
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise ValueError(f"cannot write {path!r}: {oiio.geterror()}")
    try:
        if not out.open(str(path), oiio.ImageSpec(data.shape[1], data.shape[0], data.shape[2], fmt)) \
                or not out.write_image(data):
            raise ValueError(f"cannot write {path!r}: {out.geterror()}")
    finally:
        out.close()


def _check_channels(data: np.ndarray, path) -> np.ndarray:
    c = data.shape[2]
    if c == 1:
        return np.repeat(data, 3, axis=2)
    if c == 2:  # grey + alpha
        return np.repeat(data[:, :, :1], 3, axis=2)
    if c >= 3:
        return data[:, :, :3]
    raise ValueError(f"image {path!r} has no colour channels")


_EXTENSIONS = (".exr", ".hdr", ".png", ".jpg", ".jpeg", ".tif", ".tiff")


def load_cubemap_folder(folder: str) -> tuple[dict, list]:
    """Load ``posx … negz`` (any of .exr/.hdr/.png/.jpg/.tif) from ``folder``.

    Returns ``(faces, warnings)``; raises ``ValueError`` naming the missing or bad face.
    """
    import os

    if not os.path.isdir(folder):
        raise ValueError(f"cubemap folder {folder!r} does not exist")
    found: dict = {}
    for n in sorted(os.listdir(folder)):
        stem, ext = os.path.splitext(n)
        if ext.lower() in _EXTENSIONS and stem.lower() in FACE_NAMES:
            found.setdefault(stem.lower(), []).append(n)
    twice = {f: ns for f, ns in found.items() if len(ns) > 1}
    if twice:  # which one was read depended on the folder's listing order
        detail = "; ".join(f"{f}: {', '.join(ns)}" for f, ns in sorted(twice.items()))
        raise ValueError(f"cubemap folder {folder!r} holds a face more than once ({detail}): keep one file per face")
    names = {f: ns[0] for f, ns in found.items()}
    missing = [f for f in FACE_NAMES if f not in names]
    if missing:
        raise ValueError(f"cubemap folder {folder!r} is missing face(s): {', '.join(missing)}")
    odd = [names[f] for f in FACE_NAMES if not os.path.isfile(os.path.join(folder, names[f]))]
    if odd:  # a FIFO or a device would block the image reader
        raise ValueError(f"cubemap folder {folder!r}: {', '.join(odd)} is not a regular file")
    faces, warnings = {}, []
    for f in FACE_NAMES:
        img = load_image(os.path.join(folder, names[f]))
        faces[f] = img.pixels
        warnings += [f"{f}: {w}" for w in img.warnings]
    sizes = {f: faces[f].shape[:2] for f in FACE_NAMES}
    if len(set(sizes.values())) != 1 or any(h != w for h, w in sizes.values()):
        detail = ", ".join(f"{f} {h}×{w}" for f, (h, w) in sizes.items())
        raise ValueError(f"cubemap faces in {folder!r} must be equal squares: {detail}")
    return faces, warnings

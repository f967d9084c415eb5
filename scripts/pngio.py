"""Small image helpers for the demo and its figures: sRGB tone mapping, box downsampling."""

from __future__ import annotations

import numpy as np


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb8(linear_rgb: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear RGB (H, W, 3 or more: the first three) → 8-bit sRGB, row 0 at the top."""
    return (linear_to_srgb(np.asarray(linear_rgb, np.float64)[..., :3] * exposure) * 255 + 0.5).astype(np.uint8)


def box_downsample(img: np.ndarray, factor: int) -> np.ndarray:
    h, w, c = img.shape
    h2, w2 = h // factor, w // factor
    return img[:h2 * factor, :w2 * factor].reshape(h2, factor, w2, factor, c).mean(axis=(1, 3))

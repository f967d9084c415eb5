"""Labelled figure sheets for the demo: panels side by side, each under a title, and difference
images in false colour (one scale, stated in the label)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pngio import srgb8  # noqa: F401  (the figures' tone mapping: figures.srgb8)

LABEL_HEIGHT = 22


def heat(difference: np.ndarray, full_scale: float) -> np.ndarray:
    """|difference| (H, W) or (H, W, 3) in false colour: black 0, red, yellow, white at ``full_scale``."""
    d = np.abs(np.asarray(difference, np.float64))
    d = d.max(axis=-1) if d.ndim == 3 else d
    t = np.clip(d / max(full_scale, 1e-12), 0.0, 1.0)[..., None]
    ramp = np.concatenate([np.clip(3 * t, 0, 1), np.clip(3 * t - 1, 0, 1), np.clip(3 * t - 2, 0, 1)], axis=-1)
    return (ramp * 255 + 0.5).astype(np.uint8)


def sheet(path: Path, panels: list, columns: int | None = None, caption: str = "") -> None:
    """Write ``panels`` — ``(title, uint8 (H, W, 3))`` — as one PNG, each under its title, in
    ``columns`` columns (default: one row), with an optional caption line at the bottom."""
    from PIL import Image, ImageDraw, ImageFont

    columns = columns or len(panels)
    h = max(p.shape[0] for _, p in panels)
    w = max(p.shape[1] for _, p in panels)
    rows = -(-len(panels) // columns)
    cap = LABEL_HEIGHT if caption else 0
    canvas = Image.new("RGB", (columns * w, rows * (h + LABEL_HEIGHT) + cap), (24, 24, 24))
    draw = ImageDraw.Draw(canvas)
    font = ImageFont.load_default(size=14)
    for i, (title, pixels) in enumerate(panels):
        x, y = (i % columns) * w, (i // columns) * (h + LABEL_HEIGHT)
        draw.text((x + 6, y + 3), title, fill=(235, 235, 235), font=font)
        canvas.paste(Image.fromarray(np.ascontiguousarray(pixels[..., :3])), (x, y + LABEL_HEIGHT))
    if caption:
        draw.text((6, canvas.height - cap + 3), caption, fill=(200, 200, 200), font=font)
    canvas.save(path)


def read_png(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))

"""A picture of a simulation's current state, written to an image file."""

from __future__ import annotations

import cv2

from space_ti.io import atomic_path, check_image_output
from space_ti.render.frame import render


def write_image(img, path) -> None:
    """An RGB image to PNG/JPEG/... atomically (OpenCV wants BGR)."""
    with atomic_path(check_image_output(path)) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not encode {path}")


def save_snapshot(sim, path, env: int = 0, overlay: str | None = None, px_per_cell: float = 4) -> None:
    write_image(render(sim, env, px_per_cell, overlay=overlay), path)

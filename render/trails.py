"""Trajectory ink: how much robot path crosses each output pixel.

A path is a polyline of per-tick poses. Each tick's segment is sampled at sub-pixel spacing and every
sample is splatted bilinearly with its share of the segment length, so the result is path length per
pixel (about 1 per line crossing a pixel): anti-aliased thin lines whose overlaps add up, cheaply for
hundreds of robots over thousands of ticks. A robot standing still adds nothing.
"""

from __future__ import annotations

import math

import numpy as np

from space_ti.render.frame import to_pixels


def add_paths(density: np.ndarray, poses: np.ndarray, cell: float, px_per_cell: float) -> None:
    """Add the segments between consecutive rows of `poses` (T, N, >=2 metres) to `density` (h, w)."""
    if poses.shape[0] < 2:
        return
    h, w = density.shape
    T, N = poses.shape[:2]
    p = to_pixels(poses[..., :2].reshape(-1, 2), cell, px_per_cell, h).reshape(T, N, 2)
    a, b = p[:-1].reshape(-1, 2), p[1:].reshape(-1, 2)
    seg = b - a
    length = np.hypot(seg[:, 0], seg[:, 1])
    steps = max(1, int(math.ceil(float(length.max(initial=0.0)) / 0.5)))
    for k in range(steps):
        q = a + seg * ((k + 0.5) / steps)
        splat(density, q, length / steps)


def splat(density: np.ndarray, q: np.ndarray, weight: np.ndarray) -> None:
    """Bilinear deposit of `weight` at pixel-centre coordinates `q` (x, y)."""
    h, w = density.shape
    x, y = q[:, 0] - 0.5, q[:, 1] - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    flat = density.reshape(-1)
    for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xi, yi = x0 + dx, y0 + dy
        ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
        flat += np.bincount(yi[ok] * w + xi[ok], weights=(weight * wt)[ok], minlength=h * w).astype(flat.dtype)

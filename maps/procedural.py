"""The embedded default building: a corridor spine with rooms on both sides, drawn from a seed."""

from __future__ import annotations

import math

import numpy as np

from space_ti.errors import SpaceError

MIN_ROOM_W = 2.4            # m, narrowest room along the corridor
MIN_ROOM_D = 2.5            # m, shallowest room away from the corridor
DOOR_CLEAR = 0.3            # m, door frame left between a doorway and a room corner


class _Grid:
    def __init__(self, width: float, height: float, cell: float):
        self.cell = cell
        self.occ = np.zeros((int(math.ceil(height / cell)), int(math.ceil(width / cell))), np.uint8)

    def wall(self, x0, y0, x1, y1):
        """Every cell the rectangle overlaps: a wall of any thickness stays closed."""
        c = self.cell
        self.occ[max(0, int(math.floor(y0 / c))):int(math.ceil(y1 / c)),
                 max(0, int(math.floor(x0 / c))):int(math.ceil(x1 / c))] = 1

    def opening(self, x0, y0, x1, y1, along_x: bool):
        """Across the wall, every cell the wall drew; along it, only cells inside the doorway, so the
        doorway is never wider than asked."""
        c = self.cell
        inner = lambda a, b: slice(int(math.ceil(a / c - 1e-9)), int(math.floor(b / c + 1e-9)))
        outer = lambda a, b: slice(max(0, int(math.floor(a / c))), int(math.ceil(b / c)))
        if along_x:
            self.occ[outer(y0, y1), inner(x0, x1)] = 0
        else:
            self.occ[inner(y0, y1), outer(x0, x1)] = 0


def _split(rng, total: float, n: int, lo: float) -> np.ndarray:
    """n widths >= lo summing to total, random but not wildly unequal."""
    w = rng.uniform(1.0, 2.0, n)
    return lo + (total - n * lo) * w / w.sum()


def build(seed: int, width: float, height: float, rooms: int, cell: float, door_width: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    outer = float(rng.uniform(0.15, 0.2))
    corridor = float(rng.uniform(1.6, 2.4))
    n_top = (rooms + 1) // 2
    n_bot = rooms - n_top
    inner_w = width - 2 * outer
    inner_h = height - 2 * outer
    need_w = max(n_top, 1) * (MIN_ROOM_W + 0.2)
    need_h = corridor + 2 * (MIN_ROOM_D + 0.2) if n_bot else corridor + MIN_ROOM_D + 0.2
    if inner_w < need_w or inner_h < need_h:
        raise SpaceError(f"procedural map: {rooms} rooms need at least {need_w + 2 * outer:.1f} x "
                         f"{need_h + 2 * outer:.1f} m, got {width} x {height} m")
    if door_width >= MIN_ROOM_W - 2 * DOOR_CLEAR:
        raise SpaceError(f"procedural map: door_width {door_width} m does not fit a {MIN_ROOM_W} m room wall")
    g = _Grid(width, height, cell)
    g.wall(0, 0, width, outer)
    g.wall(0, height - outer, width, height)
    g.wall(0, 0, outer, height)
    g.wall(width - outer, 0, width, height)

    # The corridor sits near the middle; the side with more rooms gets the deeper share when unbalanced.
    slack = inner_h - need_h
    if n_bot:
        c_lo = outer + MIN_ROOM_D + 0.2 + slack * float(rng.uniform(0.35, 0.65))
    else:
        c_lo = outer
    c_hi = c_lo + corridor

    def side(n, y_wall0, y_wall1, y_room0, y_room1):
        if n == 0:
            return
        t = float(rng.uniform(0.1, 0.2))
        g.wall(outer, y_wall0, width - outer, y_wall1)
        widths = _split(rng, inner_w, n, MIN_ROOM_W)
        xs = outer + np.concatenate([[0.0], np.cumsum(widths)])
        for k in range(1, n):
            g.wall(xs[k] - t / 2, y_room0, xs[k] + t / 2, y_room1)
        for k in range(n):
            a, b = xs[k] + t / 2 + DOOR_CLEAR, xs[k + 1] - t / 2 - DOOR_CLEAR - door_width
            dx = float(rng.uniform(a, b))
            g.opening(dx, y_wall0, dx + door_width, y_wall1, along_x=True)
            # Some neighbouring rooms share a connecting door, as suites and offices often do.
            if k + 1 < n and rng.random() < 0.3:
                lo_y, hi_y = y_room0 + DOOR_CLEAR, y_room1 - DOOR_CLEAR - door_width
                dy = float(rng.uniform(lo_y, hi_y))
                g.opening(xs[k + 1] - t / 2, dy, xs[k + 1] + t / 2, dy + door_width, along_x=False)

    t_lo = float(rng.uniform(0.1, 0.2))
    t_hi = float(rng.uniform(0.1, 0.2))
    side(n_bot, c_lo - t_lo, c_lo, outer, c_lo - t_lo)
    side(n_top, c_hi, c_hi + t_hi, c_hi + t_hi, height - outer)
    return np.pad(g.occ, 1, constant_values=1)

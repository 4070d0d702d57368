"""What a map means for a robot of a given radius, and the grids a run lays over it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.maps import cspace_mask, reachable_mask, start_point


@dataclass(frozen=True)
class Layout:
    """What a map means for a robot of a given radius: computed once per (map, radius)."""

    cspace: np.ndarray
    reach: np.ndarray
    start: tuple[int, int]
    reach_cells: int


def layout_of(plan, radius: float) -> Layout:
    cspace = cspace_mask(plan.occ, plan.cell, radius)
    if not cspace.any():
        raise SpaceError(f"{plan.name}: no free space is wide enough for a robot of radius {radius} m")
    start = start_point(plan.occ, cspace)
    reach = reachable_mask(plan.occ, plan.cell, radius, start)
    return Layout(cspace, reach, start, int(reach.sum()))


def bucket_size(cfg: SimConfig) -> float:
    """Spatial-hash bucket side in metres: two robots in non-adjacent buckets cannot touch within a tick."""
    return 2 * cfg.robot_radius + max(cfg.contact_clearance, 2 * cfg.wheel_speed * cfg.tick) + 0.01


def density_shape(map_shape: tuple[int, int], cell: float, density_cell: float) -> tuple[int, int]:
    H, W = map_shape
    return int(math.ceil(H * cell / density_cell)), int(math.ceil(W * cell / density_cell))


def density_grid(reach: np.ndarray, cell: float, density_cell: float) -> np.ndarray:
    """(Hd, Wd) mask of density cells holding reachable free space; a density cell spans whole
    occupancy cells only when `density_cell` is a multiple of `cell`, else cells are assigned by centre."""
    Hd, Wd = density_shape(reach.shape, cell, density_cell)
    ys, xs = np.nonzero(reach)
    mask = np.zeros((Hd, Wd), bool)
    mask[np.minimum(((ys + 0.5) * cell / density_cell).astype(int), Hd - 1),
         np.minimum(((xs + 0.5) * cell / density_cell).astype(int), Wd - 1)] = True
    return mask

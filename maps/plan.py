"""The FloorPlan value shared by every reader and the generator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from space_ti.errors import SpaceError

# 40 M cells is a 632 m square at 0.1 m: far beyond any floor we simulate, small enough to allocate safely.
MAX_CELLS = 40_000_000


@dataclass(frozen=True)
class FloorPlan:
    name: str
    occ: np.ndarray
    cell: float
    source: str
    doors_carved: int              # doors joining free components cut off from the building
    content_hash: str
    gap_doors_carved: int = 0      # doors into regions cut off by gaps narrower than the robot

    @property
    def width_m(self) -> float:
        return self.occ.shape[1] * self.cell

    @property
    def height_m(self) -> float:
        return self.occ.shape[0] * self.cell


def check_positive(label: str, name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpaceError(f"{label}: {name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise SpaceError(f"{label}: {name} must be a positive finite number, got {value!r}")
    return v


def grid_shape(label: str, width_m: float, height_m: float, cell: float, pad: int) -> tuple[int, int]:
    """(H, W) of a grid covering width_m x height_m plus `pad` cells each side; refuses it above MAX_CELLS."""
    if not (math.isfinite(width_m) and math.isfinite(height_m)):
        raise SpaceError(f"{label}: map extent is not finite")
    w = int(math.ceil(width_m / cell)) + 2 * pad
    h = int(math.ceil(height_m / cell)) + 2 * pad
    if w * h > MAX_CELLS:
        raise SpaceError(f"{label}: map of {width_m:.1f} x {height_m:.1f} m needs {w} x {h} = {w * h} cells "
                         f"at {cell} m, over the limit of {MAX_CELLS}")
    return h, w

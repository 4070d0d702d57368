"""Contact anatomy: where, in which kind of encounter and when a run's counted contact pair-ticks happen.

The kernel (`kernels/metrics.py`) counts every counted contact pair once into a per-environment heat map
(the cell of the pair's midpoint) and into one of the encounter counters below; this module classifies the
free cells of a scene into places, splits the heat map by place and the per-tick contact curve by phase of
the run. Everything is integer, so the splits are exact and sum to the run's `contacts`. Taichi-free: the
report and `space-ti params` use it without starting Taichi.
"""

from __future__ import annotations

import math

import numpy as np

from space_ti.config import SimConfig

# Places of a free cell, in the order of the class numbers `place_classes` returns.
PLACES = ("start", "narrow", "corridor", "room")
START, NARROW, CORRIDOR, ROOM = range(len(PLACES))

# Encounters, in the order of the kernel's counters (`SwarmState.encounters`).
ENCOUNTERS = ("head_on", "crossing", "following", "jam")
HEAD_ON, CROSSING, FOLLOWING, JAM = range(len(ENCOUNTERS))
# Both robots of a jammed pair move slower than this fraction of the wheel speed this tick.
JAM_SPEED_FRACTION = 0.25
# Headings within 45 degrees of opposite are head-on, within 45 degrees of equal following.
ALIGNED_COS = math.cos(math.radians(45.0))

# Phases of the counted stretch (start-up window to the run's end): its first tenth, the middle, its last tenth.
PHASES = ("first", "middle", "last")
PHASE_TENTHS = 10

KINDS = {"where": PLACES, "encounter": ENCOUNTERS, "when": PHASES}


def columns() -> list[str]:
    """Flat names of every split count (`where_start`, ..., `when_last`), as the database stores them."""
    return [f"{kind}_{name}" for kind, names in KINDS.items() for name in names]


def flatten(anatomy: dict) -> dict[str, int]:
    return {f"{kind}_{name}": anatomy[kind][name] for kind, names in KINDS.items() for name in names}


def _runs(free: np.ndarray) -> np.ndarray:
    """Per cell, the length in cells of the run of free cells along its row that holds it (0 off free)."""
    H, W = free.shape
    pad = np.zeros((H, W + 2), np.int8)
    pad[:, 1:-1] = free
    step = np.diff(pad, axis=1)
    lengths = np.nonzero(step == -1)[1] - np.nonzero(step == 1)[1]
    run = np.cumsum((step[:, :W] == 1).ravel()).reshape(H, W)
    return np.where(free, lengths[np.maximum(run - 1, 0)] if lengths.size else 0, 0)


def free_runs(free: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) lengths in metres of the free runs through every cell along its row and along its column. The
    shorter is the free width there: a room's corner is as wide as the room, a doorway as wide as its gap.
    Floorplans are drawn along the axes; a diagonal run would make every corner narrow."""
    return _runs(free) * cell, _runs(free.T).T * cell


def _disk(diameter_cells: float) -> np.ndarray:
    """A digital disk of the odd diameter nearest `diameter_cells`: an even one has no centre cell, and
    OpenCV's dilation does not mirror it, so a closing would shift by a cell."""
    import cv2

    k = max(1, 2 * int(math.floor((diameter_cells - 1.0) / 2.0 + 0.5)) + 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def _classify_stretches(mask: np.ndarray, classes: np.ndarray, long_cells: float, short_class: int) -> None:
    """Every 8-connected component of `mask`: a corridor if its bounding box is at least `long_cells` long
    (integer sizes, so the class never depends on float rounding), else `short_class` (ROOM leaves it as is)."""
    import cv2

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    for k in range(1, n):
        x, y, w, h = stats[k, :4]
        crop = (slice(y, y + h), slice(x, x + w))
        classes[crop][labels[crop] == k] = CORRIDOR if max(w, h) >= long_cells else short_class


def place_classes(occ: np.ndarray, cell: float, start_xy: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """(H, W) uint8 place class (`PLACES`) of every cell of a scene, walls included (they take the class of
    the nearest free cell, since a pair's midpoint can fall into a wall's cell at a corner).

    A stretch of free space narrower than `corridor_width` (`free_runs`) and at least `corridor_length`
    long is a *corridor*; a shorter stretch narrower than `narrow_width` is a *narrow* passage, or doorway,
    and so are the room cells within half that width of it, its approaches; the rest is *room*. Cells
    within `start_radius` of a start-lattice point are the *start* area, whatever else they are. Distances
    are scipy's exact Euclidean transform (OpenCV's can differ in the last bit between processes).
    """
    import cv2
    from scipy import ndimage

    free = occ == 0
    along_row, along_column = free_runs(free, cell)
    width = np.minimum(along_row, along_column)
    # A stretch is narrow across one direction: a side door of a corridor is narrow along the corridor,
    # the corridor across it, so telling the two apart keeps the door from joining the corridor's stretch.
    directions = (along_row <= along_column, along_row > along_column)
    long_cells = cfg.corridor_length / cell
    classes = np.full(occ.shape, ROOM, np.uint8)
    # In front of a side door a corridor's cells are wide both ways (one run goes through the door): a
    # closing by a disk that passes no doorway bridges such gaps before a stretch's length is taken.
    disk = _disk(cfg.narrow_width / cell)
    for limit, short_class in ((cfg.corridor_width, ROOM), (cfg.narrow_width, NARROW)):
        for across in directions:
            stretch = cv2.morphologyEx((free & across & (width < limit)).astype(np.uint8), cv2.MORPH_CLOSE, disk)
            _classify_stretches(free & stretch.astype(bool), classes, long_cells, short_class)
    to_narrow = ndimage.distance_transform_edt(classes != NARROW)
    classes[free & (classes == ROOM) & (to_narrow <= cfg.narrow_width / 2 / cell)] = NARROW
    off_lattice = np.ones(occ.shape, bool)
    iy = np.clip((start_xy[:, 1] / cell).astype(int), 0, occ.shape[0] - 1)
    ix = np.clip((start_xy[:, 0] / cell).astype(int), 0, occ.shape[1] - 1)
    off_lattice[iy, ix] = False
    classes[free & (ndimage.distance_transform_edt(off_lattice) <= cfg.start_radius / cell)] = START
    if free.any() and not free.all():
        nearest = ndimage.distance_transform_edt(~free, return_distances=False, return_indices=True)
        classes = classes[nearest[0], nearest[1]]
    return classes


def where_split(heat: np.ndarray, classes: np.ndarray) -> dict[str, int]:
    """Contact pair-ticks per place, from a heat map of pair-ticks per cell."""
    heat = np.asarray(heat, np.int64)
    return {name: int(heat[classes == k].sum()) for k, name in enumerate(PLACES)}


def when_split(counted_curve: np.ndarray) -> dict[str, int]:
    """Contact pair-ticks in the first tenth, the middle and the last tenth of the counted stretch, from its
    per-tick contact curve (tick k of L is in the first tenth if 10 k < L, else in the last if
    10 (L - 1 - k) < L: integer tests, so every tick is in exactly one phase)."""
    curve = np.asarray(counted_curve, np.int64)
    L = curve.size
    k = np.arange(L)
    first = PHASE_TENTHS * k < L
    last = ~first & (PHASE_TENTHS * (L - 1 - k) < L)
    return {"first": int(curve[first].sum()), "middle": int(curve[~first & ~last].sum()),
            "last": int(curve[last].sum())}


def encounter_split(counts) -> dict[str, int]:
    return {name: int(counts[k]) for k, name in enumerate(ENCOUNTERS)}

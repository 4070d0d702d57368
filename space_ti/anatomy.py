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


def free_width(free: np.ndarray, cell: float) -> np.ndarray:
    """(H, W) free width in metres at every cell: the shorter of the free runs through it along its row and
    its column. A room's corner is as wide as the room, a doorway as wide as its gap (floorplans are drawn
    along the axes; a diagonal run would make every corner narrow)."""
    return np.minimum(_runs(free), _runs(free.T).T) * cell


def _disk(diameter_cells: float) -> np.ndarray:
    """A digital disk of the odd diameter nearest `diameter_cells`: an even one has no centre cell, and
    OpenCV's dilation does not mirror it, so a closing would shift by a cell."""
    import cv2

    k = max(1, 2 * int(math.floor((diameter_cells - 1.0) / 2.0 + 0.5)) + 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def _long_side(component: np.ndarray) -> float:
    """Longer side, in cells, of the smallest rotated rectangle around a component's cells."""
    import cv2

    ys, xs = np.nonzero(component)
    (_, _), (w, h), _ = cv2.minAreaRect(np.stack([xs, ys], axis=1).astype(np.float32))
    return max(w, h) + 1.0


def _classify_stretches(mask: np.ndarray, classes: np.ndarray, long_cells: float, short_class: int) -> None:
    """Every 8-connected component of `mask`: a corridor if it is at least `long_cells` long, else
    `short_class` (which may be ROOM, to leave it as it is)."""
    import cv2

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    for k in range(1, n):
        x, y, w, h = stats[k, :4]
        crop = (slice(y, y + h), slice(x, x + w))
        comp = labels[crop] == k
        classes[crop][comp] = CORRIDOR if _long_side(comp) >= long_cells else short_class


def place_classes(occ: np.ndarray, cell: float, start_xy: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """(H, W) uint8 place class (`PLACES`) of every cell of a scene, walls included (they take the class of
    the nearest free cell, since a pair's midpoint can fall into a wall's cell at a corner).

    A stretch of free space narrower than `corridor_width` (`free_width`) and at least `corridor_length`
    long is a *corridor*; a shorter stretch narrower than `narrow_width` is a *narrow* passage, or doorway,
    and so are the room cells within half that width of it, its approaches; the rest is *room*. Cells within `start_radius` of a start-lattice point are the *start* area, whatever else they are.
    """
    import cv2
    from scipy import ndimage

    free = occ == 0
    width = free_width(free, cell)
    long_cells = cfg.corridor_length / cell
    classes = np.full(occ.shape, ROOM, np.uint8)
    _classify_stretches(free & (width < cfg.corridor_width), classes, long_cells, ROOM)
    # In front of a side door a corridor's cells are wide both ways (the run goes through the door); a
    # closing by a disk that passes no doorway gives such gaps back to the corridor.
    disk = _disk(cfg.narrow_width / cell)
    closed = cv2.morphologyEx((classes == CORRIDOR).astype(np.uint8), cv2.MORPH_CLOSE, disk).astype(bool)
    classes[free & closed] = CORRIDOR
    # A doorway off a corridor joins the corridor's stretch; it is a doorway all the same.
    _classify_stretches(free & (width < cfg.narrow_width), classes, long_cells, NARROW)
    to_narrow = cv2.distanceTransform((classes != NARROW).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    classes[free & (classes == ROOM) & (to_narrow * cell <= cfg.narrow_width / 2)] = NARROW
    lattice = np.ones(occ.shape, np.uint8)
    iy = np.clip((start_xy[:, 1] / cell).astype(int), 0, occ.shape[0] - 1)
    ix = np.clip((start_xy[:, 0] / cell).astype(int), 0, occ.shape[1] - 1)
    lattice[iy, ix] = 0
    near_start = cv2.distanceTransform(lattice, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * cell <= cfg.start_radius
    classes[free & near_start] = START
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

"""Post-processing of raw grids (exterior removal, door carving) and the geometry the simulator asks of a map."""

from __future__ import annotations

import math

import cv2
import numpy as np

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.io import atomic_path, check_image_output

MIN_ROOM_M2 = 1.0           # isolated free space smaller than this is a drawing artefact, not a room


def _disk(r_cells: float) -> np.ndarray:
    k = int(math.floor(r_cells))
    d = np.arange(-k, k + 1)
    return (np.hypot(d[:, None], d[None, :]) <= r_cells + 1e-9).astype(np.uint8)


def _components(mask: np.ndarray):
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    return n, labels, stats[:, cv2.CC_STAT_AREA]


def remove_exterior(occ: np.ndarray, cell: float, close_m: float) -> np.ndarray:
    """Turn the free space around the building into obstacle.

    The outside is what a flood from the array edge reaches once openings narrower than close_m are
    closed (obstacles dilated by close_m/2); dilating that flood back by the same amount recovers the
    outside right up to the outer walls.
    """
    r = close_m / 2 / cell
    pad = int(math.ceil(r)) + 2
    obst = np.pad(occ, pad, constant_values=0)
    disk = _disk(r)
    closed_free = cv2.dilate(obst, disk) == 0
    _, labels, _ = _components(closed_free)
    seed = labels[0, 0]
    outside = (labels == seed) if seed else np.zeros_like(closed_free)
    outside = (cv2.dilate(outside.astype(np.uint8), disk) > 0) & (obst == 0)
    out = obst.copy()
    out[outside] = 1
    return out[pad:-pad, pad:-pad]


def _nearest_pair(labels: np.ndarray, main: int, others: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(iy, ix) of the cell of `others` nearest to component `main`, and that nearest cell of `main`."""
    not_main = (labels != main).astype(np.uint8)
    dist, nearest = cv2.distanceTransformWithLabels(not_main, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    d = np.where(others, dist, np.inf)
    p = np.unravel_index(int(np.argmin(d)), d.shape)
    main_cells = np.argwhere(not_main == 0)       # DIST_LABEL_PIXEL numbers zero pixels in raster order
    return np.array(p), main_cells[nearest[p] - 1]


def _carve_door(occ: np.ndarray, p: np.ndarray, q: np.ndarray, half: float) -> None:
    """Open a straight door of width 2 * half cells from cell p to cell q, in place."""
    a = np.array([p[1], p[0]], float)
    b = np.array([q[1], q[0]], float)
    v = b - a
    v = v / (np.linalg.norm(v) or 1.0)
    nrm = np.array([-v[1], v[0]]) * half
    # Running the door half its width past both ends makes it a real opening even when the nearest
    # pair of cells meets across a wall corner, where the straight gap between them is a mere slit.
    a, b = a - v * half, b + v * half
    rect = np.array([a - nrm, b - nrm, b + nrm, a + nrm])
    pts = np.round(rect * 256).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillConvexPoly(occ, pts, 0, cv2.LINE_8, 8)
    cv2.line(occ, (int(p[1]), int(p[0])), (int(q[1]), int(q[0])), 0, 1, cv2.LINE_4)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1


def carve_doors(occ: np.ndarray, cell: float, door_width: float, min_area_m2: float = MIN_ROOM_M2) -> tuple[np.ndarray, int]:
    """Join every free component of at least min_area_m2 to the largest one with straight doors.

    Components are joined nearest-first to the growing main building, so a room behind another room gets a
    door into its neighbour rather than a tunnel to the far-away main one.
    """
    occ = occ.copy()
    n, labels, areas = _components(occ == 0)
    if n <= 1:
        return occ, 0
    small = np.flatnonzero(areas * cell * cell < min_area_m2)
    small = small[small > 0]
    main = 1 + int(np.argmax(areas[1:]))
    occ[np.isin(labels, small[small != main])] = 1
    doors = 0
    half = door_width / cell / 2
    for _ in range(n):
        n, labels, areas = _components(occ == 0)
        if n <= 2:
            break
        main = 1 + int(np.argmax(areas[1:]))
        p, q = _nearest_pair(labels, main, (labels > 0) & (labels != main))
        _carve_door(occ, p, q, half)
        doors += 1
    return occ, doors


def _rooms_behind_gaps(occ: np.ndarray, cell: float, radius: float, min_area_m2: float):
    """Configuration-space components, the largest, and the others whose body-swept free area (as
    reachable_mask grows a component) is at least min_area_m2."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cspace_mask(occ, cell, radius).astype(np.uint8),
                                                           connectivity=4)
    if n <= 2:
        return labels, 0, []
    main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    disk = _disk(math.ceil(radius / cell))
    k = disk.shape[0] // 2
    rooms = []
    for c in range(1, n):
        if c == main:
            continue
        x, y, w, h = stats[c, :4]
        y0, x0 = max(y - k, 0), max(x - k, 0)
        window = (slice(y0, y + h + k), slice(x0, x + w + k))
        grown = cv2.dilate((labels[window] == c).astype(np.uint8), disk) > 0
        if float((grown & (occ[window] == 0)).sum()) * cell * cell >= min_area_m2:
            rooms.append(c)
    return labels, main, rooms


def carve_gap_doors(occ: np.ndarray, cell: float, door_width: float, radius: float,
                    min_area_m2: float = MIN_ROOM_M2) -> tuple[np.ndarray, int]:
    """Join free regions that touch the building only through gaps narrower than the robot.

    Such a region is one free component with the rest, so carve_doors leaves it alone, but the robot's
    configuration space splits there and the reachable ground truth would drop it without a word. Every
    configuration-space component whose body-swept area is at least min_area_m2 is joined, nearest-first,
    to the largest by a door of door_width; smaller pockets stay unreachable, as specks do in carve_doors.
    """
    occ = occ.copy()
    half = door_width / cell / 2
    doors = 0
    labels, main, rooms = _rooms_behind_gaps(occ, cell, radius, min_area_m2)
    budget = len(rooms)
    while rooms and doors < budget:
        p, q = _nearest_pair(labels, main, np.isin(labels, rooms))
        _carve_door(occ, p, q, half)
        doors += 1
        labels, main, rooms = _rooms_behind_gaps(occ, cell, radius, min_area_m2)
    return occ, doors


def crop_to_free(label: str, occ: np.ndarray) -> np.ndarray:
    """Crop to the free cells' bounding box plus one obstacle cell on every side."""
    ys, xs = np.nonzero(occ == 0)
    if len(ys) == 0:
        raise SpaceError(f"{label}: no free space left (after removing the exterior and specks under {MIN_ROOM_M2} m²)")
    out = np.ones((ys.max() - ys.min() + 3, xs.max() - xs.min() + 3), np.uint8)
    out[1:-1, 1:-1] = occ[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    return out


def finish(label: str, occ: np.ndarray, cell: float, door_width: float, close_m: float,
           radius: float = SimConfig.robot_radius) -> tuple[np.ndarray, int, int]:
    """Exterior removal (when close_m > 0), door carving for isolated free components, then for regions cut
    off by gaps narrower than the robot, cropping: what every map goes through. Returns the grid and the
    doors carved by each of the two rules."""
    if close_m > 0:
        occ = remove_exterior(occ, cell, close_m)
    occ, doors = carve_doors(crop_to_free(label, occ), cell, door_width)
    occ, gap_doors = carve_gap_doors(crop_to_free(label, occ), cell, door_width, radius)
    return crop_to_free(label, occ), doors, gap_doors


# ---------------------------------------------------------------- geometry for the simulator

def _body_kernel(cell: float, radius: float) -> np.ndarray:
    """Offsets (dy, dx) of obstacle cells whose square comes closer than radius to a cell centre."""
    r = radius / cell
    k = int(math.ceil(r + 0.5))
    d = np.arange(-k, k + 1)
    gap = np.maximum(np.abs(d) - 0.5, 0.0)
    return (np.hypot(gap[:, None], gap[None, :]) < r).astype(np.uint8)


def cspace_mask(occ: np.ndarray, cell: float, radius: float) -> np.ndarray:
    """Cells whose centre is at least `radius` from every obstacle cell's square."""
    if radius <= 0:
        return occ == 0
    return (cv2.dilate(occ.astype(np.uint8), _body_kernel(cell, radius), borderValue=1) == 0)


def start_point(occ: np.ndarray, cspace: np.ndarray) -> tuple[int, int]:
    """(iy, ix) of the most open robot-feasible cell: the greatest clearance (distance to the nearest wall).

    Floorplans drawn on a grid often have equal rooms, so separate places can tie for it; the paper's "most
    open free region" is then the one with the most room around it: the most configuration-space cells within
    a geodesic reach of twice the clearance (what lies one clearance beyond the open disk). Remaining ties, and
    the cells of one place (a ridge of equal clearance along a room), go to the smallest (iy, ix)."""
    if not cspace.any():
        raise SpaceError("map has no free cell where a robot body fits")
    dt = cv2.distanceTransform((occ == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # Rounded before the argmax: once Taichi has started in the process, OpenCV's transform can differ in
    # the last bit (17.464249 against 17.46425 for two equally open cells), which moved the start across
    # the map from one process to the next.
    dt = np.where(cspace, np.round(dt, 3), -1.0)
    top = dt == dt.max()
    _, labels = cv2.connectedComponents(top.astype(np.uint8), connectivity=8)
    cells = np.flatnonzero(top.ravel())
    _, first = np.unique(labels.ravel()[cells], return_index=True)
    firsts = [tuple(int(v) for v in np.unravel_index(int(c), dt.shape)) for c in cells[first]]
    if len(firsts) == 1:
        return firsts[0]
    reach = int(math.floor(2 * dt.max()))
    room = [int((geodesic_steps(cspace, c, limit=reach) >= 0).sum()) for c in firsts]
    return firsts[int(np.argmax(room))]


def _component_at(mask: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    if not mask[start]:
        raise SpaceError(f"start cell {start} is not in configuration space")
    _, labels, _ = _components(mask)
    return labels == labels[start]


def reachable_mask(occ: np.ndarray, cell: float, radius: float, start: tuple[int, int]) -> np.ndarray:
    """Free cells a robot body can cover: its centre's component, grown by the body radius."""
    comp = _component_at(cspace_mask(occ, cell, radius), start)
    grown = cv2.dilate(comp.astype(np.uint8), _disk(math.ceil(radius / cell))) > 0
    return grown & (occ == 0)


def _bfs_levels(mask: np.ndarray, start: tuple[int, int]):
    """(steps, flat cell ids) of each level of a 4-connected BFS from start within mask, nearest first."""
    h, w = mask.shape
    flat = mask.ravel()
    seen = np.zeros(h * w, bool)
    front = np.array([start[0] * w + start[1]])
    seen[front] = True
    step = 0
    while front.size:
        yield step, front
        step += 1
        x = front % w
        cand = np.concatenate([front[x > 0] - 1, front[x < w - 1] + 1, front - w, front + w])
        cand = cand[(cand >= 0) & (cand < h * w)]
        front = np.unique(cand[flat[cand] & ~seen[cand]])
        seen[front] = True


def geodesic_steps(mask: np.ndarray, start: tuple[int, int], limit: int | None = None) -> np.ndarray:
    """4-connected BFS step count from start within mask (-1 where unreachable, or beyond `limit` steps)."""
    dist = np.full(mask.size, -1, np.int64)
    for step, front in _bfs_levels(mask, start):
        if limit is not None and step > limit:
            break
        dist[front] = step
    return dist.reshape(mask.shape)


def _lattice(comp: np.ndarray, cell: float, s: float, start: tuple[int, int]):
    """The hex lattice of spacing s through the start cell's centre over comp's bounding box: the points (x,
    y) and cells (cx, cy) of those whose cell lies in comp."""
    x0, y0 = (start[1] + 0.5) * cell, (start[0] + 0.5) * cell
    ys, xs = np.nonzero(comp)
    ny = int(math.ceil(max(abs(ys.min() - start[0]), abs(ys.max() - start[0]) + 1) * cell / (s * math.sqrt(3) / 2))) + 1
    nx = int(math.ceil(max(abs(xs.min() - start[1]), abs(xs.max() - start[1]) + 1) * cell / s)) + 1
    j, i = np.mgrid[-ny:ny + 1, -nx:nx + 1]
    px = (x0 + s * (i + 0.5 * (j % 2))).ravel()
    py = (y0 + s * j * math.sqrt(3) / 2).ravel()
    cx, cy = np.floor(px / cell).astype(np.int64), np.floor(py / cell).astype(np.int64)
    h, w = comp.shape
    ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    px, py, cx, cy = px[ok], py[ok], cx[ok], cy[ok]
    ok = comp[cy, cx]
    return px[ok], py[ok], cx[ok], cy[ok]


def _clear_of_walls(occ: np.ndarray, cell: float, radius: float, px, py, cx, cy) -> np.ndarray:
    """Whether each disk of `radius` at (px, py), in cell (cx, cy), clears every obstacle square: a point
    off its cell centre can be closer to a wall than the centre, which the configuration space judged."""
    h, w = occ.shape
    k = int(math.ceil(radius / cell)) + 1
    clear = np.ones(len(px), bool)
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            ox, oy = np.clip(cx + dx, 0, w - 1), np.clip(cy + dy, 0, h - 1)
            hit = occ[oy, ox] == 1
            gx = np.maximum(np.maximum(ox * cell - px, px - (ox + 1) * cell), 0.0)
            gy = np.maximum(np.maximum(oy * cell - py, py - (oy + 1) * cell), 0.0)
            clear &= ~(hit & (np.hypot(gx, gy) < radius))
    return clear


def _points_in(by_cell: np.ndarray, first: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The points of the given cells, from a grouping of points by cell (`by_cell`, offsets `first`)."""
    counts = first[cells + 1] - first[cells]
    cells, counts = cells[counts > 0], counts[counts > 0]
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return by_cell[np.repeat(first[cells], counts) + offsets]


def place_robots(occ: np.ndarray, cell: float, radius: float, n: int, start: tuple[int, int],
                 gap: float = 0.05, name: str = "the map") -> np.ndarray:
    """(n, 2) world positions on a hex lattice around the start, nearest (geodesically) first.

    The order is (BFS steps, distance, y, x), so the first n points are among those of any first BFS levels
    that hold n points clear of walls: the wave stops there, a few metres out, instead of crossing the map
    (on a campus floor that was most of a run's set-up)."""
    if n <= 0:
        raise SpaceError(f"number of robots must be positive, got {n}")
    comp = _component_at(cspace_mask(occ, cell, radius), start)
    px, py, cx, cy = _lattice(comp, cell, 2 * radius + gap, start)
    h, w = occ.shape
    # The lattice points of each cell, in the order of `by_cell`, from first[c] to first[c + 1].
    by_cell = np.argsort(cy * w + cx, kind="stable")
    first = np.concatenate([[0], np.cumsum(np.bincount(cy * w + cx, minlength=h * w))])
    kept, kept_steps = [], []  # the points found clear of walls, and their BFS steps
    reached, steps = [], []  # the points reached since the last check
    found, due = 0, n  # the next wall check comes when `due` points wait, doubled while too few are clear

    def check():
        nonlocal found
        if not reached:  # the last level came with the last check
            return
        pts, lv = np.concatenate(reached), np.concatenate(steps)
        ok = _clear_of_walls(occ, cell, radius, px[pts], py[pts], cx[pts], cy[pts])
        kept.append(pts[ok])
        kept_steps.append(lv[ok])
        found += int(ok.sum())
        reached.clear()
        steps.clear()

    for level, front in _bfs_levels(comp, start):
        here = _points_in(by_cell, first, front)
        reached.append(here)
        steps.append(np.full(here.size, level))
        if sum(r.size for r in reached) >= due:
            check()
            if found >= n:
                break
            due *= 2
    else:
        check()
    if found < n:
        raise SpaceError(f"{n} robots do not fit in the start area of {name}: room for {found}")
    chosen, chosen_steps = np.concatenate(kept), np.concatenate(kept_steps)
    x0, y0 = (start[1] + 0.5) * cell, (start[0] + 0.5) * cell
    qx, qy = px[chosen], py[chosen]
    order = np.lexsort((qx, qy, np.hypot(qx - x0, qy - y0), chosen_steps))
    return np.stack([qx[order[:n]], qy[order[:n]]], axis=1)


def describe(plan, radius: float = SimConfig.robot_radius) -> dict:
    occ, cell = plan.occ, plan.cell
    cs = cspace_mask(occ, cell, radius)
    start = start_point(occ, cs)
    reach = reachable_mask(occ, cell, radius, start)
    return {
        "name": plan.name,
        "width_m": round(plan.width_m, 3),
        "height_m": round(plan.height_m, 3),
        "cells": [int(occ.shape[1]), int(occ.shape[0])],
        "cell_m": cell,
        "free_m2": round(float((occ == 0).sum()) * cell * cell, 2),
        "reachable_m2": round(float(reach.sum()) * cell * cell, 2),
        "doors_carved": plan.doors_carved,
        "gap_doors_carved": plan.gap_doors_carved,
        "start_m": [round((start[1] + 0.5) * cell, 3), round((start[0] + 0.5) * cell, 3)],
    }


def render_map_image(plan, path, scale_px: int = 4, radius: float = SimConfig.robot_radius) -> None:
    occ = plan.occ
    cs = cspace_mask(occ, plan.cell, radius)
    start = start_point(occ, cs)
    reach = reachable_mask(occ, plan.cell, radius, start)
    img = np.full(occ.shape + (3,), 255, np.uint8)
    img[reach] = (235, 215, 190)                      # BGR light blue: where robot bodies can go
    img[occ == 1] = (40, 40, 40)
    img = np.repeat(np.repeat(img, scale_px, axis=0), scale_px, axis=1)
    c = (int((start[1] + 0.5) * scale_px), int((start[0] + 0.5) * scale_px))
    cv2.circle(img, c, max(3, 2 * scale_px), (0, 0, 220), -1)
    img = img[::-1]                                   # grid row 0 is the smallest y; image row 0 is the top
    with atomic_path(check_image_output(path)) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(img)):
            raise SpaceError(f"{path}: could not encode the map image")

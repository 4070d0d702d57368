"""Floor plans for space-ti: readers for real map files, the procedural default, and map geometry.

Grids are numpy uint8 (H, W), 1 = obstacle, 0 = free, indexed occ[iy, ix]; cell (ix, iy) covers
x in [ix*cell, (ix+1)*cell) and y in [iy*cell, (iy+1)*cell) with y up (row 0 = smallest y). Every map
is surrounded by at least one obstacle cell and, after loading, its free space is one 4-connected
component (isolated rooms are joined by carved doors).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from space_ti.config import SimConfig
from space_ti.errors import SpaceError

from . import readers
from .layout import (carve_doors, carve_gap_doors, cspace_mask, describe, finish, geodesic_steps, place_robots,
                     reachable_mask, remove_exterior, render_map_image, start_point)
from .plan import MAX_CELLS, FloorPlan, check_positive, grid_shape
from .procedural import build as _build_procedural

__all__ = ["FloorPlan", "MAX_CELLS", "load_map", "procedural_map", "cspace_mask", "start_point", "reachable_mask",
           "place_robots", "describe", "render_map_image", "remove_exterior", "carve_doors", "carve_gap_doors",
           "geodesic_steps"]

SUFFIXES = (".json", ".world", ".yaml", ".yml", ".xml")


def _radius_tag(radius: float, gap_doors: int) -> str:
    """The robot radius shapes the grid only through the doors it makes carve_gap_doors carve, so only
    then does it enter the content hash: maps without such doors keep their hash, and their stored results."""
    return f",radius={radius!r},gap_doors={gap_doors}" if gap_doors else ""


def load_map(path, cell: float = 0.1, scale: float = 1.0, door_width: float = 0.9,
             robot_radius: float = SimConfig.robot_radius) -> FloorPlan:
    path = Path(path)
    label = path.name
    cell = check_positive(label, "cell", cell)
    scale = check_positive(label, "scale", scale)
    door_width = check_positive(label, "door_width", door_width)
    robot_radius = check_positive(label, "robot_radius", robot_radius)
    if path.is_dir():
        raise SpaceError(f"{path}: is a directory, not a map file")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SpaceError(f"{label}: unknown map format {path.suffix!r} (expected one of {', '.join(SUFFIXES)})")
    try:
        data = path.read_bytes()
    except (OSError, ValueError) as e:
        raise SpaceError(f"{path}: cannot read map file ({e.strerror or type(e).__name__})") from None
    if suffix == ".json":
        raw = readers.read_houseexpo(label, data, cell, scale)
    elif suffix == ".world":
        raw = readers.read_world(label, data, cell, scale)
    elif suffix == ".xml":
        raw = readers.read_kth_xml(label, data, cell, scale)
    else:
        raw = readers.read_ros_yaml(label, data, path, cell, scale)
    occ, doors, gap_doors = finish(label, raw.occ, cell, door_width, raw.close_m, robot_radius)
    h = hashlib.sha256(data)
    for extra in raw.extra_bytes:
        h.update(hashlib.sha256(extra).digest())
    tag = _radius_tag(robot_radius, gap_doors)
    h.update(f"|cell={cell!r},scale={scale!r},door_width={door_width!r}{tag}".encode())
    return FloorPlan(name=path.stem, occ=occ, cell=cell, source=str(path), doors_carved=doors,
                     content_hash=h.hexdigest(), gap_doors_carved=gap_doors)


def procedural_map(seed: int = 1, width: float = 24.0, height: float = 16.0, rooms: int = 10, cell: float = 0.1,
                   door_width: float = 0.9, robot_radius: float = SimConfig.robot_radius) -> FloorPlan:
    label = "procedural map"
    width = check_positive(label, "width", width)
    height = check_positive(label, "height", height)
    cell = check_positive(label, "cell", cell)
    door_width = check_positive(label, "door_width", door_width)
    robot_radius = check_positive(label, "robot_radius", robot_radius)
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise SpaceError(f"{label}: seed must be a non-negative whole number, got {seed!r}")
    if int(rooms) != rooms or rooms < 1:
        raise SpaceError(f"{label}: rooms must be a positive integer, got {rooms!r}")
    grid_shape(label, width, height, cell, 1)
    params = f"seed={int(seed)},width={width!r},height={height!r},rooms={int(rooms)},cell={cell!r},door_width={door_width!r}"
    occ = _build_procedural(int(seed), width, height, int(rooms), cell, door_width)
    occ, doors, gap_doors = finish(label, occ, cell, door_width, 0.0, robot_radius)
    params += _radius_tag(robot_radius, gap_doors)
    return FloorPlan(name=f"procedural-s{int(seed)}", occ=occ, cell=cell, source=f"procedural:{params}",
                     doors_carved=doors, content_hash=hashlib.sha256(params.encode()).hexdigest(),
                     gap_doors_carved=gap_doors)

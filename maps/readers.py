"""Readers that turn floor-plan files into raw occupancy grids (1 obstacle, 0 free, row 0 = smallest y).

Every reader gets the file's bytes and returns a `Raw` grid or raises SpaceError naming the file: the
inputs are user data, so any parse failure, however deep, is reported as one line rather than a traceback.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from space_ti.errors import SpaceError

from .plan import grid_shape

MAX_VERTS = 10_000          # the self-intersection test is O(n^2); HouseExpo homes have < 500 vertices
MAX_IMAGE_PIXELS = 200_000_000
PAD = 2                     # cells of margin around the drawn content; layout crops the result afterwards
EXTERIOR_CLOSE_M = 1.5      # doors and windows drawn as gaps up to this width do not connect the outside in
WORLD_CLOSE_M = 12.0        # in .world file metres; see read_world
_SHIFT = 8                  # cv2 sub-pixel bits: walls land where the metres say, not on rounded cells


@dataclass
class Raw:
    occ: np.ndarray
    close_m: float          # > 0: the surroundings are free; openings narrower than this (m) do not let them in
    extra_bytes: list[bytes] = field(default_factory=list)   # further files the map depends on (hashing)


def _cv_points(xy: np.ndarray) -> np.ndarray:
    return np.round(xy * (1 << _SHIFT)).astype(np.int32).reshape(-1, 1, 2)


def _to_cells(xy: np.ndarray, lo: np.ndarray, cell: float) -> np.ndarray:
    """World metres -> cv2 pixel coordinates, where integer coordinates are cell centres."""
    return (xy - lo) / cell + PAD - 0.5


# ---------------------------------------------------------------- HouseExpo JSON

def _segments_intersect(p: np.ndarray) -> bool:
    """True if any two non-adjacent edges of the closed polygon p (n, 2) touch or cross."""
    n = len(p)
    a, b = p, np.roll(p, -1, axis=0)
    span = float(np.ptp(p, axis=0).max()) or 1.0
    eps = 1e-12 * span * span

    def orient(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0])

    def on_seg(o, u, v):   # v collinear with o-u: is it inside the bounding box of o-u?
        return ((np.minimum(o[..., 0], u[..., 0]) - 1e-12 <= v[..., 0]) & (v[..., 0] <= np.maximum(o[..., 0], u[..., 0]) + 1e-12)
                & (np.minimum(o[..., 1], u[..., 1]) - 1e-12 <= v[..., 1]) & (v[..., 1] <= np.maximum(o[..., 1], u[..., 1]) + 1e-12))

    j = np.arange(n)
    for start in range(0, n, 512):
        i = np.arange(start, min(n, start + 512))[:, None]
        ai, bi, aj, bj = a[i], b[i], a[j][None], b[j][None]
        d1, d2 = orient(aj, bj, ai), orient(aj, bj, bi)
        d3, d4 = orient(ai, bi, aj), orient(ai, bi, bj)
        z1, z2, z3, z4 = (np.abs(d) <= eps for d in (d1, d2, d3, d4))
        s1, s2, s3, s4 = (np.sign(d) for d in (d1, d2, d3, d4))
        hit = ((s1 * s2 < 0) & (s3 * s4 < 0) & ~(z1 | z2 | z3 | z4))
        hit |= z1 & on_seg(aj, bj, ai)
        hit |= z2 & on_seg(aj, bj, bi)
        hit |= z3 & on_seg(ai, bi, aj)
        hit |= z4 & on_seg(ai, bi, bj)
        adjacent = (np.abs(i - j) <= 1) | (np.abs(i - j) == n - 1)
        if np.any(hit & ~adjacent):
            return True
    return False


def read_houseexpo(label: str, data: bytes, cell: float, scale: float) -> Raw:
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise SpaceError(f"{label}: not valid JSON ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
    if not isinstance(obj, dict) or "verts" not in obj:
        raise SpaceError(f"{label}: JSON without 'verts'")
    try:
        p = np.asarray(obj["verts"], dtype=np.float64)
    except (TypeError, ValueError, OverflowError, RecursionError):
        raise SpaceError(f"{label}: 'verts' is not a list of [x, y] numbers") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise SpaceError(f"{label}: 'verts' is not a list of [x, y] numbers")
    if not np.all(np.isfinite(p)):
        raise SpaceError(f"{label}: 'verts' holds a non-finite number")
    if len(p) > MAX_VERTS:
        raise SpaceError(f"{label}: polygon has {len(p)} vertices, over the limit of {MAX_VERTS}")
    p = p * scale
    keep = np.any(p != np.roll(p, 1, axis=0), axis=1) if len(p) > 1 else np.ones(len(p), bool)
    p = p[keep]
    if len(p) < 3:
        raise SpaceError(f"{label}: polygon has fewer than 3 distinct points")
    if _segments_intersect(p):
        raise SpaceError(f"{label}: polygon self-intersects")
    area = 0.5 * abs(float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])))
    if not area > 1e-6:
        raise SpaceError(f"{label}: polygon has zero area")
    lo = p.min(axis=0)
    ext = p.max(axis=0) - lo
    h, w = grid_shape(label, ext[0], ext[1], cell, PAD)
    occ = np.ones((h, w), np.uint8)
    pts = _cv_points(_to_cells(p, lo, cell))
    cv2.fillPoly(occ, [pts], 0, cv2.LINE_8, _SHIFT)
    # The polygon edges are the walls: drawing them keeps a 0.1 m wall closed even where no cell centre
    # falls inside it.
    cv2.polylines(occ, [pts], True, 1, 1, cv2.LINE_8, _SHIFT)
    return Raw(occ, close_m=0.0)


# ---------------------------------------------------------------- XML helpers

def _parse_xml(label: str, data: bytes) -> ET.Element:
    try:
        return ET.fromstring(data)
    except (ET.ParseError, ValueError, RecursionError) as e:
        raise SpaceError(f"{label}: malformed XML ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None


def _floats(label: str, text: str | None, n: int, what: str) -> list[float]:
    try:
        vals = [float(t) for t in (text or "").split()]
    except ValueError:
        raise SpaceError(f"{label}: {what} is not a list of numbers: {text!r}") from None
    if len(vals) < n or not all(math.isfinite(v) for v in vals[:n]):
        raise SpaceError(f"{label}: {what} needs {n} finite numbers, got {text!r}")
    return vals[:n]


def _rasterise_walls(label: str, polys: list[np.ndarray], cell: float, lines=()) -> np.ndarray:
    """Draw filled polygons and 1-cell polylines (all in metres) as obstacles on a free grid."""
    allpts = np.concatenate([q.reshape(-1, 2) for q in list(polys) + list(lines)])
    lo = allpts.min(axis=0)
    ext = allpts.max(axis=0) - lo
    h, w = grid_shape(label, ext[0], ext[1], cell, PAD)
    occ = np.zeros((h, w), np.uint8)
    if polys:
        pts = [_cv_points(_to_cells(q, lo, cell)) for q in polys]
        cv2.fillPoly(occ, pts, 1, cv2.LINE_8, _SHIFT)
        # Thin or sub-cell walls still get an outline one cell wide, so they never vanish or leak.
        cv2.polylines(occ, pts, True, 1, 1, cv2.LINE_8, _SHIFT)
    if len(lines):
        cv2.polylines(occ, [_cv_points(_to_cells(q, lo, cell)) for q in lines], False, 1, 1, cv2.LINE_8, _SHIFT)
    return occ


# ---------------------------------------------------------------- Gazebo SDF world

def _pose(label: str, el: ET.Element | None) -> tuple[float, float, float]:
    """(x, y, yaw) of an SDF <pose> child of el; roll and pitch do not matter for upright walls."""
    p = el.find("pose") if el is not None else None
    if p is None:
        return 0.0, 0.0, 0.0
    x, y, _z, _r, _p, yaw = _floats(label, p.text, 6, "<pose>")
    return x, y, yaw


def _compose(a, b):
    ax, ay, at = a
    bx, by, bt = b
    c, s = math.cos(at), math.sin(at)
    return ax + c * bx - s * by, ay + s * bx + c * by, at + bt


def _is_frame(walls: list[tuple], others: list[tuple]) -> bool:
    """Do these 4 walls (model frame) form the converter's bounding box around all the others?"""
    if not others:
        return False
    corners = np.concatenate([_rect(*w) for w in others])
    ext = np.ptp(corners, axis=0)
    for x, y, yaw, length, _thick in walls:
        k = yaw / (math.pi / 2)
        if abs(k - round(k)) > 1e-3:
            return False
        along = ext[0] if round(k) % 2 == 0 else ext[1]
        if length < 0.98 * along:
            return False
    return True


def _rect(x, y, yaw, length, thick) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = np.array([c, s]) * length / 2, np.array([-s, c]) * thick / 2
    o = np.array([x, y])
    return np.array([o - u - v, o + u - v, o + u + v, o - u + v])


def read_world(label: str, data: bytes, cell: float, scale: float) -> Raw:
    root = _parse_xml(label, data)
    walls = []
    for model in root.iter("model"):
        mpose = _pose(label, model)
        local = []
        for link in model.findall("link"):
            if not (link.get("name") or "").startswith("Wall"):
                continue
            geom = link.find("collision")
            if geom is None:
                geom = link.find("visual")
            size_el = geom.find("geometry/box/size") if geom is not None else None
            if size_el is None:
                continue
            length, thick, _height = _floats(label, size_el.text, 3, f"box <size> of {link.get('name')}")
            local.append((*_compose(_pose(label, link), _pose(label, geom)), abs(length), abs(thick)))
        if len(local) > 4 and _is_frame(local[-4:], local[:-4]):
            # The converter's bounding box would enclose the exterior; layout removes the exterior instead.
            local = local[:-4]
        for x, y, yaw, length, thick in local:
            x, y, yaw = _compose(mpose, (x, y, yaw))
            walls.append((x * scale, y * scale, yaw, length * scale, thick * scale))
    if not walls:
        raise SpaceError(f"{label}: no wall boxes found")
    # The OSU converter keeps walls only: windows are gaps, up to ~5 m in outer walls at the declared
    # (half) scale, so the exterior must be sealed off across 12 file metres, not just door widths.
    return Raw(_rasterise_walls(label, [_rect(*w) for w in walls], cell), close_m=WORLD_CLOSE_M * scale)


# ---------------------------------------------------------------- KTH XML

def read_kth_xml(label: str, data: bytes, cell: float, scale: float) -> Raw:
    root = _parse_xml(label, data)
    sc = root if root.tag == "Scale" else root.find(".//Scale")
    if sc is None:
        raise SpaceError(f"{label}: KTH XML without <Scale RealDistance= PixelDistance=>")
    try:
        real, pixel = float(sc.get("RealDistance", "")), float(sc.get("PixelDistance", ""))
    except ValueError:
        raise SpaceError(f"{label}: <Scale> RealDistance/PixelDistance are not numbers") from None
    mpp = real / pixel if pixel else float("nan")
    if not (math.isfinite(mpp) and mpp > 0):
        raise SpaceError(f"{label}: <Scale> gives no positive metres per pixel")
    segs = []
    for ls in root.iter("linesegment"):
        kind = (ls.get("type") or "Wall").strip().lower()
        if kind == "portal":
            continue
        try:
            x1, y1, x2, y2 = (float(ls.get(k, "")) for k in ("x1", "y1", "x2", "y2"))
        except ValueError:
            raise SpaceError(f"{label}: <linesegment> with a missing or non-numeric x1/y1/x2/y2") from None
        if not all(math.isfinite(v) for v in (x1, y1, x2, y2)):
            raise SpaceError(f"{label}: <linesegment> with a non-finite coordinate")
        # KTH pixel coordinates grow downwards; world y grows upwards.
        segs.append(np.array([[x1, -y1], [x2, -y2]]) * mpp * scale)
    if not segs:
        raise SpaceError(f"{label}: no Wall or Window line segments found")
    return Raw(_rasterise_walls(label, [], cell, lines=segs), close_m=EXTERIOR_CLOSE_M)


# ---------------------------------------------------------------- ROS map_server YAML + image

def _parse_yaml(label: str, text: str) -> dict:
    """A map_server YAML document: a mapping, parsed by PyYAML's safe loader (quoted '#', flow maps and
    lists, every scalar form), with its errors as one line."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or type(e).__name__
        raise SpaceError(f"{label}: not valid YAML{where}: {problem}") from None
    if not isinstance(doc, dict):
        raise SpaceError(f"{label}: not 'key: value' lines (a YAML mapping)")
    return doc


def _num(label: str, d: dict, key: str, default=None, lo=None, hi=None) -> float:
    if key not in d:
        if default is None:
            raise SpaceError(f"{label}: missing '{key}'")
        return default
    v = d[key]
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise SpaceError(f"{label}: '{key}' is not a number: {v!r}") from None
    if not math.isfinite(f) or (lo is not None and f < lo) or (hi is not None and f > hi):
        raise SpaceError(f"{label}: '{key}' = {v!r} is out of range")
    return f


def _image_size(data: bytes) -> tuple[int, int] | None:
    """(W, H) from a PNG or PNM header, so a decompression bomb is refused before decoding."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24:
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:1] == b"P" and data[1:2] in b"123456":
        toks = []
        for line in data[2:4096].split(b"\n"):
            toks += line.split(b"#", 1)[0].split()
            if len(toks) >= 2:
                try:
                    return int(toks[0]), int(toks[1])
                except ValueError:
                    return None
    return None


def read_ros_yaml(label: str, data: bytes, path: Path, cell: float, scale: float) -> Raw:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise SpaceError(f"{label}: not a UTF-8 text file") from None
    meta = _parse_yaml(label, text)
    if "image" not in meta:
        raise SpaceError(f"{label}: YAML without 'image'")
    image = str(meta["image"])
    res = _num(label, meta, "resolution")
    if res <= 0:
        raise SpaceError(f"{label}: 'resolution' must be positive")
    negate = _num(label, meta, "negate", 0)
    occ_th = _num(label, meta, "occupied_thresh", 0.65, 0.0, 1.0)
    free_th = _num(label, meta, "free_thresh", 0.196, 0.0, 1.0)
    mode = str(meta.get("mode", "trinary")).strip().lower()
    if mode not in ("trinary", "scale", "raw"):
        raise SpaceError(f"{label}: unknown mode {mode!r} (trinary, scale or raw)")
    img_path = Path(image) if Path(image).is_absolute() else path.parent / image
    try:
        img_bytes = img_path.read_bytes()
    except (OSError, ValueError):
        raise SpaceError(f"{label}: image {image!r} not found") from None
    ilabel = img_path.name
    size = _image_size(img_bytes)
    if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
        raise SpaceError(f"{ilabel}: image of {size[0]} x {size[1]} pixels is over the limit of {MAX_IMAGE_PIXELS}")
    # OpenCV logs its own complaint about a broken file to stderr; ours below is the one line the user sees.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        img = cv2.imdecode(np.frombuffer(img_bytes, np.uint8), cv2.IMREAD_UNCHANGED) if img_bytes else None
    except cv2.error:
        img = None
    finally:
        cv2.utils.logging.setLogLevel(level)
    if img is None or img.size == 0:
        raise SpaceError(f"{ilabel}: cannot decode image (broken or unsupported file)")
    v = img.astype(np.float64)
    if img.dtype == np.uint16:
        v /= 257.0
    elif img.dtype != np.uint8:
        raise SpaceError(f"{ilabel}: unsupported pixel type {img.dtype}")
    if v.ndim == 3:
        # map_server averages the colour channels and ignores alpha.
        v = v[:, :, :3].mean(axis=2) if v.shape[2] >= 3 else v[:, :, 0]
    if negate:
        v = 255.0 - v
    if mode == "raw":
        free = v <= free_th * 100.0
    else:
        p = (255.0 - v) / 255.0
        # Unknown (between the thresholds) counts as obstacle: robots must not plan through it.
        free = p < free_th
    if not free.any():
        raise SpaceError(f"{ilabel}: image has no free cells")
    free = free[::-1]                  # image row 0 is the top (largest y); grid row 0 is the smallest y
    src = res * scale
    h_img, w_img = free.shape
    h, w = grid_shape(label, w_img * src, h_img * src, cell, PAD)
    # Free space running off the image is the surroundings of the building: the margin stays free so
    # layout can recognise and remove it, rather than sealing it in with a border.
    outside = bool(free[0].any() or free[-1].any() or free[:, 0].any() or free[:, -1].any())
    fill = 0 if outside else 1
    occ = np.full((h, w), fill, np.uint8)
    occ[PAD:h - PAD, PAD:w - PAD] = _any_obstacle_resample(~free, src, cell, h - 2 * PAD, w - 2 * PAD, fill)
    return Raw(occ, close_m=EXTERIOR_CLOSE_M if outside else 0.0, extra_bytes=[img_bytes])


def _any_obstacle_resample(obst: np.ndarray, src: float, cell: float, h: int, w: int, fill: int) -> np.ndarray:
    """Grid of (h, w) cells: obstacle if any source pixel overlapping the cell is obstacle.

    Counting overlaps (not centres) is what keeps a 1-pixel wall closed at any cell size.
    """
    def ranges(n_cells, n_px):
        k = np.arange(n_cells)
        lo = np.floor(k * cell / src + 1e-9).astype(np.int64)
        hi = np.ceil((k + 1) * cell / src - 1e-9).astype(np.int64)
        lo = np.clip(lo, 0, n_px)
        hi = np.clip(np.maximum(hi, lo + 1), 0, n_px)
        return lo, hi

    ylo, yhi = ranges(h, obst.shape[0])
    xlo, xhi = ranges(w, obst.shape[1])
    c = np.zeros((obst.shape[0] + 1, obst.shape[1]), np.int64)
    np.cumsum(obst, axis=0, out=c[1:])
    rows = c[yhi] - c[ylo]                        # (h, W_img): obstacle pixels per cell row band
    c2 = np.zeros((h, obst.shape[1] + 1), np.int64)
    np.cumsum(rows, axis=1, out=c2[:, 1:])
    out = ((c2[:, xhi] - c2[:, xlo]) > 0).astype(np.uint8)
    # Cells beyond the image (the grid is rounded up) get the margin's value.
    out[ylo >= obst.shape[0]] = fill
    out[:, xlo >= obst.shape[1]] = fill
    return out


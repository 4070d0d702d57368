"""The one offscreen renderer: a simulation state (or arrays captured from one) to an RGB image.

Every way of looking at a run (snapshot, figure panels, video frames, the live window) draws through
`compose`, so they all agree on colours and geometry. Images are uint8 RGB with row 0 at the top;
grids are y up, so they are flipped here and nowhere else. OpenCV drawing calls do not care about
channel order; only file writers convert to BGR.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from space_ti.config import SimConfig
from space_ti.errors import SpaceError

WALL = (38, 38, 44)
SOLID = (232, 232, 234)  # obstacle away from free space (outside the building, solid blocks)
WALL_DEPTH = 3  # obstacle cells this close to free space are wall: walls up to 0.6 m thick stay solid
FREE = (255, 255, 255)
UNKNOWN = (196, 196, 196)
ROBOT = (214, 39, 40)
HEADING = (255, 255, 255)
INK = (18, 52, 140)  # trajectory lines
TEXT = (20, 20, 20)

SUB = 4  # fractional bits of OpenCV coordinates: robots land at their true sub-pixel positions
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class Overlay:
    name: str
    label: str
    colormap: int
    # Pheromone-like fields fade in with their value (zero shows the map beneath); distances are opaque.
    alpha_by_value: bool


OVERLAYS = {
    "phi_e": Overlay("phi_e", "explore pheromone", cv2.COLORMAP_INFERNO, True),
    "rho": Overlay("rho", "density", cv2.COLORMAP_COOL, True),
    "D_f": Overlay("D_f", "frontier distance [m]", cv2.COLORMAP_VIRIDIS, False),
}


def overlay_names() -> list[str]:
    return list(OVERLAYS)


def check_overlay(name: str | None) -> str | None:
    if name is None or name == "none":
        return None
    if name not in OVERLAYS:
        raise SpaceError(f"unknown overlay {name!r} (choose from none, {', '.join(OVERLAYS)})")
    return name


def overlay_field(sim, name: str, env: int = 0) -> np.ndarray:
    """The overlay's values per cell in display units, NaN where it has no value."""
    if name == "phi_e":
        return sim.explore_field(env).astype(np.float32)
    if name == "rho":
        return sim.density_on_map(env).astype(np.float32)
    d = sim.frontier_distance(env).astype(np.float32) * sim.scene.plan.cell
    d[d < 0] = np.nan
    return d


def map_layer(occ: np.ndarray, known: np.ndarray | None, px_per_cell: float) -> np.ndarray:
    """Walls dark, explored free white, unexplored grey, scaled so a cell is px_per_cell pixels."""
    return scale_cells(map_cells(occ, known), px_per_cell)


def map_cells(occ: np.ndarray, known: np.ndarray | None, walls: np.ndarray | None = None) -> np.ndarray:
    """One colour per cell, image rows top down (`walls`: `wall_cells(occ)`, if the caller keeps it).

    Only obstacle cells near free space are drawn as walls; the rest (the outside, solid blocks) is
    pale, so the building's outline reads as lines rather than as black masses.
    """
    img = np.empty(occ.shape + (3,), np.uint8)
    img[:] = UNKNOWN
    if known is None:
        img[:] = FREE
    else:
        img[known == 1] = FREE
    img[occ == 1] = SOLID
    img[wall_cells(occ) if walls is None else walls] = WALL
    return img[::-1]


def scale_cells(img: np.ndarray, px_per_cell: float) -> np.ndarray:
    """Cells enlarged by whole pixels (crisp edges) and, for a fractional scale, area-averaged down, so
    edges stay sharp without aliasing."""
    H, W = img.shape[:2]
    out = (max(1, int(round(W * px_per_cell))), max(1, int(round(H * px_per_cell))))
    block = block_scale(px_per_cell)
    if block is not None:
        return np.ascontiguousarray(scale_blocks(img, *block)[: out[1], : out[0]])
    k = max(1, int(math.ceil(px_per_cell - 1e-9)))
    if k > 1:
        img = cv2.resize(img, (W * k, H * k), interpolation=cv2.INTER_NEAREST)
    if img.shape[1] != out[0] or img.shape[0] != out[1]:
        img = cv2.resize(img, out, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img)


def block_scale(px_per_cell: float, most: int = 4) -> tuple[int, int] | None:
    """(k, m) with px_per_cell = k / m for blocks of m <= `most` cells, if there are such: m cells are then
    exactly k pixels, so a block of the map scales on its own to what it is in the whole picture."""
    for m in range(1, most + 1):
        k = round(px_per_cell * m)
        if k >= 1 and abs(k - px_per_cell * m) < 1e-9:
            return k, m
    return None


def scale_blocks(img: np.ndarray, k: int, m: int) -> np.ndarray:
    """Cells k times enlarged, then each m x m block of them averaged to one pixel; edge cells are
    repeated to fill the last blocks, so the result can be wider than the picture by up to k - 1 pixels."""
    if k > 1:
        img = cv2.resize(img, (img.shape[1] * k, img.shape[0] * k), interpolation=cv2.INTER_NEAREST)
    if m == 1:
        return img
    img = cv2.copyMakeBorder(img, 0, -img.shape[0] % m, 0, -img.shape[1] % m, cv2.BORDER_REPLICATE)
    return cv2.resize(img, (img.shape[1] // m, img.shape[0] // m), interpolation=cv2.INTER_AREA)


def block_fit(shape: tuple[int, int], max_w: int, max_h: int | None = None) -> float:
    """The largest k / m pixels per cell (m <= 4) at which a (H, W) grid fits, so that its map layer can
    be scaled block by block (`block_scale`)."""
    s = fit_scale(shape, max_w, max_h)
    fits = [math.floor(s * m + 1e-9) / m for m in range(1, 5) if s * m + 1e-9 >= 1]
    return max(fits) if fits else s


def wall_cells(occ: np.ndarray) -> np.ndarray:
    """Obstacle cells within WALL_DEPTH cells (Chebyshev) of a free cell."""
    k = 2 * WALL_DEPTH + 1
    near_free = cv2.dilate((occ == 0).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    return (occ == 1) & near_free


def to_pixels(xy: np.ndarray, cell: float, px_per_cell: float, height_px: int) -> np.ndarray:
    """World metres (x right, y up) to image pixels (x right, y down), as floats."""
    s = px_per_cell / cell
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    return np.stack([xy[:, 0] * s, height_px - xy[:, 1] * s], axis=1)


def draw_robots(img: np.ndarray, xy_px: np.ndarray, theta: np.ndarray | None, radius_px: float,
                color=ROBOT) -> None:
    """Disks at the robots' sub-pixel positions, with a heading mark when a disk is big enough to show one.

    Each robot is a sprite drawn beforehand for its position's quarter pixel (and heading, in HEADINGS
    steps), blended in with the robots whose sprites cannot overlap it, all at once: a live frame of
    thousands of robots cannot afford two OpenCV calls from Python per robot. Robots are split by a
    checkerboard of sprite-sized tiles and their rank within a tile; groups are blended one after the other.
    Robots of a radius above SPRITE_RADIUS pixels are drawn one by one.
    """
    if not len(xy_px):
        return
    mark = theta is not None and radius_px >= 3
    if radius_px > SPRITE_RADIUS:
        for k, (x, y) in enumerate(xy_px):
            draw_robot(img, x, y, float(theta[k]) if mark else None, radius_px, color)
        return
    keep, premult, c = robot_sprites(float(radius_px), mark, tuple(color))
    S = keep.shape[1]
    H, W = img.shape[:2]
    q = np.round(np.asarray(xy_px, np.float64) * SPRITE_STEPS).astype(np.int64)
    frac = q % SPRITE_STEPS
    sprite = frac[:, 1] * SPRITE_STEPS + frac[:, 0]
    if mark:
        turn = np.round(np.asarray(theta, np.float64) * (HEADINGS / (2 * math.pi))).astype(np.int64) % HEADINGS
        sprite = sprite * HEADINGS + turn
    # Top-left corner of each sprite in a canvas padded by S on every side, so no sprite leaves it.
    corner = np.clip(q // SPRITE_STEPS - c + S, 0, np.array([W + S, H + S]))
    tile = corner // S
    cell = tile[:, 1] * (W // S + 3) + tile[:, 0]
    order = np.argsort(cell, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order)) - np.searchsorted(cell[order], cell[order])
    group = rank * 4 + (tile[:, 1] % 2) * 2 + tile[:, 0] % 2
    canvas = cv2.copyMakeBorder(img, S, S, S, S, cv2.BORDER_CONSTANT)
    span = np.arange(S)
    for g in np.unique(group):
        members = np.flatnonzero(group == g)
        ys = (corner[members, 1][:, None] + span)[:, :, None]
        xs = (corner[members, 0][:, None] + span)[:, None, :]
        k = sprite[members]
        canvas[ys, xs] = np.minimum(canvas[ys, xs] * keep[k] + premult[k] + 0.5, 255).astype(np.uint8)
    img[:] = canvas[S:S + H, S:S + W]


SPRITE_STEPS = 4  # sub-pixel positions per pixel, in x and in y, that robot sprites are drawn for
HEADINGS = 64  # heading marks are drawn in this many directions
SPRITE_RADIUS = 12  # pixels; larger robots are few on screen, and their sprites would take too much memory


def draw_robot(img: np.ndarray, x: float, y: float, heading: float | None, radius_px: float, color) -> None:
    """One robot drawn with OpenCV at (x, y) pixels, its heading mark if `heading` is given."""
    f = 1 << SUB
    r = max(1, int(round(radius_px * f)))
    x, y = int(round(x * f)), int(round(y * f))
    cv2.circle(img, (x, y), r, color, -1, cv2.LINE_AA, SUB)
    if heading is not None:
        tip = (int(x + math.cos(heading) * r * 0.95), int(y - math.sin(heading) * r * 0.95))
        cv2.line(img, (x, y), tip, HEADING, max(1, int(radius_px / 3)), cv2.LINE_AA, SUB)


@functools.lru_cache(maxsize=4)
def robot_sprites(radius_px: float, mark: bool, color: tuple) -> tuple[np.ndarray, np.ndarray, int]:
    """A robot drawn at each quarter-pixel offset (and heading), as (K, S, S, 3) float32 transmittance and
    premultiplied colour, and the sprite pixel c the robot's pixel falls on.

    Each is drawn with OpenCV's anti-aliasing over black and over white: the difference is what shows
    through, the drawing over black what is added."""
    c = int(math.ceil(radius_px)) + 1
    S = 2 * c + 1
    turns = HEADINGS if mark else 1
    keep = np.empty((SPRITE_STEPS, SPRITE_STEPS, turns, S, S, 3), np.float32)
    premult = np.empty_like(keep)
    for fy in range(SPRITE_STEPS):
        for fx in range(SPRITE_STEPS):
            for h in range(turns):
                over = []
                for background in (0, 255):
                    canvas = np.full((S, S, 3), background, np.uint8)
                    draw_robot(canvas, c + fx / SPRITE_STEPS, c + fy / SPRITE_STEPS,
                               2 * math.pi * h / HEADINGS if mark else None, radius_px, color)
                    over.append(canvas.astype(np.float32))
                keep[fy, fx, h] = (over[1] - over[0]) / 255
                premult[fy, fx, h] = over[0]
    return keep.reshape(-1, S, S, 3), premult.reshape(-1, S, S, 3), c


def ink(img: np.ndarray, density: np.ndarray, per_pass: float = 0.4, color=INK) -> np.ndarray:
    """Blend trajectory ink over `img`: every line crossing a pixel multiplies its transparency by
    (1 - per_pass), so overlapping paths darken additively instead of piling up opaque strokes."""
    alpha = (1.0 - np.power(1.0 - per_pass, density))[..., None]
    out = img.astype(np.float32) * (1 - alpha) + np.asarray(color, np.float32) * alpha
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def blend_overlay(img: np.ndarray, values: np.ndarray, mask: np.ndarray, name: str) -> tuple[float, float]:
    """Colour-map `values` (H, W grid) over the cells in `mask`; returns the (lo, hi) the colours span."""
    ov = OVERLAYS[name]
    ok = mask & np.isfinite(values)
    if not ok.any():
        return 0.0, 0.0
    v = np.where(ok, values, 0.0)
    lo = 0.0
    hi = float(np.percentile(v[ok], 99)) if ov.alpha_by_value else float(v[ok].max())
    hi = hi if hi > lo else lo + 1.0
    t = np.clip((v - lo) / (hi - lo), 0, 1)
    rgb = cv2.cvtColor(cv2.applyColorMap((t * 255).astype(np.uint8), ov.colormap), cv2.COLOR_BGR2RGB)
    a = (0.85 * t if ov.alpha_by_value else np.full_like(t, 0.7)) * ok
    H, W = img.shape[:2]
    rgb = cv2.resize(rgb[::-1], (W, H), interpolation=cv2.INTER_NEAREST)
    a = cv2.resize(a[::-1].astype(np.float32), (W, H), interpolation=cv2.INTER_NEAREST)
    # OpenCV's weighted blend, a pass of vector code over the picture where numpy's float arithmetic
    # takes several, is the cost of a live frame with an overlay.
    img[:] = cv2.blendLinear(img, rgb, 1.0 - a, a)
    return lo, hi


def text_scale(img: np.ndarray) -> float:
    return max(0.35, min(img.shape[0], img.shape[1] * 0.6) / 900)


def put_text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, color=TEXT, box=True) -> None:
    """Text with its top-left at `org`, on a translucent white box so it reads over any background."""
    th = max(1, int(round(scale * 1.6)))
    (w, h), base = cv2.getTextSize(text, FONT, scale, th)
    x, y = org
    if box:
        pad = max(2, int(h * 0.3))
        x0, y0, x1, y1 = max(0, x - pad), max(0, y - pad), min(img.shape[1], x + w + pad), min(img.shape[0], y + h + base + pad)
        img[y0:y1, x0:x1] = (img[y0:y1, x0:x1].astype(np.uint16) * 2 // 7 + 182).astype(np.uint8)
    cv2.putText(img, text, (x, y + h), FONT, scale, color, th, cv2.LINE_AA)


def draw_legend(img: np.ndarray, name: str, lo: float, hi: float) -> None:
    """A vertical colour bar with its range, top-right."""
    ov = OVERLAYS[name]
    s = text_scale(img)
    h = max(40, int(img.shape[0] * 0.3))
    w = max(8, int(h * 0.08))
    ramp = np.linspace(1, 0, h)[:, None].repeat(w, axis=1)
    bar = cv2.cvtColor(cv2.applyColorMap((ramp * 255).astype(np.uint8), ov.colormap), cv2.COLOR_BGR2RGB)
    (tw, th), _ = cv2.getTextSize(f"{hi:.3g}", FONT, s, 1)
    x0 = img.shape[1] - w - tw - int(16 * s) - 6
    y0 = int(40 * s) + 6
    if x0 < 0 or y0 + h > img.shape[0]:
        return
    (lw, _), _ = cv2.getTextSize(ov.label, FONT, s, 1)
    put_text(img, ov.label, (max(0, img.shape[1] - lw - 8), y0 - int(30 * s) - 4), s)
    img[y0:y0 + h, x0:x0 + w] = bar
    cv2.rectangle(img, (x0, y0), (x0 + w - 1, y0 + h - 1), TEXT, 1)
    put_text(img, f"{hi:.3g}", (x0 + w + 4, y0), s, box=False)
    put_text(img, f"{lo:.3g}", (x0 + w + 4, y0 + h - th - 2), s, box=False)


def nice_length(max_m: float) -> float:
    """The largest 1, 2 or 5 x 10^k metres not above max_m."""
    if max_m <= 0:
        return 0.0
    k = math.floor(math.log10(max_m))
    for m in (5, 2, 1):
        if m * 10 ** k <= max_m:
            return m * 10 ** k
    return 10 ** k


def length_label(m: float) -> str:
    return f"{m:g} m" if m >= 1 else f"{m * 100:g} cm"


def draw_scale_bar(img: np.ndarray, px_per_m: float, frac: float = 0.2) -> float:
    """A bar of a round number of metres, bottom-left; returns its length in metres."""
    L = nice_length(frac * img.shape[1] / px_per_m)
    if L <= 0:
        return 0.0
    s = text_scale(img)
    n = int(round(L * px_per_m))
    th = max(2, int(round(4 * s)))
    x0, y1 = int(12 * s) + 4, img.shape[0] - int(12 * s) - 4
    label = length_label(L)
    (tw, tht), base = cv2.getTextSize(label, FONT, s, 1)
    pad = max(3, int(5 * s))
    box = (x0 - pad, y1 - th - tht - base - 2 * pad, x0 + max(n, tw) + pad, y1 + pad)
    if box[0] < 0 or box[1] < 0:
        return 0.0
    sub = img[box[1]:box[3], box[0]:box[2]]
    sub[:] = (sub.astype(np.uint16) * 2 // 7 + 182).astype(np.uint8)
    cv2.rectangle(img, (x0, y1 - th), (x0 + n - 1, y1), TEXT, -1)
    put_text(img, label, (x0, y1 - th - tht - base - pad // 2), s, box=False)
    return L


@dataclass
class Picture:
    """What one image shows. Everything but occ and cell is optional."""

    occ: np.ndarray
    cell: float
    known: np.ndarray | None = None
    positions: np.ndarray | None = None
    headings: np.ndarray | None = None
    robot_radius: float = SimConfig.robot_radius
    density: np.ndarray | None = None  # trajectory ink per output pixel (see `render.trails`)
    ink_per_pass: float = 0.4
    overlay: str | None = None
    overlay_values: np.ndarray | None = None
    tick: int | None = None
    dt: float = 0.1
    title: str | None = None
    lines: tuple[str, ...] = ()
    scale_bar: bool = True


def compose(p: Picture, px_per_cell: float) -> np.ndarray:
    return draw_over(map_layer(p.occ, p.known, px_per_cell), p, px_per_cell)


def draw_over(img: np.ndarray, p: Picture, px_per_cell: float) -> np.ndarray:
    """Everything of `p` but the map, drawn over `img`, its map layer (which it may change)."""
    H = img.shape[0]
    if p.overlay is not None and p.overlay_values is not None:
        mask = (p.known == 1) if p.known is not None else (p.occ == 0)
        lo, hi = blend_overlay(img, p.overlay_values, mask, p.overlay)
        draw_legend(img, p.overlay, lo, hi)
    if p.density is not None:
        img = ink(img, p.density, p.ink_per_pass)
    if p.positions is not None and len(p.positions):
        xy = to_pixels(p.positions, p.cell, px_per_cell, H)
        draw_robots(img, xy, p.headings, p.robot_radius * px_per_cell / p.cell)
    s = text_scale(img)
    y = int(8 * s) + 2
    for text in ((p.title,) if p.title else ()) + ((f"t = {p.tick}  ({p.tick * p.dt:.1f} s)",) if p.tick is not None else ()) + tuple(p.lines):
        put_text(img, text, (int(8 * s) + 4, y), s)
        y += int(34 * s) + 4
    if p.scale_bar:
        draw_scale_bar(img, px_per_cell / p.cell)
    return img


def picture_of(sim, env: int = 0, overlay: str | None = None, title: str | None = None,
               lines: tuple[str, ...] = (), hud: bool = True) -> Picture:
    """The current state of one environment of a simulation. A pheromone overlay of a method that lays
    none is a line saying so, not an empty colour map."""
    overlay = check_overlay(overlay)
    values = None
    if overlay is not None:
        if overlay == "D_f" or overlay in sim.keeps:
            values = overlay_field(sim, overlay, env)
        else:
            lines = tuple(lines) + (f"{OVERLAYS[overlay].label}: {sim.scene.method} lays none",)
    return Picture(occ=sim.scene.plan.occ, cell=sim.scene.plan.cell, known=sim.known_map(env),
                   positions=sim.positions(env), headings=sim.headings(env),
                   robot_radius=sim.config.robot_radius, overlay=overlay, overlay_values=values,
                   tick=sim.tick_of(env) if hud else None, dt=sim.config.tick, title=title, lines=lines,
                   scale_bar=hud)


def render(sim, env: int = 0, px_per_cell: float = 4, overlay: str | None = None, title: str | None = None,
           lines: tuple[str, ...] = (), hud: bool = True) -> np.ndarray:
    return compose(picture_of(sim, env, overlay, title, lines, hud), px_per_cell)


def fit_scale(shape: tuple[int, int], max_w: int, max_h: int | None = None) -> float:
    """Pixels per cell so a (H, W) grid fits in max_w x max_h pixels."""
    H, W = shape
    s = max_w / W
    if max_h is not None:
        s = min(s, max_h / H)
    return s

"""Trajectory grids (the paper's Figs. 3 and 4): rows are methods, columns instants.

Each method runs once, past its coverage target, to the last requested tick, with every position kept;
the explored map is captured at each instant while stepping, since the simulator keeps only the
current one. A panel is the map explored by then, every robot's path so far as ink (see `render.trails`)
and the robots where they stand.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from space_ti.errors import SpaceError
from space_ti.io import atomic_path, check_output
from space_ti.render.frame import FREE, TEXT, Picture, compose, length_label, nice_length
from space_ti.render.trails import add_paths

MIN_PER_PASS, MAX_PER_PASS = 0.03, 0.4
PROGRESS_TICKS = 500  # ticks per launch between progress reports

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
# How the paper names the methods in its figures.
DISPLAY = {"frontier": "Frontier", "mmpf": "MMPF", "alloc": "Alloc", "lane": "Flow", "flow": "Flow",
           "random": "Random", "space": "SPACE"}


@dataclass
class MethodRun:
    method: str
    ticks: list[int]
    known: list[np.ndarray]  # explored map at each instant
    coverage: list[float]
    poses: np.ndarray  # (last tick + 1, N, 2) positions from tick 0


def check_ticks(ticks: list[int]) -> list[int]:
    if not ticks:
        raise SpaceError("ticks: need at least one instant")
    if any(t <= 0 for t in ticks) or any(b <= a for a, b in zip(ticks, ticks[1:])):
        raise SpaceError(f"ticks {','.join(map(str, ticks))}: need increasing positive tick numbers")
    return list(ticks)


def run_methods(plan, methods: list[str], robots: int, ticks: list[int], seed: int, config,
                threads: int | None = None, progress: bool = True, workers: int = 1,
                arrived=lambda k, run: None) -> list[MethodRun]:
    """One run per method, same seed; `arrived(k, run)` hears of row k as it finishes. With `workers` > 1
    the rows run at once, each in a spawned worker process of its own with one Taichi thread; a run does not
    depend on its thread count, so the rows are the same."""
    from tqdm import tqdm

    from space_ti.scenes import Scene

    ticks = check_ticks(ticks)
    # The figure needs every instant simulated, even past the run's censoring time.
    if ticks[-1] > config.max_ticks:
        config = config.replace(max_time=ticks[-1] * config.tick)
    for m in methods:  # every method name is checked before any work
        Scene(plan, m, robots)
    bar = tqdm(total=len(methods) * ticks[-1], unit="tick", disable=not progress, file=sys.stderr,
               desc="simulating")
    try:
        if workers > 1 and len(methods) > 1:
            from space_ti.sweep.runner import each_in_fresh_worker

            order = start_order(methods, config)
            calls = [(plan, methods[k], robots, ticks, seed, config, 1) for k in order]
            runs: list = [None] * len(methods)
            for j, run in each_in_fresh_worker(run_method, calls, workers):
                k = order[j]
                runs[k] = run
                bar.update(ticks[-1])
                arrived(k, run)
            return runs
        runs = []
        for k, m in enumerate(methods):
            bar.set_postfix_str(m)
            runs.append(run_method(plan, m, robots, ticks, seed, config, threads, bar.update))
            arrived(k, runs[-1])
        return runs
    finally:
        bar.close()


def start_order(methods: list[str], config) -> list[int]:
    """The rows' indices in the order their runs start on the workers: the methods that keep more shared
    fields first (each is work every tick: SPACE and lane keep three, frontier one), ties as listed. With more
    rows than workers the last row to start is then a short one, so the workers finish nearer together."""
    from space_ti.methods import configured, method_class

    def fields(k: int) -> int:
        return len(method_class(methods[k]).keeps(configured(methods[k], config)))

    return sorted(range(len(methods)), key=lambda k: -fields(k))


def run_method(plan, method: str, robots: int, ticks: list[int], seed: int, config, threads: int | None = None,
               advanced=lambda n: None) -> MethodRun:
    """One row: the method run to the last instant, every position kept; `advanced(n)` hears of n more ticks."""
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    # The kernel records the poses as it steps: copying them out tick by tick cost more than the ticks.
    sim = Simulation(Scene(plan, method, robots), config, seed, stop_at_target=False, threads=threads,
                     record=True)
    try:
        known, cover = [], []
        for t in ticks:
            while sim.ticks_done < t:
                n = min(t - sim.ticks_done, PROGRESS_TICKS)
                sim.step(n)
                advanced(n)
            known.append(sim.known_map(0).copy())
            cover.append(sim.coverage(0))
        poses = sim.trajectory(0)[:, :, :2].copy()
        return MethodRun(method, ticks, known, cover, poses)
    finally:
        sim.close()


def ink_per_pass(densities: list[np.ndarray]) -> float:
    """One line's opacity, shared by every panel so they compare: the busiest pixels of the figure
    (98th percentile of inked ones) reach 90 % ink, and a lone path stays visible."""
    inked = np.concatenate([d[d > 0.05] for d in densities]) if densities else np.zeros(0)
    if inked.size == 0:
        return MAX_PER_PASS
    busy = float(np.percentile(inked, 98))
    return float(np.clip(1 - 0.1 ** (1 / max(busy, 1e-6)), MIN_PER_PASS, MAX_PER_PASS))


def path_densities(run: MethodRun, plan, px_per_cell: float) -> list[np.ndarray]:
    """The ink of every robot's path so far at each of the run's instants, in panel pixels."""
    H, W = plan.occ.shape
    density = np.zeros((max(1, int(round(H * px_per_cell))), max(1, int(round(W * px_per_cell)))), np.float32)
    row, prev = [], 0
    for t in run.ticks:
        add_paths(density, run.poses[prev: t + 1], plan.cell, px_per_cell)
        prev = t
        row.append(density.copy())
    return row


def panel_images(runs: list[MethodRun], plan, px_per_cell: float, robot_radius: float,
                 densities: list[list[np.ndarray]] | None = None) -> list[list[np.ndarray]]:
    """rows x columns RGB panels, all the same size; `densities`, each run's `path_densities`, if known."""
    if densities is None:
        densities = [path_densities(run, plan, px_per_cell) for run in runs]
    per_pass = ink_per_pass([row[-1] for row in densities])
    return [[compose(Picture(plan.occ, plan.cell, known=known, positions=run.poses[t], robot_radius=robot_radius,
                             density=d, ink_per_pass=per_pass, scale_bar=False), px_per_cell)
             for t, known, d in zip(run.ticks, run.known, row)]
            for run, row in zip(runs, densities)]


@dataclass(frozen=True)
class GridLayout:
    width_px: int
    height_px: int
    dpi: float
    boxes: list[list[tuple[int, int, int, int]]]  # per panel (x0, y0, w, h) in output pixels, y down


def grid_layout(rows: int, cols: int, panel_w: int, panel_h: int, width_in: float, font_pt: float = 8.0) -> GridLayout:
    """Pixel-exact placement: panels are shown at their native resolution, and the dpi makes the whole
    figure `width_in` inches wide, so labels in points have their printed size."""
    # Margins scale with the label height, which depends on the dpi, which depends on the margins:
    # solve the one linear equation for the dpi.
    line_in = font_pt * 1.5 / 72
    gap_in = line_in * 0.25
    left_in, top_in, bottom_in, right_in = line_in * 1.3, line_in * 1.2, line_in * 1.8, gap_in  # bottom: scale bar
    panels_px = cols * panel_w
    fixed_in = left_in + right_in + (cols - 1) * gap_in
    if width_in <= fixed_in:
        raise SpaceError(f"figure width {width_in} in is too narrow for {cols} columns of labels")
    dpi = panels_px / (width_in - fixed_in)
    px = lambda inches: int(round(inches * dpi))  # noqa: E731
    left, top, gap, right, bottom = px(left_in), px(top_in), px(gap_in), px(right_in), px(bottom_in)
    W = left + cols * panel_w + (cols - 1) * gap + right
    Hh = top + rows * panel_h + (rows - 1) * gap + bottom
    boxes = [[(left + c * (panel_w + gap), top + r * (panel_h + gap), panel_w, panel_h) for c in range(cols)]
             for r in range(rows)]
    return GridLayout(W, Hh, W / width_in, boxes)


def save_grid(panels: list[list[np.ndarray]], row_labels: list[str], col_labels: list[str], path,
              px_per_m: float, width_in: float = 7.0, font_pt: float = 8.0) -> GridLayout:
    """Raster panels with vector labels and one shared scale bar; PNG, PDF or SVG by the suffix."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = check_output(path, FIGURE_SUFFIXES, "figures")
    fmt = path.suffix.lower().lstrip(".")
    rows, cols = len(panels), len(panels[0])
    ph, pw = panels[0][0].shape[:2]
    if any(p.shape[:2] != (ph, pw) for row in panels for p in row):
        raise SpaceError("trajectory grid: panels differ in size")
    lay = grid_layout(rows, cols, pw, ph, width_in, font_pt)
    fig = Figure(figsize=(lay.width_px / lay.dpi, lay.height_px / lay.dpi), dpi=lay.dpi, facecolor="white")
    FigureCanvasAgg(fig)
    W, H = lay.width_px, lay.height_px
    rgb = tuple(c / 255 for c in TEXT)
    for r, row in enumerate(panels):
        for c, img in enumerate(row):
            x0, y0, w, h = lay.boxes[r][c]
            ax = fig.add_axes((x0 / W, 1 - (y0 + h) / H, w / W, h / H))
            ax.imshow(img, interpolation="none", aspect="auto", extent=(0, w, h, 0))
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
            ax.set_xticks([])
            ax.set_yticks([])
            for s in ax.spines.values():
                s.set_linewidth(0.4)
                s.set_color(rgb)
            if c == 0:
                ax.set_ylabel(row_labels[r], fontsize=font_pt, color=rgb, labelpad=2)
            if r == 0:
                ax.set_title(col_labels[c], fontsize=font_pt, color=rgb, pad=2)
    # One scale bar for all panels (they share a scale), under the bottom-left panel.
    x0, y0, w, h = lay.boxes[-1][0]
    L = nice_length(0.25 * w / px_per_m)
    if L > 0:
        n = L * px_per_m
        yb = y0 + h + (H - y0 - h) * 0.35
        bar = fig.add_axes((x0 / W, 0, 1 - x0 / W, 1 - yb / H), frameon=False)
        bar.set_xlim(0, W - x0)
        bar.set_ylim(H - yb, 0)
        bar.set_axis_off()
        bar.plot([0, n], [0, 0], color=rgb, lw=1.6, solid_capstyle="butt")
        bar.text(n + 0.01 * w, 0, length_label(L), fontsize=font_pt, color=rgb, va="center", ha="left")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=lay.dpi, facecolor=tuple(v / 255 for v in FREE))
    return lay


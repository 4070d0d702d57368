"""The live window: a simulation stepping as it is drawn, with sliders on the hot parameters.

The window is Taichi's `ti.GUI` (X11, no Vulkan needed) in its fast mode: the frame, sliders and panel
included, is drawn here and copied once into the window's pixel buffer, since the GUI's own path converts
every pixel to floats and back and costs more than the whole frame. The picture is the offscreen
renderer's (`draw_over` on a kept map layer), so what the window shows is what a snapshot or a video
frame would show. Sliders write the configuration through `Simulation.set_params`, which takes effect on
the next tick without recompiling.

A script (`frame:key=value`) drives the same controls as a user would, for tests and demos: it sets a
slider's value, or presses a key (`frame:press=o`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from space_ti.errors import SpaceError
from space_ti.io import check_writable
from space_ti.render.frame import (FREE, TEXT, block_fit, block_scale, draw_over, map_cells, overlay_names, picture_of,
                                   put_text, scale_blocks, scale_cells, wall_cells)

PANEL = 200  # the sliders and help, in a column this wide at the window's right edge
WIDGET_H, LABEL_H = 40, 20
BACKGROUND = (200, 200, 200)
BAR, KNOB = (120, 120, 120), (40, 90, 200)
FRAME_RATE = 30  # frames per second the window keeps up, stepping the swarm less, while drawing allows
KEYS = {" ": "pause", "r": "reset", "m": "method", "o": "overlay", "s": "screenshot", "q": "quit"}
HELP = ("space  pause", "r  reset", "m  next method", "o  next overlay", "s  screenshot", "q  quit")


def slider_specs(config) -> list[tuple[str, float, float, float]]:
    """(name, min, max, step); ranges cover the current value, and d_n stops at the RAB range."""
    specs = [("w_f", 0.0, 5.0, 0.05), ("w_e", 0.0, 5.0, 0.05), ("w_rho", 0.0, 5.0, 0.05),
             ("w_n", 0.0, 10.0, 0.1), ("d_n", 0.05, config.rab_range, 0.01),
             ("gamma_e", 0.9, 0.9999, 0.0001), ("gamma_rho", 0.05, 0.99, 0.01),
             ("wheel_speed", 0.02, 1.0, 0.01)]
    out = []
    for name, lo, hi, step in specs:
        v = getattr(config, name)
        out.append((name, min(lo, v), max(hi, v), step))
    return out


@dataclass(frozen=True)
class Action:
    frame: int
    key: str
    value: str


def parse_script(items: list[str], slider_names: list[str]) -> list[Action]:
    """`["10:w_e=0.8", "20:press=o"]` into actions, checked before the window opens."""
    out = []
    for item in items:
        head, sep, rest = item.partition(":")
        key, sep2, value = rest.partition("=")
        key = key.strip()
        try:
            frame = int(head)
        except ValueError:
            frame = -1
        if not sep or not sep2 or frame < 0:
            raise SpaceError(f"--script {item!r}: expected FRAME:NAME=VALUE or FRAME:press=KEY")
        if key == "press":
            if value not in KEYS and value != "space":
                raise SpaceError(f"--script {item!r}: unknown key {value!r} (one of space, {', '.join(k for k in KEYS if k != ' ')})")
        elif key in slider_names:
            try:
                float(value)
            except ValueError:
                raise SpaceError(f"--script {item!r}: {value!r} is not a number") from None
        else:
            raise SpaceError(f"--script {item!r}: {key!r} is not a slider (one of {', '.join(slider_names)})")
        out.append(Action(frame, key, value))
    return sorted(out, key=lambda a: a.frame)


class MapLayer:
    """The map of one plan at one scale, kept between frames: walls, solid blocks and unexplored space are
    coloured once, and cells are painted white as they become known, rescaling only the blocks of the
    picture they fall in when the scale allows (`block_scale`). Its image is `map_layer(occ, known)` for
    the `known` it was last given."""

    def __init__(self, plan, px_per_cell: float):
        self.key = self.key_of(plan, px_per_cell)
        self.occ, self.ppc = plan.occ, px_per_cell
        self.block = block_scale(px_per_cell)
        self.known = np.zeros(plan.occ.shape, bool)
        self._cells = map_cells(plan.occ, self.known, wall_cells(plan.occ))  # rows top down, as the image
        self.image = scale_cells(self._cells, px_per_cell)

    @staticmethod
    def key_of(plan, px_per_cell: float) -> tuple:
        return plan.content_hash, plan.occ.shape, px_per_cell

    def update(self, known: np.ndarray) -> bool:
        """Paint in the newly known cells; False, and nothing done, when `known` lacks some the layer
        shows (another run's map): then only a new layer is right."""
        now = (known == 1)[::-1]
        if (self.known & ~now).any():
            return False
        new = now & ~self.known
        if not new.any():
            return True
        self.known |= new
        self._cells[new & (self.occ[::-1] == 0)] = FREE
        if self.block is None:
            self.image = scale_cells(self._cells, self.ppc)
            return True
        k, m = self.block
        rows, cols = np.flatnonzero(new.any(axis=1)), np.flatnonzero(new.any(axis=0))
        r0, c0 = rows[0] // m * m, cols[0] // m * m
        r1, c1 = -(-(rows[-1] + 1) // m) * m, -(-(cols[-1] + 1) // m) * m
        part = scale_blocks(self._cells[r0:r1, c0:c1], k, m)
        y0, x0 = r0 // m * k, c0 // m * k
        h, w = min(part.shape[0], self.image.shape[0] - y0), min(part.shape[1], self.image.shape[1] - x0)
        self.image[y0:y0 + h, x0:x0 + w] = part[:h, :w]
        return True


class LiveApp:
    def __init__(self, plan, methods: list[str], method: str, robots: int, seed: int, config,
                 width: int = 960, max_height: int = 720, ticks_per_frame: int = 4, lockstep: bool = False,
                 overlay: str | None = None, threads: int | None = None):
        """Between frames the swarm steps at its own pace: up to `ticks_per_frame` ticks, fewer (but one at
        least) when the frame is due, FRAME_RATE times a second; with `lockstep` it steps exactly that many,
        however long they take, so a script replays the same run."""
        from space_ti.scenes import Scene

        Scene(plan, method, robots)  # check the method and swarm before opening a window
        self.plan, self.methods, self.robots, self.seed = plan, methods, robots, seed
        self.method = method
        self.config = config
        self.threads = threads
        self.ticks_per_frame, self.lockstep = ticks_per_frame, lockstep
        self.overlays = [None] + overlay_names()
        self.overlay = overlay
        self.ppc = block_fit(plan.occ.shape, width, max_height)
        self.specs = slider_specs(config)
        self.values = {name: getattr(config, name) for name, *_ in self.specs}
        self.paused = False
        self.sim = None
        self.layer: MapLayer | None = None
        self.frame = 0
        self.stepped = 0  # ticks, over every run the window showed
        self.shots = 0
        self._drag: str | None = None
        self._show_seconds = 0.0  # drawing and showing the last frame: what a frame needs after stepping

    # ---------------------------------------------------------------------------------------------- sim
    def _new_sim(self) -> None:
        from space_ti.scenes import Scene
        from space_ti.simulation import Simulation

        if self.sim is not None:
            self.config = self.sim.config  # keep what the sliders set
            self.sim.close()
        self.sim = Simulation(Scene(self.plan, self.method, self.robots), self.config, self.seed,
                              threads=self.threads)
        self._pairs, self._counted_to = 0, 0

    def _press(self, what: str, screenshot: str | None) -> str | None:
        """Apply one key; returns a screenshot path when one was asked for."""
        if what == "pause":
            self.paused = not self.paused
        elif what == "reset":
            self._new_sim()
        elif what == "method":
            self.method = self.methods[(self.methods.index(self.method) + 1) % len(self.methods)]
            self._new_sim()
        elif what == "overlay":
            self.overlay = self.overlays[(self.overlays.index(self.overlay) + 1) % len(self.overlays)]
        elif what == "screenshot":
            self.shots += 1
            return screenshot or f"space-ti-live-{self.sim.tick_of(0)}-{self.shots}.png"
        return None

    def _sync_sliders(self) -> None:
        changes = {}
        for name, v in self.values.items():
            if abs(v - getattr(self.sim.config, name)) > 1e-6 * max(1.0, abs(v)):
                changes[name] = v
        if changes:
            self.sim.set_params(**changes)

    def _advance(self, due: float) -> None:
        """Step for the frame that must be on screen at `due` (perf_counter seconds)."""
        before = self.sim.ticks_done
        if self.lockstep:
            self.sim.step(self.ticks_per_frame)
        else:
            for k in range(self.ticks_per_frame):
                if k and time.perf_counter() + self._show_seconds >= due:
                    break
                self.sim.step(1)
        self.stepped += self.sim.ticks_done - before

    def contact_rate(self) -> float:
        """`metrics()["contact_rate"]` of the run so far, from the ticks stepped since the last call
        rather than the whole curves (NaN in the start-up window, where contacts are not counted)."""
        st, start = self.sim.state, self.sim.config.startup_ticks
        t = self.sim.tick_of(0)
        for k in range(max(self._counted_to, start) + 1, t + 1):
            self._pairs += int(st.contact_curve[0, k])
        self._counted_to = max(self._counted_to, t)
        return self._pairs * 100.0 / (self.robots * (t - start)) if t > start else float("nan")

    # ---------------------------------------------------------------------------------------------- window
    def map_image(self, known: np.ndarray) -> np.ndarray:
        """The kept map layer brought up to `known`, or a new one when the map, scale or run changed."""
        if self.layer is None or self.layer.key != MapLayer.key_of(self.plan, self.ppc) or not self.layer.update(known):
            self.layer = MapLayer(self.plan, self.ppc)
            self.layer.update(known)
        return self.layer.image

    def window_image(self) -> np.ndarray:
        rate = self.contact_rate()
        rate = "-" if rate != rate else f"{rate:.3f}"  # no rate in the start-up window
        coverage = self.sim.coverage(0)
        lines = (f"{self.method}" + ("  (paused)" if self.paused else ""),
                 f"coverage {coverage:.1%}   contact rate {rate}")
        p = picture_of(self.sim, 0, self.overlay, lines=lines)
        img = draw_over(self.map_image(p.known).copy(), p, self.ppc)
        h = max(img.shape[0], self.panel_height())
        out = np.empty((h, img.shape[1] + PANEL, 3), np.uint8)
        out[:] = BACKGROUND
        out[: img.shape[0], : img.shape[1]] = img
        self._draw_panel(out, img.shape[1], {"tick": str(p.tick), "coverage": f"{coverage:.3f}", "contact rate": rate})
        return out

    def _draw_panel(self, out: np.ndarray, x0: int, labels: dict) -> None:
        import cv2

        for k, (name, lo, hi, _) in enumerate(self.specs):
            y = k * WIDGET_H
            put_text(out, f"{name}: {self.values[name]:.3f}", (x0 + 8, y + 6), 0.45, box=False)
            a, b = self._bar_span(x0)
            cv2.line(out, (a, y + 30), (b, y + 30), BAR, 3)
            frac = (self.values[name] - lo) / (hi - lo) if hi > lo else 0.0
            cv2.circle(out, (int(round(a + frac * (b - a))), y + 30), 5, KNOB, -1, cv2.LINE_AA)
        y = WIDGET_H * len(self.specs)
        for name, value in labels.items():
            put_text(out, f"{name}: {value}", (x0 + 8, y + 4), 0.45, box=False)
            y += LABEL_H
        y = self.widgets_height() + 10
        for text in HELP + (f"overlay: {self.overlay or 'none'}",):
            put_text(out, text, (x0 + 8, y), 0.45, color=TEXT, box=False)
            y += 20

    @staticmethod
    def _bar_span(x0: int) -> tuple[int, int]:
        return x0 + 12, x0 + PANEL - 12

    def slider_at(self, x: float, y: float, map_width: int) -> int | None:
        """The index of the slider under window pixel (x, y), if any."""
        k = int(y // WIDGET_H)
        return k if x >= map_width and 0 <= k < len(self.specs) else None

    def slider_value(self, k: int, x: float, map_width: int) -> float:
        """Slider k's value at window column x, snapped to its step."""
        _, lo, hi, step = self.specs[k]
        a, b = self._bar_span(map_width)
        frac = min(1.0, max(0.0, (x - a) / (b - a)))
        return min(hi, max(lo, lo + round(frac * (hi - lo) / step) * step))

    def widgets_height(self) -> int:
        return WIDGET_H * len(self.specs) + 3 * LABEL_H

    def panel_height(self) -> int:
        return self.widgets_height() + 10 + 20 * (len(HELP) + 1) + 10

    def _mouse(self, e, size: tuple[int, int], map_width: int, press, release) -> None:
        """Sliders follow the left button: pressed on one, it drags that one until released."""
        x, y = e.pos[0] * size[0], (1.0 - e.pos[1]) * size[1]
        if e.type == press:
            self._drag = self.slider_at(x, y, map_width)
        elif e.type == release:
            self._drag = None
        if self._drag is not None:
            self.values[self.specs[self._drag][0]] = self.slider_value(self._drag, x, map_width)

    def run(self, frames: int | None = None, script: list[Action] = (), screenshot: str | None = None,
            show: bool = True) -> dict:
        import sys

        import cv2
        import taichi as ti

        from space_ti.render.snapshot import write_image

        if screenshot:
            check_writable(screenshot)
        if show and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SpaceError("live: no display (set DISPLAY, or run it under xvfb-run)")
        self._new_sim()
        first = self.window_image()
        size = (first.shape[1], first.shape[0])
        map_width = first.shape[1] - PANEL
        gui = ti.GUI("space-ti live", res=size, show_gui=show, fast_gui=True)
        # The fast buffer is the window's own 32-bit pixels, rows top down: BGRx on X11, RGBA on macOS.
        pixels = gui.img.view(np.uint8).reshape(size[1], size[0], 4)
        order = cv2.COLOR_RGB2RGBA if sys.platform == "darwin" else cv2.COLOR_RGB2BGRA
        pending = list(script)
        t0 = due = time.perf_counter()
        try:
            while gui.running:
                due = max(due + 1 / FRAME_RATE, time.perf_counter())
                shot = None
                for e in gui.get_events():
                    if e.key in (ti.GUI.LMB, ti.GUI.MOVE):
                        self._mouse(e, size, map_width, ti.GUI.PRESS, ti.GUI.RELEASE)
                        continue
                    if e.type != ti.GUI.PRESS:
                        continue
                    key = "q" if e.key == ti.GUI.ESCAPE else e.key
                    if key in KEYS:
                        if KEYS[key] == "quit":
                            gui.running = False
                        else:
                            shot = self._press(KEYS[key], screenshot) or shot
                while pending and pending[0].frame <= self.frame:
                    a = pending.pop(0)
                    if a.key == "press":
                        shot = self._press(KEYS[" " if a.value == "space" else a.value], screenshot) or shot
                    else:
                        self.values[a.key] = float(a.value)
                if not gui.running:
                    break
                self._sync_sliders()
                if not self.paused:
                    self._advance(due)
                drawn = time.perf_counter()
                img = self.window_image()
                cv2.cvtColor(img, order, dst=pixels)
                self.frame += 1
                last = frames is not None and self.frame >= frames
                if last and screenshot and shot is None:
                    shot = screenshot
                if shot:
                    write_image(img, shot)
                    print(f"screenshot {shot}")
                gui.show()
                self._show_seconds = time.perf_counter() - drawn
                if last:
                    break
            rate = self.contact_rate()
            seconds = max(time.perf_counter() - t0, 1e-9)
            return {"frames": self.frame, "fps": self.frame / seconds, "ticks_per_second": self.stepped / seconds,
                    "tick": self.sim.tick_of(0), "method": self.method,
                    "overlay": self.overlay or "none", "coverage": self.sim.coverage(0),
                    "contact_rate": rate, "params": {name: getattr(self.sim.config, name) for name in self.values}}
        finally:
            gui.close()
            self.sim.close()

"""The live window: a simulation stepping as it is drawn, with sliders on the hot parameters.

The window is Taichi's `ti.GUI` (X11, no Vulkan needed); the picture is the offscreen renderer's, so
what the window shows is what a snapshot or a video frame would show. Sliders write the configuration
through `Simulation.set_params`, which takes effect on the next tick without recompiling.

A script (`frame:key=value`) drives the same controls as a user would, for tests and demos: it sets a
slider's value, or presses a key (`frame:press=o`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from space_ti.errors import SpaceError
from space_ti.io import atomic_path, check_writable
from space_ti.render.frame import fit_scale, overlay_names, put_text, render

PANEL = 200  # ti.GUI draws its widgets in a column this wide at the window's right edge
WIDGET_H, LABEL_H = 40, 20
BACKGROUND = (200, 200, 200)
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


class LiveApp:
    def __init__(self, plan, methods: list[str], method: str, robots: int, seed: int, config,
                 width: int = 960, max_height: int = 720, ticks_per_frame: int = 4, overlay: str | None = None,
                 threads: int | None = None):
        from space_ti.scenes import Scene

        Scene(plan, method, robots)  # check the method and swarm before opening a window
        self.plan, self.methods, self.robots, self.seed = plan, methods, robots, seed
        self.method = method
        self.config = config
        self.threads = threads
        self.ticks_per_frame = ticks_per_frame
        self.overlays = [None] + overlay_names()
        self.overlay = overlay
        self.ppc = fit_scale(plan.occ.shape, width, max_height)
        self.paused = False
        self.sim = None
        self.frame = 0
        self.shots = 0

    # ---------------------------------------------------------------------------------------------- sim
    def _new_sim(self) -> None:
        from space_ti.scenes import Scene
        from space_ti.simulation import Simulation

        if self.sim is not None:
            self.config = self.sim.config  # keep what the sliders set
            self.sim.close()
        self.sim = Simulation(Scene(self.plan, self.method, self.robots), self.config, self.seed,
                              threads=self.threads)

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

    def _sync_sliders(self, sliders: dict) -> None:
        changes = {}
        for name, s in sliders.items():
            v = float(s.value)
            if abs(v - getattr(self.sim.config, name)) > 1e-6 * max(1.0, abs(v)):
                changes[name] = v
        if changes:
            self.sim.set_params(**changes)

    # ---------------------------------------------------------------------------------------------- window
    def window_image(self) -> np.ndarray:
        m = self.sim.metrics(0)
        # Contacts are not counted during the start-up window, so there is no rate yet.
        rate = m["contact_rate"]
        rate = "-" if rate != rate else f"{rate:.3f}"
        lines = (f"{self.method}" + ("  (paused)" if self.paused else ""),
                 f"coverage {m['coverage']:.1%}   contact rate {rate}")
        img = render(self.sim, 0, self.ppc, overlay=self.overlay, lines=lines)
        h = max(img.shape[0], self.panel_height())
        out = np.empty((h, img.shape[1] + PANEL, 3), np.uint8)
        out[:] = BACKGROUND
        out[: img.shape[0], : img.shape[1]] = img
        y = self.widgets_height() + 10
        for text in HELP + (f"overlay: {self.overlay or 'none'}",):
            put_text(out, text, (img.shape[1] + 8, y), 0.45, box=False)
            y += 20
        return out

    def widgets_height(self) -> int:
        return WIDGET_H * len(slider_specs(self.config)) + 3 * LABEL_H

    def panel_height(self) -> int:
        return self.widgets_height() + 10 + 20 * (len(HELP) + 1) + 10

    def run(self, frames: int | None = None, script: list[Action] = (), screenshot: str | None = None,
            show: bool = True) -> dict:
        import taichi as ti

        if screenshot:
            check_writable(screenshot)
        if show and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SpaceError("live: no display (set DISPLAY, or run it under xvfb-run)")
        self._new_sim()
        first = self.window_image()
        res = (first.shape[1], first.shape[0])
        gui = ti.GUI("space-ti live", res=res, show_gui=show)
        sliders = {}
        for name, lo, hi, step in slider_specs(self.config):
            sliders[name] = gui.slider(name, lo, hi, step)
            sliders[name].value = getattr(self.config, name)
        tick_label, cover_label, contact_label = gui.label("tick"), gui.label("coverage"), gui.label("contact rate")
        pending = list(script)
        t0 = time.perf_counter()
        try:
            while gui.running:
                shot = None
                for e in gui.get_events(ti.GUI.PRESS):
                    key = " " if e.key == ti.GUI.SPACE else e.key
                    if e.key == ti.GUI.ESCAPE:
                        key = "q"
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
                        sliders[a.key].value = float(a.value)
                if not gui.running:
                    break
                self._sync_sliders(sliders)
                if not self.paused:
                    self.sim.step(self.ticks_per_frame)
                img = self.window_image()
                gui.set_image(np.ascontiguousarray(img[::-1].transpose(1, 0, 2)))
                m = self.sim.metrics(0)
                tick_label.value = self.sim.tick_of(0)
                cover_label.value = m["coverage"]
                contact_label.value = m["contact_rate"]
                self.frame += 1
                last = frames is not None and self.frame >= frames
                if last and screenshot and shot is None:
                    shot = screenshot
                if shot:
                    with atomic_path(shot) as tmp:
                        gui.show(str(tmp))
                    print(f"screenshot {shot}")
                else:
                    gui.show()
                if last:
                    break
            m = self.sim.metrics(0)
            return {"frames": self.frame, "fps": self.frame / max(time.perf_counter() - t0, 1e-9),
                    "tick": self.sim.tick_of(0), "method": self.method,
                    "overlay": self.overlay or "none", "coverage": m["coverage"],
                    "contact_rate": m["contact_rate"],
                    "params": {name: getattr(self.sim.config, name) for name in sliders}}
        finally:
            gui.close()
            self.sim.close()

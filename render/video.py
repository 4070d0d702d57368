"""Headless video of one run or a side-by-side comparison: H.264 MP4 or GIF, chosen by the suffix."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from space_ti.errors import SpaceError
from space_ti.io import atomic_path, check_output
from space_ti.render.frame import FREE, render

SUFFIXES = (".mp4", ".gif")
SEPARATOR = 6  # white pixels between side-by-side panels


def check_video_path(path) -> Path:
    return check_output(path, SUFFIXES, "videos")


def frame_ticks(total: int, every: int) -> list[int]:
    """Ticks a video of `total` ticks shows: 0, every, 2 every, ... and the last one."""
    ticks = list(range(0, total + 1, every))
    if ticks[-1] != total:
        ticks.append(total)
    return ticks


def side_by_side(images: list[np.ndarray]) -> np.ndarray:
    h = max(i.shape[0] for i in images)
    cols = []
    for k, img in enumerate(images):
        if img.shape[0] < h:
            img = np.pad(img, ((0, h - img.shape[0]), (0, 0), (0, 0)), constant_values=255)
        cols.append(img)
        if k < len(images) - 1:
            cols.append(np.full((h, SEPARATOR, 3), FREE, np.uint8))
    return np.concatenate(cols, axis=1)


def even(img: np.ndarray) -> np.ndarray:
    """H.264 in yuv420p needs even sides."""
    h, w = img.shape[:2]
    return np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), constant_values=255) if (h | w) % 2 else img


class VideoWriter:
    """Frames go to a temporary file that replaces `path` only when the video is complete."""

    def __init__(self, path, fps: float):
        self.path = check_video_path(path)
        if not fps > 0:
            raise SpaceError(f"--fps: must be positive, got {fps}")
        self.fps = fps

    def __enter__(self):
        import imageio.v2 as imageio

        self._atomic = atomic_path(self.path)
        tmp = self._atomic.__enter__()
        if self.path.suffix.lower() == ".mp4":
            self._w = imageio.get_writer(tmp, format="FFMPEG", fps=self.fps, codec="libx264",
                                         pixelformat="yuv420p", macro_block_size=1, quality=8,
                                         ffmpeg_log_level="error")
        else:
            self._w = imageio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / self.fps, loop=0)
        self.frames = 0
        self.size = None
        return self

    def add(self, img: np.ndarray) -> None:
        img = even(img)
        if self.size is None:
            self.size = img.shape[:2]
        elif img.shape[:2] != self.size:
            raise ValueError(f"frame {self.frames} is {img.shape[:2]}, the video is {self.size}")
        self._w.append_data(img)
        self.frames += 1

    def __exit__(self, *exc):
        try:
            self._w.close()
        except BaseException as failure:
            # A writer that fails to close has left a truncated file: it must not be renamed into place.
            self._atomic.__exit__(type(failure), failure, failure.__traceback__)
            raise
        return self._atomic.__exit__(*exc)


def write_run_video(plan, methods: list[str], robots: int, seed: int, config, out, fps: float = 30,
                    every: int = 10, ticks: int | None = None, overlay: str | None = None,
                    panel_width: int = 960, threads: int | None = None, progress: bool = True) -> dict:
    """One panel per method, same seed, all stepped to the same tick before each frame.

    Without `ticks` each run stops at its coverage target (its panel then holds still) and the video ends
    when all have; with `ticks` every run goes exactly that far.
    """
    from tqdm import tqdm

    from space_ti.render.frame import check_overlay
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    check_video_path(out)
    overlay = check_overlay(overlay)
    if every <= 0:
        raise SpaceError(f"--every: must be positive, got {every}")
    if ticks is not None and ticks > config.max_ticks:
        config = config.replace(max_time=ticks * config.tick)
    scenes = [Scene(plan, m, robots) for m in methods]
    total = ticks if ticks is not None else config.max_ticks
    ppc = panel_width / plan.occ.shape[1]
    sims = []
    try:
        for scene in scenes:
            sims.append(Simulation(scene, config, seed, threads=threads, stop_at_target=ticks is None))
        bar = tqdm(total=total, unit="tick", disable=not progress, file=sys.stderr, desc="video")
        with VideoWriter(out, fps) as w:
            t = 0
            while True:
                titles = [s.scene.method if len(sims) > 1 else None for s in sims]
                lines = [(f"coverage {s.coverage():.1%}",) for s in sims]
                w.add(side_by_side([render(s, 0, ppc, overlay=overlay, title=ti, lines=ln)
                                    for s, ti, ln in zip(sims, titles, lines)]))
                if t >= total or all(s.finished() for s in sims):
                    break
                n = min(every, total - t)
                for s in sims:
                    s.step(n)
                t += n
                bar.update(n)
            # Runs that reached their target before max_time end the video, and its progress, there.
            bar.total = t
            bar.refresh()
            bar.close()
        return {"frames": w.frames, "size": w.size, "ticks": t}
    finally:
        for s in sims:
            s.close()

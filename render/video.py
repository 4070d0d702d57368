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


class Film:
    """One method's run as a panel of the video: step, then draw."""

    def __init__(self, plan, method: str, robots: int, seed: int, config, *, stop_at_target: bool, px_per_cell: float,
                 overlay: str | None, title: str | None, threads: int | None = None):
        from space_ti.scenes import Scene
        from space_ti.simulation import Simulation

        self.sim = Simulation(Scene(plan, method, robots), config, seed, threads=threads,
                              stop_at_target=stop_at_target)
        self.ppc, self.overlay, self.title = px_per_cell, overlay, title

    def frame(self, ticks: int) -> tuple[np.ndarray, bool]:
        """The panel after `ticks` more ticks, and whether the run is done."""
        self.sim.step(ticks)
        img = render(self.sim, 0, self.ppc, overlay=self.overlay, title=self.title,
                     lines=(f"coverage {self.sim.coverage():.1%}",))
        return img, self.sim.finished()

    def close(self) -> None:
        self.sim.close()


_films: dict[int, Film] = {}  # in a worker process: the panels it films, by their column


def _open_film(column: int, *args, **kwargs) -> None:
    _films[column] = Film(*args, threads=1, **kwargs)


def _film_frame(column: int, ticks: int) -> tuple[np.ndarray, bool]:
    return _films[column].frame(ticks)


def _close_film(column: int) -> None:
    _films.pop(column).close()


class _Remote:
    """A Film in a worker process (one Taichi thread), driven through its lane."""

    def __init__(self, lane, column: int, *args, **kwargs):
        self.lane, self.column = lane, column
        lane.submit(_open_film, column, *args, **kwargs).result()

    def frame_later(self, ticks: int):
        return self.lane.submit(_film_frame, self.column, ticks)

    def close(self) -> None:
        self.lane.submit(_close_film, self.column).result()


def write_run_video(plan, methods: list[str], robots: int, seed: int, config, out, fps: float = 30,
                    every: int = 10, ticks: int | None = None, overlay: str | None = None,
                    panel_width: int = 960, threads: int | None = None, progress: bool = True,
                    workers: int = 1) -> dict:
    """One panel per method, same seed, all stepped to the same tick before each frame.

    Without `ticks` each run stops at its coverage target (its panel then holds still) and the video ends
    when all have; with `ticks` every run goes exactly that far. With `workers` > 1 and several methods
    the panels are stepped and drawn at once in spawned worker processes of one Taichi thread each; a
    run does not depend on its thread count, so the frames are the same.
    """
    from contextlib import ExitStack

    from tqdm import tqdm

    from space_ti.render.frame import check_overlay
    from space_ti.scenes import Scene

    check_video_path(out)
    overlay = check_overlay(overlay)
    if every <= 0:
        raise SpaceError(f"--every: must be positive, got {every}")
    if ticks is not None and ticks > config.max_ticks:
        config = config.replace(max_time=ticks * config.tick)
    for m in methods:  # every method name is checked before any work
        Scene(plan, m, robots)
    total = ticks if ticks is not None else config.max_ticks
    panel = dict(stop_at_target=ticks is None, px_per_cell=panel_width / plan.occ.shape[1], overlay=overlay)
    titles = [m if len(methods) > 1 else None for m in methods]
    films = []
    with ExitStack() as stack:
        if workers > 1 and len(methods) > 1:
            from space_ti.sweep.runner import worker_lanes

            lanes = stack.enter_context(worker_lanes(min(workers, len(methods))))
            for k, (m, title) in enumerate(zip(methods, titles)):
                films.append(_Remote(lanes[k % len(lanes)], k, plan, m, robots, seed, config, title=title, **panel))
                stack.callback(films[-1].close)

            def frames(n):
                return [f.result() for f in [remote.frame_later(n) for remote in films]]
        else:
            for m, title in zip(methods, titles):
                films.append(Film(plan, m, robots, seed, config, title=title, threads=threads, **panel))
                stack.callback(films[-1].close)

            def frames(n):
                return [local.frame(n) for local in films]

        bar = tqdm(total=total, unit="tick", disable=not progress, file=sys.stderr, desc="video")
        with VideoWriter(out, fps) as w:
            t, n = 0, 0
            while True:
                shown = frames(n)
                w.add(side_by_side([img for img, _ in shown]))
                if t >= total or all(done for _, done in shown):
                    break
                n = min(every, total - t)
                t += n
                bar.update(n)
            # Runs that reached their target before max_time end the video, and its progress, there.
            bar.total = t
            bar.refresh()
            bar.close()
        return {"frames": w.frames, "size": w.size, "ticks": t}

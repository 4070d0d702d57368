"""The bench's timings of two user commands, each run as a user runs it, in its own process with 2 workers,
from process start to the last file written: `space-ti figure fig3` (the paper's Fig. 3, five rows of
N = 256 on the KTH floor) and `space-ti reproduce --quick` (both paper presets, 144 runs, and the report).
Each runs first on an empty Taichi cache, then on the cache that run left, since compiling the methods'
kernels is much of a first run."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

WORKERS = 2


def cold_then_warm(python: str, argv: Callable[[Path, str], list[str]], res: dict, cwd: Path | None = None) -> dict:
    """`res` with the wall seconds of `space-ti <argv(tmp, key)>`, run by the interpreter `python`, on an empty
    cache (`cold_s`) and then on the cache it left (`seconds`), or `error` (the last line of its stderr) if a
    run failed."""
    with tempfile.TemporaryDirectory(prefix="space-ti-bench-command-") as tmp:
        env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(Path(tmp) / "cache")}
        for key in ("cold_s", "seconds"):
            start = time.perf_counter()
            proc = subprocess.run([python, "-m", "space_ti.cli", *argv(Path(tmp), key)], capture_output=True,
                                  text=True, env=env, cwd=cwd)
            if proc.returncode != 0:
                res["error"] = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                return res
            res[key] = time.perf_counter() - start
    return res


def figure_time(maps_dir: Path, preset: str = "fig3") -> dict:
    """`space-ti figure <preset>`: {"preset", "workers", "cold_s", "seconds"} or "error"."""
    return cold_then_warm(sys.executable, lambda tmp, key: ["figure", preset, "--maps-dir", str(maps_dir), "--workers",
                                                            str(WORKERS), "-o", str(tmp / f"{preset}.png")],
                          {"preset": preset, "workers": WORKERS})


def reproduce_time(maps_dir: Path) -> dict:
    """`space-ti reproduce --quick`, each run into a folder of its own (one folder would make the second
    run resume a finished study): {"workers", "cold_s", "seconds"} or "error"."""
    return cold_then_warm(sys.executable, lambda tmp, key: ["reproduce", "--quick", "--maps-dir", str(maps_dir),
                                                            "--workers", str(WORKERS), "--out",
                                                            str(tmp / f"reproduce-{key}")],
                          {"workers": WORKERS})


def format_figure(r: dict) -> str:
    return _format(f"space-ti figure {r['preset']} --workers {r['workers']}", r)


def format_reproduce(r: dict) -> str:
    return _format(f"space-ti reproduce --quick --workers {r['workers']}", r)


def _format(head: str, r: dict) -> str:
    if "error" in r:
        return f"{head}  {r['error']}"
    return f"{head}  {r['cold_s']:.1f} s with an empty Taichi cache, {r['seconds']:.1f} s with a warm one"

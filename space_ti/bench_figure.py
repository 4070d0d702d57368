"""The bench's figure timing: `space-ti figure fig3` (the paper's Fig. 3, five rows of N = 256 on the KTH
floor) run as a user runs it, in its own process with 2 workers, from process start to the file written;
first on an empty Taichi cache, then on the cache that run left, since compiling the five methods' kernels
is much of a first run."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WORKERS = 2


def figure_time(maps_dir: Path, preset: str = "fig3") -> dict:
    """Wall seconds of `space-ti figure <preset>` with an empty and then a warm cache (`cold_s`, `seconds`);
    `error` (the last line of its stderr) if it failed."""
    res = {"preset": preset, "workers": WORKERS}
    with tempfile.TemporaryDirectory(prefix="space-ti-bench-figure-") as tmp:
        env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(Path(tmp) / "cache")}
        cmd = [sys.executable, "-m", "space_ti.cli", "figure", preset, "--maps-dir", str(maps_dir),
               "--workers", str(WORKERS), "-o", str(Path(tmp) / f"{preset}.png")]
        for key in ("cold_s", "seconds"):
            start = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                res["error"] = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                return res
            res[key] = time.perf_counter() - start
    return res


def format_figure(r: dict) -> str:
    head = f"space-ti figure {r['preset']} --workers {r['workers']}"
    if "error" in r:
        return f"{head}  {r['error']}"
    return f"{head}  {r['cold_s']:.1f} s with an empty Taichi cache, {r['seconds']:.1f} s with a warm one"

"""The bench's figure timing: `space-ti figure fig3` (the paper's Fig. 3, five rows of N = 256 on the KTH
floor) run as a user runs it, in its own process with 2 workers, from process start to the file written."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

WORKERS = 2


def figure_time(maps_dir: Path, preset: str = "fig3") -> dict:
    """Wall seconds of `space-ti figure <preset>`; `error` (its last line of stderr) if it failed."""
    with tempfile.TemporaryDirectory(prefix="space-ti-bench-figure-") as tmp:
        out = Path(tmp) / f"{preset}.png"
        cmd = [sys.executable, "-m", "space_ti.cli", "figure", preset, "--maps-dir", str(maps_dir),
               "--workers", str(WORKERS), "-o", str(out)]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        seconds = time.perf_counter() - start
    res = {"preset": preset, "workers": WORKERS}
    if proc.returncode != 0:
        res["error"] = (proc.stderr.strip().splitlines() or ["no output"])[-1]
    else:
        res["seconds"] = seconds
    return res


def format_figure(r: dict) -> str:
    head = f"space-ti figure {r['preset']} --workers {r['workers']}"
    return f"{head}  {r['error']}" if "error" in r else f"{head}  {r['seconds']:.1f} s"

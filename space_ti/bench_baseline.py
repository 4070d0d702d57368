"""The code the second performance issue was filed against (BASELINE_COMMIT), timed on this machine beside
the bench's own figures: the full sweep's projection, `space-ti figure fig3` and `space-ti reproduce --quick`,
each measured right after the bench's own, since this machine's speed drifts by tens of percent in minutes.

That issue asks for half of those three "on the same machine". The same code runs up to 2x faster on one
machine of this kind than on another, so the figures it quoted (61 min, 45 s, 3 min 35 s) judge nothing on
another machine; a ratio to the baseline run in the same bench does. The baseline is a checkout of that
commit with its own environment (`pip install -e` of it), named by its interpreter."""

from __future__ import annotations

import functools
import json
import os
import subprocess
from pathlib import Path

from space_ti.bench_figure import WORKERS, cold_then_warm
from space_ti.errors import SpaceError

BASELINE_COMMIT = "3d9c5a8"
# The baseline's own projection of the paper sweep: its bench reads its maps from a module constant, which is
# pointed at the maps this bench uses.
_PROJECT = ("import json, sys; from pathlib import Path; import space_ti.bench as b; b.MAPS_DIR = Path(sys.argv[1]); "
            "print(json.dumps(b.sweep_projection(sys.argv[2] == 'quick')))")


@functools.lru_cache(maxsize=None)
def baseline_checkout(python: str) -> Path:
    """The checkout whose space_ti the interpreter `python` imports, checked to be at BASELINE_COMMIT (once a
    bench: each check starts that interpreter)."""
    if not os.access(python, os.X_OK) or Path(python).is_dir():
        raise SpaceError(f"--baseline-python {python}: not an executable file")
    # Run from the root, so the interpreter finds the space_ti it has installed, not one in the working folder.
    where = subprocess.run([python, "-c", "import space_ti, pathlib; print(pathlib.Path(space_ti.__file__).parent)"],
                           capture_output=True, text=True, cwd="/")
    if where.returncode != 0:
        raise SpaceError(f"--baseline-python {python}: it cannot import space_ti (install a checkout of "
                         f"{BASELINE_COMMIT} into it with pip install -e)")
    package = Path(where.stdout.strip().splitlines()[-1])
    head = subprocess.run(["git", "-C", str(package), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        raise SpaceError(f"--baseline-python {python}: its space_ti ({package}) is not in a git checkout")
    commit = head.stdout.strip()
    if not commit.startswith(BASELINE_COMMIT):
        raise SpaceError(f"--baseline-python {python}: its space_ti is at {commit[:7]}, not {BASELINE_COMMIT}")
    return package.parent


def sweep_projection(python: str, quick: bool, maps_dir: Path) -> dict:
    """The baseline's own projection of the paper sweep (its bench's `sweep_projection`), or {"error"}."""
    proj = subprocess.run([python, "-c", _PROJECT, str(maps_dir), "quick" if quick else "full"], capture_output=True,
                          text=True, cwd=baseline_checkout(python))
    if proj.returncode != 0:
        return {"error": (proj.stderr.strip().splitlines() or ["no output"])[-1]}
    return json.loads(proj.stdout.strip().splitlines()[-1])


def figure_time(python: str, maps_dir: Path) -> dict:
    """The baseline's `space-ti figure fig3`, the keys of `bench_figure.figure_time`. Its rows run one after
    another in one process: the baseline had no workers for figures."""
    return cold_then_warm(python, lambda tmp, key: ["figure", "fig3", "--maps-dir", str(maps_dir), "-o",
                                                    str(tmp / "fig3.png")],
                          {"preset": "fig3", "workers": 1}, cwd=baseline_checkout(python))


def reproduce_time(python: str, maps_dir: Path) -> dict:
    """The baseline's `space-ti reproduce --quick`, the keys of `bench_figure.reproduce_time`."""
    return cold_then_warm(python, lambda tmp, key: ["reproduce", "--quick", "--maps-dir", str(maps_dir), "--workers",
                                                    str(WORKERS), "--out", str(tmp / f"reproduce-{key}")],
                          {"workers": WORKERS}, cwd=baseline_checkout(python))

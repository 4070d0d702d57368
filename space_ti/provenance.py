"""What a result was made from: a fingerprint of the model code and a hash of the scene a run consumed.

A stored result (a sweep's database row, a run.json) is reused or trusted only while both are unchanged:
the code fingerprint covers every module that can change a run, the scene hash covers what the run read
after map processing (occupancy after carving, configuration space, reachable ground truth, start cell and
the robots' start lattice), so a change to door carving or placement changes it even when the map file and
the code of the kernels do not.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

# Modules of the packages below that only present, store or time results, check the model against a
# reference or print which maps a preset's rule picks (scenes/selection.py; the preset files are what runs
# read): they cannot change a run. Everything else in those packages is fingerprinted, so a new module
# counts by default.
_PRESENTATION = {"cli.py", "io.py", "paths.py", "presets.py", "reference.py", "provenance.py", "selection.py"}


def _model_files() -> list[Path]:
    import space_ti
    import space_ti.kernels
    import space_ti.maps
    import space_ti.methods
    import space_ti.scenes

    files: list[Path] = []
    for package in (space_ti, space_ti.kernels, space_ti.maps, space_ti.methods, space_ti.scenes):
        root = Path(package.__file__).parent
        files += [p for p in sorted(root.glob("*.py")) if p.name not in _PRESENTATION and not p.name.startswith("bench")]
    return files


@functools.lru_cache(maxsize=1)
def model_fingerprint() -> str:
    """A hash of the model's source (configuration, maps, scenes, methods, kernels, simulation): a stored
    result is reused only by the code that produced it, even while the package version stays the same."""
    h = hashlib.sha256()
    for f in _model_files():
        h.update(f"{f.parent.name}/{f.name}".encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def scene_hash(plan, layout, start_xy: np.ndarray) -> str:
    """A hash of everything a run reads from its scene before the first tick."""
    h = hashlib.sha256()
    h.update(f"{plan.occ.shape}|{plan.cell!r}|{layout.start}".encode())
    for grid in (plan.occ, layout.cspace, layout.reach):
        h.update(np.ascontiguousarray(grid, dtype=np.uint8).tobytes())
    h.update(np.ascontiguousarray(start_xy, dtype=np.float32).tobytes())
    return h.hexdigest()


def planned_scene_hash(plan, config, robots: int, layouts: dict | None = None) -> str:
    """The scene hash a simulation of `robots` robots on `plan` will have, without building one; `layouts`
    caches the layout per plan across calls (it is the costly part)."""
    from space_ti.maps import place_robots
    from space_ti.layout import layout_of

    key = (plan.content_hash, config.robot_radius)
    layout = layouts.get(key) if layouts is not None else None
    if layout is None:
        layout = layout_of(plan, config.robot_radius)
        if layouts is not None:
            layouts[key] = layout
    start_xy = place_robots(plan.occ, plan.cell, config.robot_radius, robots, layout.start,
                            gap=config.start_gap, name=plan.name)
    return scene_hash(plan, layout, start_xy)

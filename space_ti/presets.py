"""The one registry of the TOML presets in `scenes/`: sweep presets, figure scenes (a `[figure]` table) and
parameter files (a `[sim]` table alone).

Found without importing `space_ti.scenes`, which pulls in Taichi, so listing them keeps `--help` fast.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from space_ti.config import read_toml
from space_ti.errors import SpaceError

PAPER_PRESETS = ("paper-houseexpo", "paper-kth")  # the sweeps of the paper's Table I


def preset_dir() -> Path:
    return Path(next(iter(importlib.util.find_spec("space_ti.scenes").submodule_search_locations)))


def kind_of(raw: dict) -> str:
    """"figure" (a [figure] table), "config" (parameters only, such as the calibrated.toml that
    `space-ti calibrate` writes: a [sim] table and no maps) or "sweep"."""
    if "figure" in raw:
        return "figure"
    return "config" if "sim" in raw and "maps" not in raw else "sweep"


def presets(kind: str) -> dict[str, Path]:
    """{name: path} of the presets of one kind, "sweep", "figure" or "config". A file that does not parse
    counts as a sweep preset, so that loading it by name reports what is wrong with it."""
    out = {}
    for path in sorted(preset_dir().glob("*.toml")):
        try:
            found = kind_of(read_toml(path))
        except SpaceError:
            found = "sweep"
        if found == kind:
            out[path.stem] = path
    return out

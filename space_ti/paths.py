"""Where the real map data is, by one rule for every command, preset and benchmark."""

from __future__ import annotations

import os
from pathlib import Path

MAPS_ENV = "SPACE_TI_MAPS"
DEFAULT_MAPS_DIR = Path("..") / "shared" / "maps"


def maps_dir(arg: str | Path | None = None) -> Path:
    """--maps-dir, else $SPACE_TI_MAPS, else ../shared/maps relative to the working directory."""
    return Path(arg or os.environ.get(MAPS_ENV) or DEFAULT_MAPS_DIR)


def paper_table(arg: str | Path | None = None, maps: str | Path | None = None) -> Path:
    """--paper, else the paper's Table I beside the maps folder (../shared/paper/table1.csv)."""
    return Path(arg) if arg else maps_dir(maps).parent / "paper" / "table1.csv"

"""The rules that chose the maps of the paper presets (paper-houseexpo.toml, paper-kth.toml), of
largest-houseexpo.toml and of the held-out presets (heldout-houseexpo.toml, heldout-kth.toml), as code.

Map loading decides what passes a rule (door carving changes the reachable fraction), so whenever it
changes, rerun `python -m space_ti.scenes.selection --maps-dir ../shared/maps` and compare with the
presets' lists (tests/test_maps.py does).
"""

from __future__ import annotations

import argparse
import glob
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from space_ti.config import SimConfig

REACHABLE_FRACTION = 0.95
HOUSEEXPO_MAPS = 16
KTH_MAPS = 8
KTH_SCALE = 0.5                                  # the worlds are drawn at twice the declared scale
KTH_SIDE_M = (25.0, 70.0)                        # the paper: "floors of 25 to 70 meters across"
# OSU's data_post_processing/flagged_worlds.txt (see ../shared/maps/SOURCES.md).
KTH_FLAGGED = ("0510032192_A_40_1_203", "50037764_PLAN2")


@dataclass(frozen=True)
class Measured:
    spec: str                                    # path relative to the maps folder, as presets list maps
    width_m: float
    height_m: float
    free_m2: float
    reachable_m2: float

    @property
    def reachable_fraction(self) -> float:
        return self.reachable_m2 / self.free_m2


def measure(maps_dir: Path, patterns: tuple[str, ...], scale: float = 1.0) -> list[Measured]:
    from space_ti.maps import describe, load_map

    cfg = SimConfig()
    out = []
    for pattern in patterns:
        for path in sorted(glob.glob(str(maps_dir / pattern))):
            plan = load_map(path, cell=cfg.cell_size, scale=scale, door_width=cfg.door_width,
                            robot_radius=cfg.robot_radius)
            d = describe(plan, cfg.robot_radius)
            out.append(Measured(Path(path).relative_to(maps_dir).as_posix(), d["width_m"], d["height_m"],
                                d["free_m2"], d["reachable_m2"]))
    return out


def evenly_ranked(candidates: list[Measured], k: int) -> list[Measured]:
    """The k candidates at evenly spaced ranks of reachable area, smallest and largest included."""
    ranked = sorted(candidates, key=lambda m: (m.reachable_m2, m.spec))
    return [ranked[i] for i in np.round(np.linspace(0, len(ranked) - 1, k)).astype(int)] if ranked else []


def largest(candidates: list[Measured], k: int) -> list[Measured]:
    """The k candidates of largest reachable area, smallest first."""
    return sorted(candidates, key=lambda m: (m.reachable_m2, m.spec))[-k:] if k > 0 else []


def left_out(candidates: list[Measured], *chosen: list[Measured]) -> list[Measured]:
    """The candidates in none of the chosen lists: maps no fit or search of the other presets has seen."""
    taken = {m.spec for maps in chosen for m in maps}
    return [m for m in candidates if m.spec not in taken]


def min_home_m2(cfg: SimConfig = SimConfig()) -> float:
    """Three times the footprint of 256 robots, (2r + start gap)^2 each: the largest swarm starts on no more
    than a third of the floor."""
    return 3 * 256 * (2 * cfg.robot_radius + cfg.start_gap) ** 2


def houseexpo_candidates(measured: list[Measured]) -> list[Measured]:
    floor = min_home_m2()
    return [m for m in measured if m.reachable_fraction >= REACHABLE_FRACTION and m.reachable_m2 >= floor]


def kth_candidates(measured: list[Measured]) -> list[Measured]:
    lo, hi = KTH_SIDE_M
    return [m for m in measured if m.reachable_fraction >= REACHABLE_FRACTION
            and lo <= max(m.width_m, m.height_m) <= hi and Path(m.spec).stem not in KTH_FLAGGED]


def select(maps_dir: Path) -> dict[str, tuple[list[Measured], list[Measured]]]:
    """{preset name: (maps passing its rule, the maps chosen)}."""
    homes = houseexpo_candidates(measure(maps_dir, ("houseexpo/*.json", "houseexpo/*.yaml")))
    floors = kth_candidates(measure(maps_dir, ("kth/osu_gazebo_worlds/*.world",), KTH_SCALE))
    stratified, large = evenly_ranked(homes, HOUSEEXPO_MAPS), largest(homes, HOUSEEXPO_MAPS)
    floors_chosen = evenly_ranked(floors, KTH_MAPS)
    homes_left, floors_left = left_out(homes, stratified, large), left_out(floors, floors_chosen)
    return {"paper-houseexpo": (homes, stratified),
            "largest-houseexpo": (homes, large),
            "paper-kth": (floors, floors_chosen),
            "heldout-houseexpo": (homes_left, largest(homes_left, HOUSEEXPO_MAPS)),
            "heldout-kth": (floors_left, evenly_ranked(floors_left, KTH_MAPS))}


def main(argv: list[str] | None = None) -> int:
    from space_ti.paths import maps_dir

    ap = argparse.ArgumentParser(prog="python -m space_ti.scenes.selection", description=__doc__.split("\n")[0])
    ap.add_argument("--maps-dir", type=Path, help="default $SPACE_TI_MAPS, else ../shared/maps")
    args = ap.parse_args(argv)
    for name, (passing, chosen) in select(maps_dir(args.maps_dir)).items():
        print(f"{name}: {len(passing)} maps pass, chosen:")
        for m in chosen:
            print(f'    "{m.spec}",  # {m.width_m:.1f} x {m.height_m:.1f} m, {m.reachable_m2:.0f} m^2 reachable')
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

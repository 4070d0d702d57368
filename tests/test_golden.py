"""Golden results: exact metrics of a fixed set of runs, committed in tests/golden_results.csv.

Any change of results, deliberate or not, fails here and shows as a diff of that table in review. When a
change of results is intended, regenerate the table and commit it with the reason:

    python tests/test_golden.py --update

Real-map cases need ../shared/maps (or $SPACE_TI_MAPS) and are skipped without it; `--update` keeps their
rows as they are when the maps are missing.
"""

from __future__ import annotations

import csv
import hashlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

TABLE = Path(__file__).with_name("golden_results.csv")
MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")
COLUMNS = ("case", "t_cov", "ticks", "coverage", "contacts", "wall_contacts", "path_length", "poses_sha256")


@dataclass(frozen=True)
class Case:
    map: str             # "procedural:SEED" or a path under the maps folder
    method: str
    robots: int
    seed: int
    scale: float = 1.0
    max_time: float | None = None  # seconds; None keeps the default

    @property
    def name(self) -> str:
        stem = self.map if self.map.startswith("procedural:") else Path(self.map).stem[:8]
        cap = "" if self.max_time is None else f" max_time={self.max_time:g}"
        return f"{stem} {self.method} N={self.robots} seed={self.seed}{cap}"

    @property
    def real(self) -> bool:
        return not self.map.startswith("procedural:")


METHODS = ("frontier", "mmpf", "alloc", "lane", "space", "random")
HOME = "houseexpo/0a1b29dba355df2ab02630133187bfab.json"
FLOOR = "kth/osu_gazebo_worlds/50010539.world"
CASES = (
    *(Case("procedural:1", m, 32, 1) for m in METHODS),
    Case("procedural:1", "space", 128, 1),      # `space-ti run` with no arguments
    Case("procedural:1", "frontier", 128, 1),
    Case("procedural:3", "space", 64, 2),
    Case(HOME, "space", 128, 1),
    Case(HOME, "frontier", 128, 1),
    Case(FLOOR, "space", 64, 1, scale=0.5, max_time=200.0),
    Case(FLOOR, "lane", 256, 3, scale=0.5, max_time=100.0),
)


def measure(case: Case) -> dict[str, str]:
    from space_ti.config import SimConfig
    from space_ti.scenes import Scene, make_plan
    from space_ti.simulation import Simulation

    config = SimConfig() if case.max_time is None else SimConfig(max_time=case.max_time)
    if case.real:
        plan = make_plan(MAPS / case.map, map_scale=case.scale, config=config)
    else:
        plan = make_plan(None, int(case.map.split(":")[1]), config=config)
    sim = Simulation(Scene(plan, case.method, case.robots), config, seed=case.seed)
    try:
        sim.run()
        m = sim.metrics()
        poses = np.concatenate([sim.positions().ravel(), sim.headings()]).astype(np.float32)
    finally:
        sim.close()
    return {"case": case.name, "t_cov": "censored" if m["t_cov"] is None else str(m["t_cov"]), "ticks": str(m["ticks"]),
            "coverage": repr(m["coverage"]), "contacts": str(m["contacts"]), "wall_contacts": str(m["wall_contacts"]),
            "path_length": repr(m["path_length"]), "poses_sha256": hashlib.sha256(poses.tobytes()).hexdigest()[:16]}


def read_table() -> dict[str, dict[str, str]]:
    with open(TABLE, newline="") as fh:
        return {row["case"]: row for row in csv.DictReader(fh)}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_results_equal_the_golden_table(case):
    if case.real and not MAPS.is_dir():
        pytest.skip(f"real maps not found at {MAPS}")
    want = read_table().get(case.name)
    assert want is not None, f"{case.name} is not in {TABLE.name}: run `python tests/test_golden.py --update`"
    got = measure(case)
    changed = [f"{k}: {want[k]} -> {got[k]}" for k in COLUMNS if want[k] != got[k]]
    assert not changed, (f"{case.name} changed ({'; '.join(changed)}). If that is intended, run "
                         f"`python tests/test_golden.py --update` and commit the table with the reason.")


def test_the_table_holds_exactly_the_cases():
    assert sorted(read_table()) == sorted(c.name for c in CASES)


def update() -> None:
    old = read_table() if TABLE.exists() else {}
    rows = []
    for case in CASES:
        if case.real and not MAPS.is_dir():
            if case.name not in old:
                raise SystemExit(f"{case.name}: real maps not found at {MAPS} and no previous row to keep")
            rows.append(old[case.name])
        else:
            rows.append(measure(case))
        print(",".join(rows[-1][k] for k in COLUMNS), flush=True)
    tmp = TABLE.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(TABLE)


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        raise SystemExit("usage: python tests/test_golden.py --update")
    update()

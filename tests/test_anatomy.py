"""Contact anatomy: the split of the counted contact pair-ticks by place, encounter and phase adds up to the
contact count, classifies a staged encounter, does not depend on threads or batch slots, reaches the
database (a schema-2 database migrates) and the report (its table and heat map)."""

from __future__ import annotations

import csv
import hashlib
import json
import sqlite3
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from space_ti.anatomy import CORRIDOR, ENCOUNTERS, KINDS, NARROW, PLACES, ROOM, START, place_classes, when_split
from space_ti.config import SimConfig
from space_ti.scenes import Scene, make_plan
from space_ti.simulation import Simulation


def split_totals(anatomy: dict) -> dict[str, int]:
    return {kind: sum(anatomy[kind].values()) for kind in KINDS}


def test_splits_sum_to_the_counted_contacts_also_past_the_target():
    """Run on past the coverage target (as the live window does): contacts after T_cov are not counted by the
    contact rate, and so not by the anatomy either."""
    sim = Simulation(Scene(make_plan(), "frontier", 128), SimConfig(coverage_target=0.3, max_time=60.0), seed=1,
                     stop_at_target=False)
    sim.run()
    m = sim.metrics()
    curve = sim.state.contact_curve.to_numpy()[0]
    assert m["t_cov"] is not None and m["contacts"] > 0
    assert curve[m["t_cov"] + 1: sim.tick_of() + 1].sum() > 0, "no contact after T_cov: nothing was tested"
    assert split_totals(m["anatomy"]) == {kind: m["contacts"] for kind in KINDS}
    assert int(sim.contact_heat().sum()) == m["contacts"]
    sim.close()


def corridor_point(sim) -> tuple[float, float]:
    """The middle of the procedural building's corridor spine, in metres, with 1.3 m of corridor either side."""
    classes, cell = sim.place_classes(), sim.scene.plan.cell
    y = int(np.argmax((classes == CORRIDOR).sum(axis=1)))
    x = int(np.median(np.nonzero(classes[y] == CORRIDOR)[0]))
    assert (classes[y, x - 13: x + 14] == CORRIDOR).all()
    return (x + 0.5) * cell, (y + 0.5) * cell


def test_staged_pair_meets_head_on_then_jams_in_the_corridor():
    """Two robots face each other in the corridor, with no guidance and no reactive terms, so each drives
    straight ahead: they close in head-on, then stand pressed face to face, a jam, every tick at the corridor."""
    sim = Simulation(Scene(make_plan(), "frontier", 2), SimConfig(), seed=1)
    x, y = corridor_point(sim)
    sim.set_params(w_f=0.0, w_n=0.0, w_o=0.0)
    # 1.21 m each side: they touch a few ticks after the 50-tick start-up window.
    sim.set_poses(np.array([[x - 1.21, y], [x + 1.21, y]]), np.array([0.0, np.pi]))
    sim.step(80)
    m = sim.metrics()
    enc, where = m["anatomy"]["encounter"], m["anatomy"]["where"]
    assert enc["head_on"] >= 1 and enc["jam"] >= 10, enc
    assert enc["head_on"] + enc["jam"] == m["contacts"]
    assert where["corridor"] == m["contacts"]
    sim.close()


def anatomy_of(seeds: list[int], threads: int | None = None) -> list[str]:
    """Per seed, the anatomy and a hash of the heat map, as text (equal text, equal integers)."""
    sim = Simulation(Scene(make_plan(), "frontier", 64), SimConfig(max_time=40.0), seeds=seeds, threads=threads)
    sim.run()
    out = [json.dumps({"contacts": sim.metrics(e)["contacts"], "anatomy": sim.metrics(e)["anatomy"],
                       "heat": hashlib.sha256(sim.contact_heat(e).tobytes()).hexdigest()}, sort_keys=True)
           for e in range(len(seeds))]
    sim.close()
    return out


OTHER_THREADS = r"""
import json, sys
from space_ti import runtime
runtime.init(int(sys.argv[1]))
sys.path.insert(0, sys.argv[2])
import test_anatomy as T
print(json.dumps(T.anatomy_of([1, 2])))
"""


def test_splits_do_not_depend_on_threads_or_batch_slots():
    from space_ti import runtime

    batched = anatomy_of([1, 2])
    assert all(json.loads(b)["contacts"] > 0 for b in batched), "no contact: nothing was tested"
    assert anatomy_of([2, 1]) == batched[::-1]
    assert anatomy_of([2]) == batched[1:]
    other = 1 if runtime.threads() != 1 else 2
    proc = subprocess.run([sys.executable, "-c", OTHER_THREADS, str(other), str(Path(__file__).parent)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == batched


def test_a_crowded_tick_is_dissected_as_the_numpy_reference_does():
    """The start lattice squeezed to 75 % around its centre: dozens of contact pairs of every kind in one tick,
    counted (no start-up window) into the heat map and encounter counters exactly as space_ti.reference does."""
    from space_ti import reference as R
    from space_ti.maps import procedural_map

    plan = procedural_map(seed=2, width=12.0, height=9.0, rooms=4)
    sim = Simulation(Scene(plan, "space", 40), SimConfig(startup_window=0.0), seed=3, stop_at_target=False)
    pos = sim.positions().astype(np.float64)
    centre = pos.mean(axis=0)
    sim.set_poses((centre + 0.75 * (pos - centre)).astype(np.float32), sim.headings())
    sim.step(1)
    ref = R.measure(R.from_simulation(sim))
    heat = sim.contact_heat().reshape(-1)
    assert ref["contacts"] == sim.metrics()["contacts"] > 20
    assert sum(ref["encounters"] > 0) >= 2, "one kind of encounter only: little was tested"
    assert sim.metrics()["anatomy"]["encounter"] == dict(zip(ENCOUNTERS, ref["encounters"].tolist()))
    np.testing.assert_array_equal(np.repeat(np.nonzero(heat)[0], heat[heat > 0]), ref["contact_cells"])
    sim.close()


def test_place_classes_of_a_drawn_floorplan():
    """Two 6 x 6 m rooms, a 1 m wide, 8 m long corridor beside them, joined by 0.9 m doors in 0.2 m walls."""
    cell = 0.1
    occ = np.ones((80, 150), np.uint8)
    occ[2:62, 2:62] = 0                      # room A, x 0.2-6.2 m
    occ[2:62, 64:124] = 0                    # room B, x 6.4-12.4 m
    occ[66:76, 2:124] = 0                    # corridor below, y 6.6-7.6 m
    occ[30:39, 62:64] = 0                    # door between the rooms
    occ[62:66, 90:99] = 0                    # door from room B to the corridor
    start = np.array([[3.2, 3.2]])
    classes = place_classes(occ, cell, start, SimConfig())
    at = lambda x, y: PLACES[classes[int(y / cell), int(x / cell)]]  # noqa: E731
    assert at(3.2, 3.2) == "start" and at(3.2, 4.1) == "start" and at(3.2, 4.4) == "room"
    assert at(6.3, 3.4) == "narrow" and at(9.45, 6.4) == "narrow"      # in the doorways
    assert at(5.9, 3.4) == "narrow"                                   # a doorway's approach
    assert at(3.0, 7.1) == "corridor" and at(11.0, 7.1) == "corridor"
    assert at(0.3, 0.3) == "room" and at(9.0, 1.0) == "room"          # a room's corner is room
    assert {START, NARROW, CORRIDOR, ROOM} == set(np.unique(classes[occ == 0]))


def test_when_split_puts_every_tick_in_one_phase():
    assert when_split(np.arange(1, 21)) == {"first": 1 + 2, "middle": sum(range(3, 19)), "last": 19 + 20}
    assert when_split(np.array([5])) == {"first": 5, "middle": 0, "last": 0}
    assert when_split(np.array([], np.int64)) == {"first": 0, "middle": 0, "last": 0}


# ---------------------------------------------------------------------------------------------- database, report
SCHEMA_2 = """
CREATE TABLE runs (
    key TEXT PRIMARY KEY NOT NULL, status TEXT NOT NULL CHECK (status IN ('ok', 'failed')), error TEXT,
    sweep TEXT NOT NULL, dataset TEXT NOT NULL, map TEXT NOT NULL, map_spec TEXT NOT NULL, map_hash TEXT NOT NULL,
    map_scale REAL, scene_hash TEXT, method TEXT NOT NULL, robots INTEGER NOT NULL, seed INTEGER NOT NULL,
    config TEXT NOT NULL,
    t_cov INTEGER, censored INTEGER, ticks INTEGER, coverage REAL, contact_rate REAL, wall_contact_rate REAL,
    contacts INTEGER, wall_contacts INTEGER, path_length REAL, path_per_area REAL,
    coverage_curve BLOB,
    batch_size INTEGER, setup_seconds REAL, run_seconds REAL, robot_ticks INTEGER,
    versions TEXT, finished_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX runs_group ON runs (dataset, robots, method);
PRAGMA user_version = 2;
"""


def anatomy_row(method: str, seed: int, contacts: int, heat: np.ndarray, scene: str = "s1"):
    from space_ti.sweep.db import encode_grid, result_row

    where = {"start": contacts // 4, "narrow": contacts // 4, "corridor": 0}
    where["room"] = contacts - sum(where.values())
    anatomy = {"where": where, "encounter": {"head_on": contacts, "crossing": 0, "following": 0, "jam": 0},
               "when": {"first": 0, "middle": contacts, "last": 0}}
    metrics = {"t_cov": 800, "censored": False, "ticks": 800, "coverage": 0.95, "contact_rate": contacts / 100,
               "wall_contact_rate": 1.0, "contacts": contacts, "wall_contacts": 5, "path_length": 100.0,
               "path_per_area": 2.0, "coverage_curve": [0.0, 0.95], "anatomy": anatomy}
    task = {"dataset": "Homes", "map_name": "home-a", "map_spec": "a.json", "map_hash": "ha", "map_scale": 1.0,
            "scene_hash": scene, "method": method, "robots": 64, "config": {"max_time": 1500.0}, "runs": [("k", seed)]}
    result = {"key": f"{method}-{seed}", "seed": seed, "status": "ok", "metrics": metrics,
              "contact_heat": encode_grid(heat), "robot_ticks": 1}
    return result_row(task, "test", result, {"space_ti": "t"})


def test_schema_2_database_migrates_and_its_runs_are_left_out_of_the_split(tmp_path):
    from space_ti.sweep.db import SCHEMA_VERSION, Store
    from space_ti.sweep.report import build

    db = tmp_path / "old.sqlite"
    con = sqlite3.connect(db)
    con.executescript(SCHEMA_2)
    curve = zlib.compress(np.array([0.0, 0.95], "<f4").tobytes())
    con.execute("INSERT INTO runs (key, status, sweep, dataset, map, map_spec, map_hash, method, robots, seed, config, "
                "t_cov, censored, ticks, contacts, contact_rate, coverage_curve) "
                "VALUES ('old', 'ok', 'x', 'Homes', 'home-a', 'a.json', 'ha', 'space', 64, 9, '{}', 700, 0, 700, 3, "
                "0.1, ?)", (curve,))
    con.commit()
    con.close()
    with Store(db) as store:
        assert store.conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
        store.put(anatomy_row("space", 1, 40, np.zeros((3, 4), np.int64)))
        rows = store.rows()
        assert store.scenes() == {}
    old, new = sorted(rows, key=lambda r: r["seed"], reverse=True)
    assert old["where_start"] is None and old["contact_heat"] is None
    assert new["where_room"] == 20 and new["encounter_head_on"] == 40
    from space_ti.sweep.anatomy_report import build as build_anatomy
    from space_ti.sweep.report import _method_order

    (ds,) = build_anatomy(rows, _method_order)["datasets"]
    assert ds["without_anatomy"] == 1 and ds["rows"][0]["methods"]["space"]["runs"] == 1
    assert build(rows)["datasets"][0]["rows"][0]["methods"]["space"]["runs"] == 2


def test_report_has_the_anatomy_table_and_the_heat_map(tmp_path):
    from space_ti.sweep.db import Store, encode_grid
    from space_ti.sweep.report import write_report

    occ = np.ones((20, 30), np.uint8)
    occ[2:18, 2:28] = 0
    heat = np.zeros(occ.shape, np.int64)
    heat[5, 5], heat[10, 20] = 30, 10
    with Store(tmp_path / "r.sqlite") as store:
        for method, contacts in (("frontier", 40), ("space", 8)):
            for seed in (1, 2):
                store.put(anatomy_row(method, seed, contacts, heat * contacts // 40))
        store.put_scene({"scene_hash": "s1", "map": "home-a", "cell": 0.1, "occ": encode_grid(occ),
                         "places": encode_grid(np.full(occ.shape, 3))})
        rows, scenes = store.rows(), store.scenes()
    (tmp_path / "rep").mkdir()
    paths, _ = write_report(rows, tmp_path / "rep", scenes)
    md = paths["anatomy.md"].read_text()
    assert "| N | method | runs | pair-ticks | start | narrow | corridor | room | head-on |" in md
    assert "| 64 | Front. | 2 | 80 | 25.0 | 25.0 | 0.0 | 50.0 | 100.0 | 0.0 | 0.0 | 0.0 | 0.0 | 100.0 | 0.0 |" in md
    assert "| 64 | SPACE | 2 | 16 | 25.0 | 25.0 | 0.0 | 50.0 |" in md
    heat_png = paths["heat_homes.png"]
    assert heat_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "home-a at N = 64" in md and "seeds 1, 2 summed" in md and "(heat_homes.png)" in md
    table = list(csv.DictReader(paths["anatomy.csv"].open()))
    assert [(r["method"], r["where_room"], float(r["where_room_share"])) for r in table] == \
        [("frontier", "40", 0.5), ("space", "8", 0.5)]
    assert r"\multicolumn{4}{c}{where}" in paths["anatomy.tex"].read_text()
    doc = json.loads(paths["results.json"].read_text())
    assert doc["anatomy"]["datasets"][0]["heat_map"]["file"] == "heat_homes.png"

"""Parameter points run through the sweep machinery: each point is one configuration, run as the tasks of a
sample of the presets' maps, methods, swarm sizes and seeds, into the sweep's resumable SQLite database.

The database gets two tables beside `runs`: `points` (name, role, the point's parameters) and `point_runs`
(which runs make up which point), written before the point's runs start, so a resumed or later analysis
(`space-ti claims-map`) reads everything from the database alone. A run shared by two points (the same key:
equal configurations) is run and stored once.

The maps of each preset are split once, by a fixed rule: sorted by area as the presets list them, the maps
at even positions (first, third, ...) are the training half, those at odd positions the test half, so both
halves span the sizes. A sample takes `maps` of a half at evenly spaced positions. A calibration fits one half
and scores the other; fitting each in turn is a two-fold cross-validation.
"""

from __future__ import annotations

import json
import sqlite3
from contextlib import closing
from dataclasses import dataclass, replace
from pathlib import Path

from space_ti.errors import SpaceError
from space_ti.sweep.db import Store
from space_ti.sweep.preset import Preset, Task, expand, load_preset, map_specs, share_room
from space_ti.sweep.report import counted

FIVE = ("frontier", "mmpf", "alloc", "lane", "space")   # the methods of Table I
HALVES = ("train", "test")

_TABLES = """
CREATE TABLE IF NOT EXISTS points (point TEXT PRIMARY KEY NOT NULL, role TEXT NOT NULL, params TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS point_runs (point TEXT NOT NULL, key TEXT NOT NULL, PRIMARY KEY (point, key));
"""


def other_half(half: str) -> str:
    return HALVES[1 - HALVES.index(half)]


def half_of(specs: list[str], half: str) -> list[str]:
    """The training (even positions) or test (odd positions) half of a preset's maps."""
    return list(specs[0::2] if half == "train" else specs[1::2])


def evenly(items: list, count: int | None) -> list:
    """`count` of `items` at evenly spaced positions, first and last included; all of them for None."""
    if count is None or count >= len(items):
        return list(items)
    if count == 1:
        return [items[0]]
    return [items[round(i * (len(items) - 1) / (count - 1))] for i in range(count)]


@dataclass(frozen=True)
class Sample:
    """Which runs make up one parameter point: per preset, `maps` maps of one half, the five methods the
    preset has, its swarm sizes among `robots` (all of them for None) and its first `seeds` seeds."""

    presets: tuple[str, ...]
    half: str
    maps: int | None
    seeds: int
    robots: tuple[int, ...] | None = None

    def for_half(self, half: str) -> "Sample":
        return replace(self, half=half)

    def describe(self) -> dict:
        return {"presets": list(self.presets), "half": self.half, "maps": self.maps, "seeds": self.seeds,
                "robots": None if self.robots is None else list(self.robots)}


class Planner:
    """Expands a sample for one configuration after another, loading every map once."""

    def __init__(self, sample: Sample, maps_dir: Path):
        if sample.half not in HALVES:
            raise SpaceError(f"unknown half {sample.half!r} (choose from {', '.join(HALVES)})")
        self.sample, self.maps_dir, self.cache = sample, maps_dir, {}
        self.presets: list[Preset] = []
        for name in sample.presets:
            preset = load_preset(name)
            specs = evenly(half_of(map_specs(preset, maps_dir), sample.half), sample.maps)
            if not specs:
                raise SpaceError(f"{preset.source}: its {sample.half} half has no map (a preset needs two maps "
                                 f"to be split)")
            methods = tuple(m for m in preset.methods if m in FIVE)
            robots = tuple(n for n in preset.robots if sample.robots is None or n in sample.robots)
            if not methods or not robots:
                raise SpaceError(f"{preset.source}: no {'method of Table I' if not methods else 'swarm size'} "
                                 f"to run (methods {', '.join(FIVE)}; sizes {sample.robots})")
            if sample.seeds > len(preset.seeds):
                raise SpaceError(f"{preset.source}: has {counted(len(preset.seeds), 'seed')}, {sample.seeds} asked for "
                                 f"(--seeds)")
            self.presets.append(replace(preset, maps=tuple(specs), map_globs=(), methods=methods, robots=robots,
                                        seeds=preset.seeds[:sample.seeds]))

    def maps(self) -> dict[str, list[str]]:
        return {p.dataset: list(p.maps) for p in self.presets}

    def tasks(self, params: dict[str, float]) -> list[Task]:
        """Every task of the sample with `params` over each preset's own [sim] table."""
        tasks: list[Task] = []
        for preset in self.presets:
            tasks += expand(replace(preset, config=preset.config.replace(**params)), self.maps_dir,
                            cache=self.cache)
        return share_room(tasks)


def record_points(db: str | Path, points: list[tuple[str, str, dict, list[Task]]]) -> None:
    """Store (name, role, params, tasks) of each point in the database before its runs start. A point of
    the same name with other parameters is an error: the database belongs to another study."""
    Store(db).close()  # creates the runs table and the database itself, atomically
    with closing(sqlite3.connect(db, timeout=30.0)) as con:
        con.executescript(_TABLES)
        stored = dict(con.execute("SELECT point, params FROM points"))
        for name, _, params, _ in points:
            if name in stored and json.loads(stored[name]) != params:
                raise SpaceError(f"{db}: its point {name} has other parameters, so it holds another study "
                                 f"(other bounds, design or seed); give another output folder")
        with con:
            for name, role, params, tasks in points:
                con.execute("INSERT OR REPLACE INTO points VALUES (?, ?, ?)",
                            (name, role, json.dumps(params, sort_keys=True)))
                con.executemany("INSERT OR IGNORE INTO point_runs VALUES (?, ?)",
                                [(name, r.key) for t in tasks for r in t.runs])


def stored_points(db: str | Path, roles: tuple[str, ...] | None = None) -> list[tuple[str, str, dict]]:
    """(name, role, params) of the points in a database, in name order."""
    with Store(db, create=False):
        pass  # refuses a file that is not a results database, in one line
    with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as con:
        if not con.execute("SELECT 1 FROM sqlite_master WHERE name = 'points'").fetchone():
            raise SpaceError(f"{db}: holds no parameter points (not made by sensitivity or calibrate)")
        out = [(n, r, json.loads(p)) for n, r, p in con.execute("SELECT * FROM points ORDER BY point")]
    return [p for p in out if roles is None or p[1] in roles]


def point_rows(db: str | Path, points: list[str], *, complete: bool = False) -> dict[str, list[dict]]:
    """The stored runs (status ok) of each point, in the report's order, the database read once; with
    `complete`, none for a point unless every run of it is stored and ok (a point still running, or with a
    failed run, says nothing whole)."""
    with Store(db, create=False) as store:
        keys = {p: {k for (k,) in store.conn.execute("SELECT key FROM point_runs WHERE point = ?", (p,))}
                for p in points}
        rows = store.rows()
    owners: dict[str, list[str]] = {}  # a run belongs to every point of its configuration
    for p in points:
        for k in keys[p]:
            owners.setdefault(k, []).append(p)
    out: dict[str, list[dict]] = {p: [] for p in points}
    for r in rows:
        for p in owners.get(r["key"], ()):
            out[p].append(r)
    return {p: [] if complete and len(out[p]) < len(keys[p]) else out[p] for p in points}


def rows_of(store_rows: list[dict], tasks: list[Task]) -> list[dict]:
    keys = {r.key for t in tasks for r in t.runs}
    return [r for r in store_rows if r["key"] in keys]


def run_points(db: str | Path, points: list[tuple[str, str, dict, list[Task]]], *, sweep: str, workers: int,
               executor: str = "local", scheduler: str | None = None, quiet: bool = False):
    """Record the points, then run all their tasks as one sweep (what is stored already is skipped, so a
    killed run of points resumes); returns the sweep's `SweepStats`."""
    from space_ti.sweep.runner import run_sweep

    record_points(db, points)
    unique: dict[tuple, Task] = {}
    for *_, tasks in points:
        for t in tasks:
            unique.setdefault(tuple(r.key for r in t.runs), t)
    return run_sweep(list(unique.values()), db, sweep=sweep, workers=workers, executor=executor,
                     scheduler=scheduler, quiet=quiet)

"""The sweep's results database: one SQLite row per run, keyed by the run's content key.

WAL journal and synchronous=FULL make every committed run survive a kill or a power loss; each run is
its own transaction, so an interrupted sweep loses at most the runs still computing. Only the driving
process writes; workers hand their results back to it.
"""

from __future__ import annotations

import json
import os
import sqlite3
import zlib
from pathlib import Path

import numpy as np

from space_ti.anatomy import columns as anatomy_columns
from space_ti.anatomy import flatten
from space_ti.errors import SpaceError

SCHEMA_VERSION = 3

METRIC_COLUMNS = ("t_cov", "censored", "ticks", "coverage", "contact_rate", "wall_contact_rate", "contacts",
                  "wall_contacts", "path_length", "path_per_area")
# The split of `contacts` by place, encounter and phase (space_ti/anatomy.py): where_start, ..., when_last.
ANATOMY_COLUMNS = tuple(anatomy_columns())

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error TEXT,
    sweep TEXT NOT NULL,
    dataset TEXT NOT NULL,
    map TEXT NOT NULL,
    map_spec TEXT NOT NULL,
    map_hash TEXT NOT NULL,
    map_scale REAL,
    scene_hash TEXT,
    method TEXT NOT NULL,
    robots INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    config TEXT NOT NULL,
    t_cov INTEGER, censored INTEGER, ticks INTEGER, coverage REAL, contact_rate REAL, wall_contact_rate REAL,
    contacts INTEGER, wall_contacts INTEGER, path_length REAL, path_per_area REAL,
    coverage_curve BLOB,
    {", ".join(f"{c} INTEGER" for c in ANATOMY_COLUMNS)}, contact_heat BLOB,
    batch_size INTEGER, setup_seconds REAL, run_seconds REAL, robot_ticks INTEGER,
    versions TEXT, finished_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX IF NOT EXISTS runs_group ON runs (dataset, robots, method);
CREATE TABLE IF NOT EXISTS scenes (
    scene_hash TEXT PRIMARY KEY NOT NULL,
    map TEXT NOT NULL,
    cell REAL NOT NULL,
    occ BLOB NOT NULL,
    places BLOB NOT NULL
);
PRAGMA user_version = {SCHEMA_VERSION};
"""

_COLUMNS = ("key", "status", "error", "sweep", "dataset", "map", "map_spec", "map_hash", "map_scale", "scene_hash",
            "method", "robots", "seed", "config") + METRIC_COLUMNS + ("coverage_curve",) + ANATOMY_COLUMNS + (
            "contact_heat", "batch_size", "setup_seconds", "run_seconds", "robot_ticks", "versions")

# A failed run may be replaced by a later attempt; a finished one never is.
_UPSERT = (f"INSERT INTO runs ({', '.join(_COLUMNS)}) VALUES ({', '.join('?' * len(_COLUMNS))}) "
           f"ON CONFLICT(key) DO UPDATE SET {', '.join(f'{c} = excluded.{c}' for c in _COLUMNS[1:])}, "
           f"finished_at = excluded.finished_at WHERE runs.status = 'failed'")


def encode_curve(curve) -> bytes:
    return zlib.compress(np.asarray(curve, dtype="<f4").tobytes(), 6)


def encode_grid(grid: np.ndarray) -> bytes:
    """A non-negative integer (H, W) grid, compressed: its shape, then uint32 cells (a heat map is mostly
    zeros and compresses well)."""
    grid = np.asarray(grid)
    return zlib.compress(np.array(grid.shape, "<u4").tobytes() + grid.astype("<u4").tobytes(), 6)


def decode_grid(blob: bytes) -> np.ndarray:
    raw = zlib.decompress(blob)
    H, W = np.frombuffer(raw[:8], "<u4")
    return np.frombuffer(raw[8:], "<u4").reshape(int(H), int(W)).astype(np.int64)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_partials(path: Path) -> None:
    for partial in path.parent.glob(f".{path.name}.*.partial"):
        pid = partial.name[len(path.name) + 2:-len(".partial")]
        if pid.isdigit() and not _pid_alive(int(pid)):
            partial.unlink(missing_ok=True)


def _create_atomically(path: Path) -> None:
    """Give `path` its full schema before it first appears, so a kill at any moment leaves either no
    database or a complete empty one, never a file without tables."""
    _remove_stale_partials(path)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    partial.unlink(missing_ok=True)
    try:
        conn = sqlite3.connect(partial, isolation_level=None)
        try:
            conn.execute("PRAGMA journal_mode = WAL")
            conn.executescript(_SCHEMA)
        finally:
            conn.close()
        with open(partial, "rb") as f:
            os.fsync(f.fileno())
        try:
            # link, not rename: a database another process created meanwhile is never replaced.
            os.link(partial, path)
        except FileExistsError:
            pass
        except OSError:
            if not path.exists():  # a filesystem without hard links
                os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


class Store:
    def __init__(self, path: str | Path, *, create: bool = True):
        self.path = Path(path)
        if not create and not self.path.is_file():
            raise SpaceError(f"{self.path}: no such results database")
        try:
            if create and not self.path.exists():
                _create_atomically(self.path)
            self.conn = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            version = self.conn.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as exc:
            raise SpaceError(f"{self.path}: not a results database ({exc})") from None
        except OSError as exc:
            raise SpaceError(f"{self.path}: cannot create the results database ({exc.strerror})") from None
        foreign = (tables and "runs" not in tables) or version not in (0, 1, 2, SCHEMA_VERSION)
        if foreign or (not tables and not create):
            raise SpaceError(f"{self.path}: not a space-ti results database")
        if create:
            self.conn.execute("PRAGMA journal_mode = WAL")
            self.conn.execute("PRAGMA synchronous = FULL")
            if version == 1:
                # Version 1 rows lack the map scale and scene hash; their keys predate the scene hash, so
                # a sweep reruns them rather than reusing them.
                self.conn.execute("ALTER TABLE runs ADD COLUMN map_scale REAL")
                self.conn.execute("ALTER TABLE runs ADD COLUMN scene_hash TEXT")
            if version in (1, 2):
                # Older rows have no contact anatomy (NULL: the report leaves them out of its split); their
                # keys predate the kernels that count it, so a sweep reruns them.
                for column in ANATOMY_COLUMNS:
                    self.conn.execute(f"ALTER TABLE runs ADD COLUMN {column} INTEGER")
                self.conn.execute("ALTER TABLE runs ADD COLUMN contact_heat BLOB")
            self.conn.executescript(_SCHEMA)
        self.conn.row_factory = sqlite3.Row

    def close(self) -> None:
        self.conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def statuses(self) -> dict[str, str]:
        return {k: s for k, s in self.conn.execute("SELECT key, status FROM runs")}

    def put(self, row: dict) -> None:
        """Store one run in its own transaction."""
        values = [row.get(c) for c in _COLUMNS]
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            self.conn.execute(_UPSERT, values)
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise

    def put_scene(self, scene: dict) -> None:
        """The floorplan and place classes of a scene, once: what the report draws heat maps over."""
        self.conn.execute("INSERT OR IGNORE INTO scenes (scene_hash, map, cell, occ, places) VALUES (?, ?, ?, ?, ?)",
                          (scene["scene_hash"], scene["map"], scene["cell"], scene["occ"], scene["places"]))

    def scenes(self) -> dict[str, dict]:
        """Every stored scene by its hash, grids decoded."""
        return {r[0]: {"map": r[1], "cell": r[2], "occ": decode_grid(r[3]), "places": decode_grid(r[4])}
                for r in self.conn.execute("SELECT scene_hash, map, cell, occ, places FROM scenes")}

    def rows(self, status: str | None = "ok") -> list[dict]:
        sql = "SELECT * FROM runs" + (" WHERE status = ?" if status else "") + " ORDER BY dataset, robots, method, map, seed"
        return [dict(r) for r in self.conn.execute(sql, (status,) if status else ())]

    def count(self, status: str | None = None) -> int:
        if status is None:
            return self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        return self.conn.execute("SELECT COUNT(*) FROM runs WHERE status = ?", (status,)).fetchone()[0]


def result_row(task: dict, sweep: str, result: dict, versions: dict) -> dict:
    """A database row from a worker's result for one seed of `task`."""
    row = {"key": result["key"], "status": result["status"], "error": result.get("error"), "sweep": sweep,
           "dataset": task["dataset"], "map": task["map_name"], "map_spec": task["map_spec"],
           "map_hash": task["map_hash"], "map_scale": task["map_scale"], "scene_hash": task["scene_hash"],
           "method": task["method"], "robots": task["robots"],
           "seed": result["seed"], "config": json.dumps(task["config"], sort_keys=True),
           "batch_size": len(task["runs"]), "setup_seconds": result.get("setup_seconds"),
           "run_seconds": result.get("run_seconds"), "robot_ticks": result.get("robot_ticks"),
           "versions": json.dumps(versions, sort_keys=True)}
    metrics = result.get("metrics")
    if metrics:
        for c in METRIC_COLUMNS:
            value = metrics[c]
            row[c] = int(value) if isinstance(value, bool) else value
        row["coverage_curve"] = encode_curve(metrics["coverage_curve"])
        if "anatomy" in metrics:
            row.update(flatten(metrics["anatomy"]))
    row["contact_heat"] = result.get("contact_heat")
    return row

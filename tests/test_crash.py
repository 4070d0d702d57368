"""Crash-safe results: a result file is either absent, its previous version, or complete; never partial.

Files are written to a temporary `.<stem>.*<suffix>` beside the target and renamed. A process killed
while it is writing may leave that temporary file behind (nothing can clean up after SIGKILL); it never
leaves a partial target, and no temporary exists before the write begins. The sweep database survives
SIGKILL at random moments (below); tests/test_sweep.py kills once right after the first stored run.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from space_ti.io import atomic_path, write_json
from space_ti.sweep import db as sweep_db


def test_failure_inside_the_write_keeps_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "run.json"
    write_json(target, {"old": True})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text('{"half": ')
            raise RuntimeError("crash after the simulation, during the write")
    assert json.loads(target.read_text()) == {"old": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]



@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_result_files_get_the_mode_the_umask_gives_new_files(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_json(tmp_path / "run.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "run.json").stat().st_mode & 0o777 == mode


def test_json_results_write_nan_and_infinity_as_null(tmp_path):
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    write_json(tmp_path / "run.json", {"contact_rate": float("nan"), "curve": [1.0, float("inf")], "n": (2,)})
    assert json.loads((tmp_path / "run.json").read_text(), parse_constant=refuse) == {
        "contact_rate": None, "curve": [1.0, None], "n": [2]}

def test_database_creation_failing_midway_leaves_no_database(tmp_path, monkeypatch):
    # Stands in for a kill between creating the file and creating its tables.
    monkeypatch.setattr(sweep_db, "_SCHEMA", sweep_db._SCHEMA + "\nSELECT no_such_function();")
    target = tmp_path / "runs.sqlite"
    with pytest.raises(sqlite3.OperationalError):
        sweep_db._create_atomically(target)
    assert list(tmp_path.iterdir()) == []


def test_new_database_appears_with_its_schema_and_stale_partials_go(tmp_path):
    target = tmp_path / "runs.sqlite"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".runs.sqlite.{int(dead.stdout)}.partial"
    stale.write_bytes(b"left by a killed sweep")
    with sweep_db.Store(target) as store:
        assert store.count() == 0
    con = sqlite3.connect(target)
    try:
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")} == {"runs"}
    finally:
        con.close()
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(("-wal", "-shm"))) == ["runs.sqlite"]


def test_sigkill_mid_run_leaves_no_partial_result(tmp_path):
    out, rec = tmp_path / "run.json", tmp_path / "traj.npz"
    out.write_text('{"previous": 1}')
    # A run that cannot finish within the wait: full coverage with few robots on the default building.
    proc = subprocess.Popen([sys.executable, "-m", "space_ti.cli", "run", "--robots", "4", "--set", "coverage_target=1",
                             "--set", "max_time=100000", "--out", str(out), "--record", str(rec)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    time.sleep(8)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert out.read_text() == '{"previous": 1}'
    assert not rec.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"], "a temporary file before any write"


SWEEP = """
maps = ["procedural:1"]
methods = ["space"]
robots = [16]
seeds = 16
batch_seeds = 1
[sim]
coverage_target = 0.3
max_time = 120.0
"""


def test_sweep_database_survives_sigkill_at_random_moments(tmp_path):
    """Kill a sweep's whole process group at random moments (start-up, compiling, simulating, writing),
    again and again; after every kill the database is intact and holds each finished run once, and the
    last rerun completes the sweep."""
    preset = tmp_path / "kills.toml"
    preset.write_text(SWEEP)
    db = tmp_path / "kills.sqlite"
    cmd = [sys.executable, "-m", "space_ti.cli", "sweep", str(preset), "--db", str(db), "--workers", "1", "--quiet"]
    moments = random.Random(20261214)
    survived = 0
    for _ in range(5):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            # A whole sweep takes longer than the longest wait even with every kernel cached (start-up
            # alone is seconds), so each kill lands: in start-up, compiling, simulating or writing.
            proc.wait(timeout=moments.uniform(0.5, 4.0))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            survived += 1
        if db.exists():
            con = sqlite3.connect(db)
            try:
                assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
                keys = [k for (k,) in con.execute("SELECT key FROM runs")]
                assert len(keys) == len(set(keys)) <= 16
            finally:
                con.close()
    assert survived == 5, f"only {survived} kills landed before the sweep finished"
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    con = sqlite3.connect(db)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs WHERE status = 'ok'").fetchone() == (16, 16)
    finally:
        con.close()

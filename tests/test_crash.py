"""Crash-safe results: a result file is either absent, its previous version, or complete; never partial.

Files are written to a temporary `.<stem>.*<suffix>` beside the target and renamed. A process killed
while it is writing may leave that temporary file behind (nothing can clean up after SIGKILL); it never
leaves a partial target, and no temporary exists before the write begins. The sweep database survives
SIGKILL at random moments (below); tests/test_sweep.py kills once right after the first stored run.
"""

from __future__ import annotations

import fcntl
import json
import os
import pty
import random
import re
import select
import signal
import sqlite3
import struct
import subprocess
import sys
import termios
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
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")} == {"runs", "scenes"}
    finally:
        con.close()
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(("-wal", "-shm"))) == ["runs.sqlite"]


def read_until(fd: int, pattern: bytes, proc) -> bytes:
    """What the child wrote to the terminal `fd` until `pattern` appeared (or it exited: then fail)."""
    seen = b""
    while not re.search(pattern, seen):
        if not select.select([fd], [], [], 1.0)[0]:
            assert proc.poll() is None, f"the process exited before printing {pattern!r}: {seen[-500:]!r}"
            continue
        try:
            seen += os.read(fd, 4096)
        except OSError:  # the terminal closed: the process is gone
            break
    assert re.search(pattern, seen), f"no {pattern!r} in {seen[-500:]!r}"
    return seen


def test_sigkill_mid_run_leaves_no_partial_result(tmp_path):
    out, rec = tmp_path / "run.json", tmp_path / "traj.npz"
    out.write_text('{"previous": 1}')
    # A run that cannot finish early: robots creep at a nanometre per second, so they never see beyond
    # their first sensing disks and never reach full coverage; the run ends only after 10^7 ticks. It is
    # killed as soon as its progress bar (shown on a terminal, here one 120 columns wide) has moved.
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "space_ti.cli", "run", "--robots", "4", "--set", "coverage_target=1",
                             "--set", "wheel_speed=1e-9", "--set", "max_time=1e6", "--out", str(out),
                             "--record", str(rec)],
                            stdout=subprocess.DEVNULL, stderr=slave, start_new_session=True)
    os.close(slave)
    try:
        read_until(master, rb"\| *[1-9][0-9]*/[0-9]+ \[", proc)
        assert proc.poll() is None, "the run ended before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        os.close(master)
    assert out.read_text() == '{"previous": 1}'
    assert not rec.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"], "a temporary file before any write"


SWEEP = """
maps = ["procedural:1"]
methods = ["space"]
robots = [16]
seeds = 20
batch_seeds = 1
[sim]
coverage_target = 0.3
max_time = 120.0
"""


def stored(db) -> int:
    if not db.exists():
        return 0
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:  # the schema is not there yet
        return 0
    finally:
        con.close()


def test_sweep_database_survives_sigkill_at_random_moments(tmp_path):
    """Kill a sweep's whole process group at random moments (start-up and compiling, right after a stored
    run, while simulating or writing the next), again and again; after every kill the database is intact
    and holds each finished run once, and the last rerun completes the sweep. Each kill follows an event
    (the sweep's first line, one or two more runs stored), and no kill waits for more than two runs of
    20, so every kill lands before the sweep could finish, however fast the machine."""
    preset = tmp_path / "kills.toml"
    preset.write_text(SWEEP)
    db = tmp_path / "kills.sqlite"
    cmd = [sys.executable, "-m", "space_ti.cli", "sweep", str(preset), "--db", str(db), "--workers", "1", "--quiet"]
    moments = random.Random(20261214)
    for _ in range(5):
        before = stored(db)
        more = moments.choice([0, 1, 2])
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                start_new_session=True)
        try:
            if more == 0:
                assert proc.stdout.readline().startswith("kills:"), "the sweep's first line"
            else:
                while stored(db) < before + more and proc.poll() is None:
                    time.sleep(0.01)  # polling for the event, not waiting for a moment
            assert proc.poll() is None, f"the sweep ended before its kill ({stored(db)} runs stored)"
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            proc.stdout.close()
        if db.exists():
            con = sqlite3.connect(db)
            try:
                assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
                keys = [k for (k,) in con.execute("SELECT key FROM runs")]
                assert len(keys) == len(set(keys)) < 20
            finally:
                con.close()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    con = sqlite3.connect(db)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT COUNT(*), COUNT(DISTINCT key) FROM runs WHERE status = 'ok'").fetchone() == (20, 20)
    finally:
        con.close()

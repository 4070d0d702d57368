"""Crash-safe results: a result file is either absent, its previous version, or complete; never partial.

Files are written to a temporary `.<stem>.*<suffix>` beside the target and renamed. A process killed
while it is writing may leave that temporary file behind (nothing can clean up after SIGKILL); it never
leaves a partial target, and no temporary exists before the write begins. The sweep database's own
SIGKILL loop lives in tests/test_sweep.py.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from space_ti.io import atomic_path, write_json


def test_failure_inside_the_write_keeps_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "run.json"
    write_json(target, {"old": True})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text('{"half": ')
            raise RuntimeError("crash after the simulation, during the write")
    assert json.loads(target.read_text()) == {"old": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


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

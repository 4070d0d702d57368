"""A result file reruns its run: `space-ti run --replay run.json` rebuilds the scene from what the file
records (map path, scale, procedural seed, configuration, method, N, seeds) and compares every metric."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")
FLOOR = MAPS / "kth" / "osu_gazebo_worlds" / "50010539.world"


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "space_ti.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=900, cwd=cwd)


@pytest.fixture(scope="module")
def procedural_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "run.json"
    res = cli("run", "--procedural", "2", "--robots", "24", "--seeds", "3,5", "--set", "max_time=60", "--out", out)
    assert res.returncode == 0, res.stderr
    return out


def test_a_batched_procedural_run_replays_identically(procedural_run):
    res = cli("run", "--replay", procedural_run)
    assert res.returncode == 0, res.stdout + res.stderr
    lines = [line for line in res.stdout.splitlines() if line.startswith("replay")]
    assert len(lines) == 2 and all("identical" in line for line in lines), res.stdout


@pytest.mark.skipif(not FLOOR.is_file(), reason=f"real maps not found at {MAPS}")
def test_a_kth_run_at_half_scale_replays_identically_from_another_folder(tmp_path):
    out = tmp_path / "kth.json"
    res = cli("run", "--map", FLOOR, "--map-scale", "0.5", "--robots", "32", "--seed", "7", "--set", "max_time=40",
              "--out", out)
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert doc["map"]["scale"] == 0.5 and doc["map"]["path"] == str(FLOOR.resolve())
    res = cli("run", "--replay", out, cwd=tmp_path)
    assert res.returncode == 0 and "identical" in res.stdout, res.stdout + res.stderr


def test_a_changed_metric_or_scene_is_named_and_exits_1(procedural_run, tmp_path):
    docs = json.loads(procedural_run.read_text())
    docs[1]["metrics"]["path_length"] += 1e-9
    (tmp_path / "metric.json").write_text(json.dumps(docs))
    res = cli("run", "--replay", tmp_path / "metric.json")
    assert res.returncode == 1, res.stdout + res.stderr
    assert "seed=3: identical" in res.stdout and "seed=5: differs first in path_length" in res.stdout
    docs = json.loads(procedural_run.read_text())
    for d in docs:
        d["map"]["scene_hash"] = "0" * 64
    (tmp_path / "scene.json").write_text(json.dumps(docs))
    res = cli("run", "--replay", tmp_path / "scene.json")
    assert res.returncode == 1 and "differs first in scene_hash" in res.stdout, res.stdout + res.stderr


def test_unreplayable_files_are_one_line_errors(procedural_run, tmp_path):
    old = json.loads(procedural_run.read_text())[0]
    del old["map"]["scale"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    (tmp_path / "broken.json").write_text("{")
    cases = ((tmp_path / "old.json", "did not record the map scale"), (tmp_path / "broken.json", "not JSON"),
             (tmp_path / "absent.json", "no such file"))
    for path, needle in cases:
        res = cli("run", "--replay", path)
        assert res.returncode == 2 and needle in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    res = cli("run", "--replay", procedural_run, "--robots", "8")
    assert res.returncode == 2 and "--robots cannot go with it" in res.stderr, res.stderr
